"""Recordings libsndfile does not read (M4A voice memos, the sound of a video) are decoded by the
real ffmpeg that imageio-ffmpeg ships: read as a WAV of the same speech is, channels averaged the
same way; a video without sound or a broken file is one line and exit 1."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import imageio_ffmpeg
import numpy as np
import pytest
import soundfile as sf

from lipmotion import audio
from lipmotion.audio import info, iter_blocks, load, sample_path
from lipmotion.errors import LipmotionError
from lipmotion.pipeline import lipsync

FFMPEG = imageio_ffmpeg.get_ffmpeg_exe()


def ffmpeg(*args) -> None:
    subprocess.run([FFMPEG, "-v", "error", "-nostdin", "-y", *map(str, args)], check=True)


def cli(*args):
    return subprocess.run([sys.executable, "-m", "lipmotion", *map(str, args)],
                          capture_output=True, text=True, timeout=300)


@pytest.fixture(scope="module")
def memo(tmp_path_factory):
    """The bundled sample as an AAC voice memo (.m4a, 22,050 Hz, as a phone records)."""
    path = tmp_path_factory.mktemp("memo") / "memo.m4a"
    ffmpeg("-i", sample_path(), "-c:a", "aac", "-b:a", "96k", path)
    return path


def test_an_m4a_memo_is_the_same_speech_as_its_wav(memo):
    wav = load(sample_path())
    m4a = load(memo)
    assert m4a.source_rate == wav.source_rate
    assert abs(m4a.samples.size - wav.samples.size) <= 0.01 * wav.samples.size
    n = min(m4a.samples.size, wav.samples.size)
    assert np.corrcoef(m4a.samples[:n], wav.samples[:n])[0, 1] > 0.98
    assert info(memo)[1] == 1
    streamed = np.concatenate(list(iter_blocks(memo, block_seconds=1.0)))
    np.testing.assert_allclose(streamed, m4a.samples, atol=1e-6)
    a, b = lipsync(sample_path()).track, lipsync(memo).track
    assert a.jaw_angle.shape == b.jaw_angle.shape
    assert np.corrcoef(a.jaw_angle, b.jaw_angle)[0, 1] > 0.98


def test_a_stereo_m4a_averages_its_channels_as_a_wav_does(tmp_path):
    rate = 44100
    t = np.arange(rate) / rate
    x = 0.4 * np.sin(2 * np.pi * 220 * t)
    wav = tmp_path / "stereo.wav"
    sf.write(wav, np.column_stack([x, 0.5 * x]), rate, subtype="FLOAT")
    m4a = tmp_path / "stereo.m4a"
    ffmpeg("-i", wav, "-c:a", "aac", "-b:a", "192k", m4a)
    got = load(m4a, rate=rate).samples
    want = load(wav, rate=rate).samples  # 0.75 x
    assert np.sqrt(np.mean(got[4000:-4000] ** 2)) == pytest.approx(
        np.sqrt(np.mean(want[4000:-4000] ** 2)), rel=0.03)


def test_the_sound_of_a_video_is_analysed_and_animated(tmp_path):
    video = tmp_path / "take.mp4"
    ffmpeg("-f", "lavfi", "-i", "color=c=gray:s=64x48:d=4", "-i", sample_path(), "-shortest",
           "-c:v", "libx264", "-c:a", "aac", video)
    out = tmp_path / "take.tsv"
    proc = cli("analyze", video, "-o", out)
    assert proc.returncode == 0, proc.stderr
    cues = [line.split("\t") for line in out.read_text().splitlines()]
    assert len(cues) > 5 and {c[1] for c in cues} - {"X"}
    animated = tmp_path / "talk.mp4"
    proc = cli("animate", video, "-o", animated, "--quiet", "--size", "160x120")
    assert proc.returncode == 0, proc.stderr
    probe = subprocess.run([FFMPEG, "-hide_banner", "-i", animated], capture_output=True, text=True)
    assert "Audio: aac" in probe.stderr and "Video: h264" in probe.stderr


@pytest.mark.parametrize("kind", ["video without sound", "broken m4a", "text", "broken mp3"])
def test_unreadable_media_is_one_line_and_exit_1(tmp_path, kind):
    if kind == "video without sound":
        bad = tmp_path / "silent.mp4"
        ffmpeg("-f", "lavfi", "-i", "color=c=gray:s=64x48:d=1", "-c:v", "libx264", bad)
        needle = "no audio stream"
    elif kind == "broken m4a":
        bad = tmp_path / "broken.m4a"
        bad.write_bytes(np.random.default_rng(0).bytes(4000))
        needle = "not a readable audio file"
    elif kind == "broken mp3":  # an odd ID3 tag: libmpg123 prints a warning of its own
        bad = tmp_path / "broken.mp3"
        bad.write_bytes(b"ID3" + bytes(range(256)) * 10)
        needle = "not a readable audio file"
    else:
        bad = tmp_path / "notes.txt"
        bad.write_text("not audio\n" * 50)
        needle = "no audio stream"  # ffmpeg reads text as a video of it
    out = tmp_path / "out.csv"
    proc = cli("analyze", bad, "-o", out)
    assert proc.returncode == 1
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and needle in lines[0] and "Traceback" not in proc.stderr
    assert not out.exists()
    with pytest.raises(LipmotionError, match=needle):
        load(bad)


def test_decoded_copies_do_not_pile_up_and_go_at_exit(tmp_path, memo):
    files = []
    for k in range(audio.DECODED_KEPT + 2):
        p = tmp_path / f"memo{k}.m4a"
        p.write_bytes(memo.read_bytes())
        p.touch()
        files.append(p)
        load(p)
    folder = Path(audio._DECODED_FOLDER[0].name)
    assert len(list(folder.iterdir())) == audio.DECODED_KEPT
    code = ("import sys; from lipmotion import audio; audio.load(sys.argv[1]); "
            "print(audio._DECODED_FOLDER[0].name)")
    proc = subprocess.run([sys.executable, "-c", code, str(memo)], capture_output=True, text=True,
                          timeout=120, check=True)
    assert not Path(proc.stdout.strip()).exists()


def test_a_batch_folder_takes_m4a_memos_and_its_workers_leave_no_copies(tmp_path, memo):
    folder = tmp_path / "lines"
    folder.mkdir()
    for k in range(3):
        (folder / f"line{k}.m4a").write_bytes(memo.read_bytes())
    out, scratch = tmp_path / "out", tmp_path / "scratch"
    scratch.mkdir()
    import os

    proc = subprocess.run([sys.executable, "-m", "lipmotion", "batch", str(folder), "-o", str(out),
                           "--quiet", "--jobs", "2"], capture_output=True, text=True, timeout=300,
                          env=dict(os.environ, TMPDIR=str(scratch)))
    assert proc.returncode == 0, proc.stderr
    assert all((out / f"line{k}.track.csv").is_file() for k in range(3))
    assert not list(scratch.iterdir())  # the pool workers removed their decoded copies
