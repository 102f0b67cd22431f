"""Loading audio: formats, channels, rates, resampling, block reading, bad input."""

from __future__ import annotations

import os

import numpy as np
import pytest
import soundfile as sf

from lipmotion.audio import (
    ANALYSIS_RATE,
    Audio,
    StreamingResampler,
    iter_blocks,
    load,
    resample,
    resampled_length,
    sample_path,
)
from lipmotion.errors import LipmotionError


def _speechlike(rate, seconds=0.5, channels=1):
    t = np.arange(int(rate * seconds)) / rate
    x = 0.4 * np.sin(2 * np.pi * 200 * t) * (1 + 0.5 * np.sin(2 * np.pi * 3 * t))
    if channels > 1:
        x = np.column_stack([x * (c + 1) / channels for c in range(channels)])
    return x


@pytest.mark.parametrize(
    "fmt,subtype,suffix",
    [
        ("WAV", "PCM_U8", ".wav"),
        ("WAV", "PCM_16", ".wav"),
        ("WAV", "PCM_24", ".wav"),
        ("WAV", "PCM_32", ".wav"),
        ("WAV", "FLOAT", ".wav"),
        ("WAV", "DOUBLE", ".wav"),
        ("FLAC", "PCM_16", ".flac"),
        ("OGG", "VORBIS", ".ogg"),
    ],
)
def test_formats_load_to_the_same_signal(tmp_path, fmt, subtype, suffix):
    x = _speechlike(16000)
    path = tmp_path / f"a{suffix}"
    sf.write(path, x, 16000, format=fmt, subtype=subtype)
    audio = load(path)
    assert audio.rate == 11025 and audio.source_rate == 16000
    ref = resample(x, 16000, 11025)
    assert audio.samples.shape == ref.shape
    tol = {"PCM_U8": 0.02, "VORBIS": 0.05}.get(subtype, 1e-3)
    assert np.max(np.abs(audio.samples - ref)) < tol


@pytest.mark.parametrize("rate", [8000, 11025, 22050, 44100, 48000, 96000, 192000])
def test_rates_resample_to_analysis_rate(tmp_path, rate):
    x = _speechlike(rate, seconds=0.3)
    path = tmp_path / "a.wav"
    sf.write(path, x, rate, subtype="FLOAT")
    audio = load(path)
    assert audio.rate == 11025
    assert abs(audio.duration - 0.3) < 1e-3
    # the 200 Hz tone survives at the right frequency
    spec = np.abs(np.fft.rfft(audio.samples * np.hanning(audio.samples.size)))
    peak_hz = np.argmax(spec) * 11025 / audio.samples.size
    assert abs(peak_hz - 200) < 5


def test_multichannel_is_downmixed_by_averaging(tmp_path):
    x = _speechlike(22050, channels=4)
    path = tmp_path / "quad.wav"
    sf.write(path, x, 22050, subtype="FLOAT")
    audio = load(path, rate=22050)
    np.testing.assert_allclose(audio.samples, x.mean(axis=1), atol=1e-6)


@pytest.mark.parametrize("rate", [16000, 44100, 48000])
@pytest.mark.parametrize("freq", [5800, 7000])
def test_resampler_rejects_aliases(rate, freq):
    # tones above the 5,512 Hz Nyquist frequency of 11,025 Hz must vanish, not fold back; 5.8 kHz
    # folded to 5.2 kHz at -10 dB through resample_poly's filter, whose cutoff was the Nyquist
    t = np.arange(rate) / rate
    y = resample(np.sin(2 * np.pi * freq * t), rate, 11025)
    assert np.sqrt(np.mean(y[200:-200] ** 2)) < 1e-4
    # while the band below stays: 5 kHz within 0.1 dB
    y = resample(np.sin(2 * np.pi * 5000 * t), rate, 11025)
    assert abs(20 * np.log10(np.sqrt(2 * np.mean(y[200:-200] ** 2)))) < 0.1


@pytest.mark.parametrize(
    "from_rate,block",
    [(r, b) for r in (8000, 16000, 24000, 44100, 48000) for b in (63, 4096, 10**6)]
    + [(8000, 1), (16000, 1)],
)
def test_streaming_resampler_equals_one_shot(from_rate, block):
    rng = np.random.default_rng(from_rate + block)
    x = rng.standard_normal(from_rate // 2 + 17)
    ref = resample(x, from_rate, 11025)
    r = StreamingResampler(from_rate, 11025)
    y = np.concatenate([r.push(x[i : i + block]) for i in range(0, x.size, block)] + [r.flush()])
    assert y.shape == ref.shape == (resampled_length(x.size, from_rate, 11025),)
    np.testing.assert_array_equal(y, ref)


@pytest.mark.parametrize("from_rate,to_rate", [(8000, 11025), (16000, 11025), (24000, 11025),
                                               (44100, 11025), (48000, 11025), (192000, 11025),
                                               (11025, 48000), (16000, 8000), (11025, 44100)])
def test_resampled_length_is_the_nearest_sample_count(from_rate, to_rate):
    """libsoxr sizes its output in floating point; lipmotion's length rule is exact, and
    libsoxr never gives fewer samples than it (exact halves may give one more, cut off)."""
    import soxr

    rng = np.random.default_rng(from_rate + to_rate)
    for n in [*range(1, 200), *rng.integers(200, 400_000, 40).tolist()]:
        want = resampled_length(n, from_rate, to_rate)
        assert abs(want - n * to_rate / from_rate) <= 0.5
        assert soxr.resample(np.zeros(n), from_rate, to_rate, quality="HQ").size in (want, want + 1)
        assert resample(np.zeros(n), from_rate, to_rate).size == want


def test_iter_blocks_equals_load(tmp_path):
    x = _speechlike(48000, seconds=2.0, channels=2)
    path = tmp_path / "s.wav"
    sf.write(path, x, 48000, subtype="PCM_16")
    whole = load(path).samples
    blocks = np.concatenate(list(iter_blocks(path, block_seconds=0.37)))
    assert blocks.shape == whole.shape
    assert np.max(np.abs(blocks - whole)) < 1e-6  # float32 storage of `whole`


def test_bundled_sample_loads():
    audio = load(sample_path())
    assert 3.0 < audio.duration < 12.0
    assert np.max(np.abs(audio.samples)) > 0.3


def test_missing_file(tmp_path):
    with pytest.raises(LipmotionError, match="no such audio file"):
        load(tmp_path / "nope.wav")


def test_empty_file(tmp_path):
    p = tmp_path / "empty.wav"
    p.write_bytes(b"")
    with pytest.raises(LipmotionError, match="empty"):
        load(p)


def test_not_audio(tmp_path):
    p = tmp_path / "notes.wav"
    p.write_text("this is not audio\n" * 10)
    with pytest.raises(LipmotionError, match="not a readable audio file"):
        load(p)


def test_folder_is_not_audio(tmp_path):
    with pytest.raises(LipmotionError, match="folder"):
        load(tmp_path)


def test_wav_with_no_samples(tmp_path):
    p = tmp_path / "zero.wav"
    sf.write(p, np.zeros(0), 16000)
    with pytest.raises(LipmotionError, match="no samples"):
        load(p)


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_non_finite_samples(tmp_path, bad):
    x = _speechlike(16000)
    x[100] = bad
    p = tmp_path / "nan.wav"
    sf.write(p, x, 16000, subtype="FLOAT")
    with pytest.raises(LipmotionError, match="NaN or infinite"):
        load(p)
    with pytest.raises(LipmotionError, match="NaN or infinite"):
        list(iter_blocks(p))


@pytest.mark.parametrize("rate", [0, 100, 96000, 11025.5])
def test_unsupported_analysis_rate(tmp_path, rate):
    p = tmp_path / "a.wav"
    sf.write(p, _speechlike(16000), 16000)
    with pytest.raises(LipmotionError, match="rate"):
        load(p, rate=rate)


def test_unsupported_file_rate(tmp_path):
    p = tmp_path / "low.wav"
    sf.write(p, _speechlike(4000), 4000)
    with pytest.raises(LipmotionError, match="4000 Hz is not supported"):
        load(p)


def test_streaming_resampler_at_the_same_rate_passes_samples_through():
    x = np.random.default_rng(5).standard_normal(1000)
    r = StreamingResampler(11025, 11025)
    y = np.concatenate([r.push(x[i : i + 37]) for i in range(0, x.size, 37)] + [r.flush()])
    np.testing.assert_array_equal(y, x)


def test_at_rate_is_the_one_resampling_path():
    x = np.sin(2 * np.pi * 440 * np.arange(16000) / 16000).astype(np.float32)
    a = Audio(x, 16000, 44100, "take.wav")
    b = a.at_rate()
    assert (b.rate, b.source_rate, b.path) == (ANALYSIS_RATE, 44100, "take.wav")
    np.testing.assert_array_equal(b.samples, resample(x, 16000, ANALYSIS_RATE).astype(np.float32))
    assert b.at_rate() is b


@pytest.mark.skipif(not os.path.exists("/proc/self/fd/2"), reason="needs /proc (Linux)")
def test_quieting_stderr_from_many_threads_gives_it_back():
    """libsndfile's opens run with fd 2 on /dev/null; threads that open files at once (a Dask
    worker's) must leave it where it was, not on /dev/null."""
    import threading

    from lipmotion.audio import _quiet_stderr

    before = os.readlink("/proc/self/fd/2")

    def opens():
        for _ in range(300):
            with _quiet_stderr():
                assert os.readlink("/proc/self/fd/2") == os.devnull

    threads = [threading.Thread(target=opens) for _ in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert os.readlink("/proc/self/fd/2") == before
