"""The paper's analysis against independent references, streaming equivalence, edge cases."""

from __future__ import annotations

import numpy as np
import pysptk
import pytest
import soundfile as sf
from scipy.linalg import solve_toeplitz

from lipmotion.audio import Audio, load, resample
from lipmotion.errors import LipmotionError
from lipmotion.features import (
    ENERGY_FLOOR_DB,
    Features,
    StreamingAnalyzer,
    analyze,
    analyze_file,
    frame_features,
    hamming,
    lpc_to_cepstrum,
    periodicity,
)

ORDER = 12


def speech_frames(files, per_file=40):
    """Voiced/loud frames of real speech at 11,025 Hz, (K, 256)."""
    frames = []
    for path in files:
        x = load(path).samples.astype(np.float64)
        starts = np.arange(0, x.size - 256, 256)
        cand = np.stack([x[s : s + 256] for s in starts])
        loud = cand[np.argsort(-np.sum(cand**2, axis=1))[:per_file]]
        frames.append(loud)
    return np.concatenate(frames)


def rel_err(x, ref):
    return np.max(np.abs(x - ref)) / np.max(np.abs(ref))


def test_lpc_matches_solve_toeplitz(speech_files):
    frames = speech_frames(speech_files)
    _, _, a, _ = frame_features(frames, ORDER)
    for frame, ak in zip(frames, a, strict=True):
        w = frame * hamming(256)
        r = np.array([w[: 256 - k] @ w[k:] for k in range(ORDER + 1)])
        ref = solve_toeplitz(r[:ORDER], r[1:])
        assert rel_err(ak, ref) < 1e-8


def test_lpc_matches_sptk_with_opposite_sign(speech_files):
    frames = speech_frames(speech_files)
    _, _, a, _ = frame_features(frames, ORDER)
    for frame, ak in zip(frames, a, strict=True):
        sp = pysptk.lpc(frame * hamming(256), ORDER)  # [K, a1..ap] of K / (1 + sum a z^-k)
        assert rel_err(ak, -sp[1:]) < 1e-8


def test_lpcc_matches_sptk_lpc2c(speech_files):
    frames = speech_frames(speech_files)
    _, _, _, c = frame_features(frames, ORDER)
    for frame, ck in zip(frames, c, strict=True):
        sp = pysptk.lpc(frame * hamming(256), ORDER)
        ref = pysptk.lpc2c(sp, ORDER)[1:]
        assert rel_err(ck, ref) < 1e-8


def test_lpcc_matches_fft_cepstrum_of_all_pole_spectrum(speech_files):
    frames = speech_frames(speech_files, per_file=10)
    _, _, a, c = frame_features(frames, ORDER)
    nfft = 1 << 14
    for ak, ck in zip(a, c, strict=True):
        # H(z) = 1 / (1 - sum a(k) z^-k) is minimum phase: the real cepstrum of |H|
        # is c(n) / 2 for n >= 1, i.e. c(n) = 2 * irfft(log|H|)[n]
        denom = np.fft.rfft(np.concatenate([[1.0], -ak]), nfft)
        real_cep = np.fft.irfft(-np.log(np.abs(denom)), nfft)
        assert rel_err(ck, 2 * real_cep[1 : ORDER + 1]) < 1e-8


def test_cepstrum_recursion_by_hand():
    a = np.array([[0.5, -0.2, 0.1]])
    c = lpc_to_cepstrum(a, 4)
    c1 = 0.5
    c2 = -0.2 + (1 / 2) * c1 * 0.5
    c3 = 0.1 + (2 / 3) * c2 * 0.5 + (1 / 3) * c1 * (-0.2)
    c4 = (3 / 4) * c3 * 0.5 + (2 / 4) * c2 * (-0.2) + (1 / 4) * c1 * 0.1
    np.testing.assert_allclose(c[0], [c1, c2, c3, c4], rtol=1e-12)


def test_energy_is_mean_square_of_windowed_frame():
    rng = np.random.default_rng(1)
    frame = rng.standard_normal((1, 256)) * 0.1
    e, edb, _, _ = frame_features(frame, ORDER)
    w = frame[0] * hamming(256)
    assert e[0] == pytest.approx(np.mean(w**2), rel=1e-12)
    assert edb[0] == pytest.approx(10 * np.log10(np.mean(w**2)), rel=1e-12)


@pytest.mark.parametrize(
    "frame",
    [np.zeros(256), np.full(256, 1e-310), np.full(256, 5e-324), np.r_[np.zeros(255), 1e-200],
     np.full(256, 0.5)],
    ids=["zeros", "denormal", "smallest-denormal", "one-tiny-sample", "dc"],
)
def test_silent_and_degenerate_frames_are_finite(frame):
    e, edb, a, c = frame_features(frame[None], ORDER)
    for arr in (e, edb, a, c):
        assert np.all(np.isfinite(arr))
    if np.max(np.abs(frame)) < 1e-100:
        assert edb[0] == ENERGY_FLOOR_DB
        assert np.all(a == 0) and np.all(c == 0)


def test_frame_times_are_centres_and_cover_the_signal():
    audio = Audio(np.zeros(11025), 11025)
    f = analyze(audio, frame_rate=100)
    assert f.n_frames == 100
    np.testing.assert_allclose(f.times, np.round(np.arange(100) * 110.25) / 11025)
    assert f.times[0] == 0.0 and f.times[-1] < 1.0


@pytest.mark.parametrize("frame_rate", [33.0, 50.0, 100.0])
def test_frame_rate_parameter(frame_rate):
    audio = Audio(np.random.default_rng(0).standard_normal(22050) * 0.1, 11025)
    f = analyze(audio, frame_rate=frame_rate)
    assert abs(f.n_frames - 2 * frame_rate) <= 1
    assert np.median(np.diff(f.times)) == pytest.approx(1 / frame_rate, abs=1 / 11025)


@pytest.mark.parametrize("order", [8, 12, 16, 24])
def test_order_parameter(order, speech_files):
    f = analyze(load(speech_files[0]), order=order)
    assert f.lpc.shape[1] == order and f.lpcc.shape[1] == order


@pytest.mark.parametrize("chunk", [1, 2, 37, 110, 111, 256, 1000, 11025, 10**7])
def test_streaming_equals_offline(speech_files, chunk):
    audio = load(speech_files[-1])
    ref = analyze(audio)
    x = audio.samples
    if chunk == 1:
        x = x[:4000]  # keep the 1-sample case quick
        ref = analyze(Audio(x, audio.rate))
    s = StreamingAnalyzer()
    parts = [s.push(x[i : i + chunk]) for i in range(0, x.size, chunk)] + [s.flush()]
    got = Features.concatenate(parts)
    assert got.n_frames == ref.n_frames
    np.testing.assert_array_equal(got.times, ref.times)
    for name in ("energy", "energy_db", "lpc", "lpcc", "voicing"):
        assert np.max(np.abs(getattr(got, name) - getattr(ref, name))) <= 1e-9


def test_streaming_with_random_chunk_sizes(speech_files):
    audio = load(speech_files[0])
    ref = analyze(audio)
    rng = np.random.default_rng(7)
    s, parts, i = StreamingAnalyzer(), [], 0
    while i < audio.samples.size:
        n = int(rng.integers(1, 3000))
        parts.append(s.push(audio.samples[i : i + n]))
        i += n
    parts.append(s.flush())
    got = Features.concatenate(parts)
    assert np.max(np.abs(got.lpcc - ref.lpcc)) <= 1e-9


def test_streaming_buffer_stays_bounded():
    s = StreamingAnalyzer()
    rng = np.random.default_rng(3)
    for _ in range(500):
        s.push(rng.standard_normal(441) * 0.1)
        assert s._buf.size <= 256 + 441 + 2  # one frame + one block


def test_analyze_file_reads_in_blocks_with_the_same_frames(speech_files):
    path = speech_files[0]
    x, rate = sf.read(path, dtype="float64")
    s = StreamingAnalyzer()
    ref = Features.concatenate([s.push(resample(x, rate, 11025)), s.flush()])
    got = analyze_file(path, block_seconds=0.5)
    assert got.n_frames == ref.n_frames == analyze(load(path)).n_frames
    for name in ("energy", "lpc", "lpcc", "voicing"):
        assert np.max(np.abs(getattr(got, name) - getattr(ref, name))) <= 1e-9


@pytest.mark.parametrize("rate,n", [(16000, 16000 * 2 + 1), (16000, 16000 * 2 + 2), (48000, 96011),
                                    (44100, 88203), (8000, 16320), (22050, 44101)])
def test_analyze_file_at_any_rate_and_length_gives_the_frames_of_load(tmp_path, rate, n):
    """The block-wise reader expects the resampler's own sample count, whatever the fraction
    n * 11025 / rate leaves (below a half, above it, exactly a half)."""
    from lipmotion.audio import resampled_length

    x = 0.3 * np.sin(2 * np.pi * 180 * np.arange(n) / rate) * np.hanning(n)
    path = tmp_path / "a.wav"
    sf.write(path, x, rate, subtype="FLOAT")
    whole = load(path)
    assert whole.samples.size == resampled_length(n, rate, 11025)
    got, ref = analyze_file(path, block_seconds=0.3, float32=True), analyze(whole)
    assert got.n_frames == ref.n_frames
    np.testing.assert_allclose(got.lpcc, ref.lpcc, atol=1e-9)


def test_analyze_of_a_long_signal_works_in_blocks_with_the_same_frames():
    """analyze() pushes a signal ANALYSIS_BLOCK_S at a time: 70 s give the frames of one push,
    to the bit."""
    from lipmotion.features import ANALYSIS_BLOCK_S

    rng = np.random.default_rng(11)
    audio = Audio(np.repeat(rng.standard_normal(70 * 11025 // 50), 50) * 0.1, 11025)  # buzzy
    assert audio.samples.size > 2 * ANALYSIS_BLOCK_S * 11025
    s = StreamingAnalyzer()
    ref = Features.concatenate([s.push(audio.samples), s.flush()])
    got = analyze(audio)
    assert got.n_frames == ref.n_frames and got.duration == ref.duration
    for name in ("times", "energy", "energy_db", "lpc", "lpcc", "voicing"):
        assert np.array_equal(getattr(got, name), getattr(ref, name)), name


def _frames(x, n=256):
    return np.stack([x[s : s + n] for s in range(0, x.size - n, n)])


@pytest.mark.parametrize("f0", [100.0, 180.0, 320.0])
def test_periodicity_tells_a_voice_from_noise_at_any_level(f0):
    rng = np.random.default_rng(5)
    t = np.arange(11025) / 11025
    # a glottal-like source: harmonics falling 12 dB/octave
    voice = sum(np.sin(2 * np.pi * k * f0 * t + rng.uniform(0, 6.3)) / k**2 for k in range(1, 20)
                if k * f0 < 5000)
    from scipy.signal import butter, sosfilt

    breath = sosfilt(butter(2, [400, 3000], "bandpass", fs=11025, output="sos"), rng.standard_normal(t.size))
    for gain in (1.0, 1e-3):
        v = periodicity(_frames(voice * gain), 11025)
        b = periodicity(_frames(breath * gain), 11025)
        assert np.median(v) > 0.85 and v.min() > 0.7
        assert np.median(b) < 0.4 and b.max() < 0.5
    # digital silence, and a frame too short for any pitch lag
    assert np.all(periodicity(np.zeros((3, 256)), 11025) == 0.0)
    assert periodicity(np.ones((2, 8)), 11025).tolist() == [0.0, 0.0]


def test_features_carry_the_voicing_of_each_frame(speech_files):
    f = analyze(load(speech_files[0]))
    assert f.voicing.shape == f.times.shape and 0.0 <= f.voicing.min() and f.voicing.max() <= 1.0
    loud = f.energy_db > np.percentile(f.energy_db, 80)
    assert np.median(f.voicing[loud]) > 0.8  # the loudest frames of speech are vowels
    assert f.slice(3, 9).voicing.tolist() == f.voicing[3:9].tolist()


def test_the_papers_analysis_alone_leaves_the_voicing_out(speech_files, tmp_path):
    from lipmotion.features import save_features

    path = speech_files[0]
    full, paper = analyze_file(path), analyze_file(path, voicing=False)
    assert paper.voicing is None and full.voicing is not None
    for name in ("times", "energy", "lpc", "lpcc"):
        np.testing.assert_array_equal(getattr(paper, name), getattr(full, name))
    assert analyze(load(path), voicing=False).voicing is None
    save_features(paper, tmp_path / "f.csv")
    header = (tmp_path / "f.csv").read_text().splitlines()[0].split(",")
    assert header[-1] == "lpcc_12" and "voicing" not in header


def test_shorter_than_one_frame(tmp_path):
    p = tmp_path / "short.wav"
    sf.write(p, np.full(200, 0.1), 11025)
    with pytest.raises(LipmotionError, match="shorter than one analysis frame"):
        analyze_file(p)
    with pytest.raises(LipmotionError, match="shorter than one analysis frame"):
        analyze(load(p))


@pytest.mark.parametrize(
    "kwargs,match",
    [({"order": 0}, "LPC order"), ({"order": 300}, "LPC order"), ({"frame_rate": 0}, "frame rate"),
     ({"frame_rate": float("nan")}, "frame rate"), ({"frame_length": 8}, "frame length")],
)
def test_unsupported_parameters(kwargs, match):
    with pytest.raises(LipmotionError, match=match):
        analyze(Audio(np.zeros(2000), 11025), **kwargs)


def test_nan_in_streaming_input():
    with pytest.raises(LipmotionError, match="NaN"):
        StreamingAnalyzer().push(np.array([0.0, np.nan]))
