"""Audio read as it is meant: a DC offset removed before analysis (a no-op without one), a WAV cut
short warned about, and any channel count in the video's sound track."""

from __future__ import annotations

import subprocess
import sys
import warnings

import numpy as np
import pytest
import soundfile as sf

from lipmotion.audio import iter_blocks, load, sample_path
from lipmotion.errors import LipmotionWarning
from lipmotion.features import analyze_file
from lipmotion.pipeline import lipsync


def run(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "lipmotion", *map(str, args)],
                          capture_output=True, text=True, cwd=cwd, timeout=600)


@pytest.fixture(scope="module")
def speech():
    x, rate = sf.read(sample_path())
    return x, rate


def test_a_dc_offset_no_longer_halves_the_mouth_motion(tmp_path, speech):
    """The issue's example: speech x 0.5 + 0.3 DC gave a mean jaw of 0.87 deg against 2.06."""
    x, rate = speech
    sf.write(tmp_path / "half.wav", 0.5 * x, rate, subtype="FLOAT")
    sf.write(tmp_path / "dc.wav", 0.5 * x + 0.3, rate, subtype="FLOAT")
    clean = lipsync(tmp_path / "half.wav").track.jaw_angle.mean()
    offset = lipsync(tmp_path / "dc.wav").track.jaw_angle.mean()
    assert clean > 1.5
    assert offset == pytest.approx(clean, rel=0.02)


def test_dc_free_audio_is_read_exactly_as_before(tmp_path, speech):
    """No offset to remove: the samples are the plain channel mean, so the features (and the
    mapping being trained on them) do not move."""
    from lipmotion.audio import resample

    x, rate = speech
    stereo = np.column_stack([x, 0.5 * x])
    sf.write(tmp_path / "s.wav", stereo, rate, subtype="FLOAT")
    expected = resample(stereo.mean(axis=1), rate, 11025).astype(np.float32)
    np.testing.assert_array_equal(load(tmp_path / "s.wav").samples, expected)
    np.testing.assert_array_equal(load(sample_path()).samples,
                                  resample(x, rate, 11025).astype(np.float32))


def test_the_streamed_blocks_remove_the_same_offset(tmp_path, speech):
    x, rate = speech
    sf.write(tmp_path / "dc.wav", 0.5 * x - 0.2, rate, subtype="FLOAT")
    whole = load(tmp_path / "dc.wav").samples
    blocks = np.concatenate(list(iter_blocks(tmp_path / "dc.wav", block_seconds=0.7)))
    np.testing.assert_allclose(blocks, whole, atol=1e-6)
    assert abs(float(whole.mean())) < 1e-3
    f = analyze_file(tmp_path / "dc.wav")
    sf.write(tmp_path / "half.wav", 0.5 * x, rate, subtype="FLOAT")
    g = analyze_file(tmp_path / "half.wav")
    np.testing.assert_allclose(f.energy_db[g.energy_db > -40], g.energy_db[g.energy_db > -40], atol=0.5)


def test_a_wav_cut_short_is_warned_about(tmp_path, speech):
    x, rate = speech
    full = tmp_path / "full.wav"
    sf.write(full, np.tile(x, 2), rate, subtype="PCM_16")
    data = full.read_bytes()
    cut = tmp_path / "cut.wav"
    cut.write_bytes(data[: len(data) // 2])
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        load(full)
    assert not [w for w in caught if issubclass(w.category, LipmotionWarning)]
    proc = run("analyze", cut, "-o", tmp_path / "t.csv")
    assert proc.returncode == 0, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "warning:" in lines[0] and "cut short" in lines[0], proc.stderr
    promised = 2 * len(x) / rate
    assert f"promises {promised:.2f} s" in lines[0]
    assert "warning" not in run("analyze", full, "-o", tmp_path / "u.csv").stderr


def test_animate_with_more_than_8_channels(tmp_path, speech):
    """ffmpeg's AAC encoder takes at most 8 channels: the sound track is a downmix."""
    x, rate = speech
    n = int(1.0 * rate)
    many = np.column_stack([x[:n] * (0.5 + 0.05 * k) for k in range(12)])
    sf.write(tmp_path / "twelve.wav", many, rate, subtype="PCM_16")
    proc = run("animate", tmp_path / "twelve.wav", "-o", tmp_path / "v.mp4", "--quiet")
    assert proc.returncode == 0, proc.stderr
    import imageio_ffmpeg

    probe = subprocess.run([imageio_ffmpeg.get_ffmpeg_exe(), "-hide_banner", "-i",
                            str(tmp_path / "v.mp4")], capture_output=True, text=True).stderr
    assert "Audio: aac" in probe and "Video: h264" in probe, probe
