"""The faster mapping (issue 28) gives the outputs of the code it replaced.

Each fast piece is checked against the earlier implementation, kept here as the reference,
on the features of real speech, so the checks hold whatever network is shipped. Tolerances:
bit for bit where the arithmetic is the same (dynamics), 1e-12 where only the rounding of a
matrix product differs (blocks, cepstral mean), 1e-9 for the formants and end to end; the
pre-emphasised formants, whose refit is now exact rather than frequency-sampled, as stated there.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from lipmotion.audio import load, sample_path
from lipmotion.features import (
    FORMANT_BAND,
    FORMANT_DEFAULTS,
    FORMANT_MAX_BANDWIDTH,
    N_FORMANTS,
    analyze,
    formants,
    levinson,
    model_autocorrelation,
)
from lipmotion.mapping import map_features
from lipmotion.mapping.dynamics import DynamicsParams, MuscleDynamics
from lipmotion.mapping.model import CepstralNormalizer
from lipmotion.pipeline import speech_to_track


@pytest.fixture(scope="module")
def features():
    return analyze(load(sample_path()))


def reference_formants(lpc, rate, pre_emphasis_hz=0.0):
    """formants() before issue 28: the pre-emphasis refitted on a 1024-point model spectrum
    (FFT round trip), companion matrices of every frame."""
    a = np.asarray(lpc, dtype=np.float64)
    t, p = a.shape
    out = np.tile(np.log2(np.array(FORMANT_DEFAULTS) / 1000.0), (t, 1))
    ok = np.all(np.isfinite(a), axis=1) & np.any(a != 0, axis=1)
    if pre_emphasis_hz > 0 and ok.any():
        a = a.copy()
        spec = np.fft.rfft(np.hstack([np.ones((ok.sum(), 1)), -a[ok]]), n=1024, axis=1)
        mu = np.exp(-2.0 * np.pi * pre_emphasis_hz / rate)
        gain = np.abs(1.0 - mu * np.exp(-1j * np.linspace(0.0, np.pi, 513))) ** 2
        power = gain / np.maximum(np.abs(spec) ** 2, 1e-12)
        a[ok] = levinson(np.fft.irfft(power, n=1024, axis=1)[:, : p + 1], p)[0]
    comp = np.zeros((t, p, p))
    comp[:, 0, :] = a
    comp[:, np.arange(1, p), np.arange(p - 1)] = 1.0
    roots = np.zeros((t, p), dtype=complex)
    roots[ok] = np.linalg.eigvals(comp[ok])
    freq = np.angle(roots) * rate / (2 * np.pi)
    bw = -np.log(np.maximum(np.abs(roots), 1e-12)) * rate / np.pi
    good = (roots.imag > 0) & (freq >= FORMANT_BAND[0]) & (freq <= FORMANT_BAND[1]) & (
        bw < FORMANT_MAX_BANDWIDTH) & ok[:, None]
    f = np.where(good, freq, np.inf)
    f.sort(axis=1)
    for k in range(N_FORMANTS):
        has = np.isfinite(f[:, k])
        out[has, k] = np.log2(f[has, k] / 1000.0)
    return out


def test_formants_match_the_reference(features):
    """Without pre-emphasis to 1e-9. Pre-emphasised, the refit now uses the model's exact
    autocorrelation instead of one sampled on 1024 frequencies (which time-aliases a sharp
    resonance): 99 % of the frames within 2e-3 octaves (0.14 %), and a formant taken or dropped at a band
    edge in at most 0.5 %."""
    ref = reference_formants(features.lpc, features.rate, 0.0)
    np.testing.assert_allclose(formants(features.lpc, features.rate, 0.0), ref, atol=1e-9)
    ref = reference_formants(features.lpc, features.rate, 50.0)
    diff = np.abs(formants(features.lpc, features.rate, 50.0) - ref).max(axis=1)
    assert np.quantile(diff, 0.99) < 2e-3 and np.mean(diff > 0.05) <= 0.005
    # only the frames asked for are analysed; the others keep the defaults
    where = np.arange(features.n_frames) % 3 == 0
    some = formants(features.lpc, features.rate, 50.0, where=where)
    np.testing.assert_allclose(some[where], formants(features.lpc, features.rate, 50.0)[where],
                               atol=1e-9)
    np.testing.assert_array_equal(some[~where], np.log2(np.array(FORMANT_DEFAULTS) / 1000.0)[None]
                                  .repeat((~where).sum(), 0))


def _sharp_eigenvalues(a, rate):
    """The roots formants() uses, from the companion matrices' eigenvalues: (T, p), those
    with a bandwidth below FORMANT_MAX_BANDWIDTH in the upper half plane, zeros elsewhere."""
    t, p = a.shape
    comp = np.zeros((t, p, p))
    comp[:, 0, :] = a
    comp[:, np.arange(1, p), np.arange(p - 1)] = 1.0
    roots = np.linalg.eigvals(comp)
    radius = np.exp(-np.pi * FORMANT_MAX_BANDWIDTH / rate)
    return np.where((np.abs(roots) > radius) & (roots.imag > 0), roots, 0.0)


def _same_roots(got, want, tol=1e-8):
    """Row by row, the same nonzero roots (in any order) within ``tol``."""
    for g, w in zip(got, want, strict=True):
        g, w = np.sort_complex(g[g != 0]), np.sort_complex(w[w != 0])
        assert g.size == w.size, (g, w)
        np.testing.assert_allclose(g, w, rtol=0, atol=tol)


def test_the_formant_roots_are_the_companion_matrices_eigenvalues(features):
    """The Newton search (with its check and its eigenvalue fallback) finds exactly the sharp
    roots that eigenvalues do, on real speech, where both paths are taken."""
    from lipmotion.features import _lpc_roots, _newton_roots, _pre_emphasised_lpc

    a = features.lpc[np.any(features.lpc != 0, axis=1)]
    for pre in (0.0, 50.0):
        fitted = _pre_emphasised_lpc(a, features.rate, pre) if pre else a
        radius = np.exp(-np.pi * FORMANT_MAX_BANDWIDTH / features.rate)
        complete = _newton_roots(fitted, radius)[2]
        assert 0.5 < complete.mean() < 1.0  # most frames by Newton, some by the fallback
        _same_roots(_lpc_roots(a, features.rate, pre), _sharp_eigenvalues(fitted, features.rate))


def test_the_formant_roots_of_hard_polynomials():
    """Polynomials made from their roots: pole pairs at and near the bandwidth limit, a near-double
    pair, real roots near +-1, poles outside the unit circle (an unstable predictor), a
    coefficient so large Horner's sums overflow, all the same as the eigenvalues."""
    from lipmotion.features import _lpc_roots

    rate = 11025
    limit = np.exp(-np.pi * FORMANT_MAX_BANDWIDTH / rate)
    rng = np.random.default_rng(3)
    sets = [
        [0.97 * np.exp(1j * 0.3), 0.95 * np.exp(1j * 1.2), limit * 1.0001 * np.exp(1j * 2.0),
         limit * 0.9999 * np.exp(1j * 2.5), 0.5 * np.exp(1j * 2.9), 0.7, -0.6],
        [0.96 * np.exp(1j * 0.8), 0.96 * np.exp(1j * 0.8001), 0.9 * np.exp(1j * 2.2),
         0.99, -0.98, 0.3 * np.exp(1j * 1.0), 0.2],
        [1.3 * np.exp(1j * 0.5), 0.95 * np.exp(1j * 1.5), 1.05 * np.exp(1j * 2.4),
         0.85 * np.exp(1j * 2.9), 0.4, 0.1],
    ]
    for _ in range(200):  # and random ones of every kind
        pairs = rng.uniform(0.3, 1.02, 5) * np.exp(1j * rng.uniform(0.01, np.pi - 0.01, 5))
        sets.append(list(pairs) + list(rng.uniform(-1, 1, 2)))
    rows = []
    for roots in sets:
        full = [r for r in roots if np.iscomplex(r)] + [np.conj(r) for r in roots if np.iscomplex(r)]
        full += [r for r in roots if not np.iscomplex(r)]
        poly = np.real(np.poly(full))
        rows.append(-poly[1:13] if poly.size > 12 else np.pad(-poly[1:], (0, 13 - poly.size)))
    a = np.array(rows)
    _same_roots(_lpc_roots(a, rate, 0.0), _sharp_eigenvalues(a, rate), tol=1e-6)
    huge = np.zeros((1, 12))
    huge[0, 11] = 1e300
    _same_roots(_lpc_roots(huge, rate, 0.0), _sharp_eigenvalues(huge, rate), tol=1e-6)


def test_model_autocorrelation_is_the_impulse_responses(features):
    """model_autocorrelation from the reflection coefficients is the autocorrelation of 1 / A(z)'s
    impulse response (summed over 3000 samples), lags beyond the order too; an unstable
    predictor is flagged."""
    a = features.lpc[np.any(features.lpc != 0, axis=1)][::7]
    r, stable = model_autocorrelation(a, 16)
    assert stable.all()
    h = np.zeros((a.shape[0], 3000))
    h[:, 0] = 1.0
    for n in range(1, h.shape[1]):
        m = min(n, a.shape[1])
        h[:, n] = np.einsum("ij,ij->i", a[:, :m], h[:, n - 1::-1][:, :m])
    want = np.stack([np.sum(h[:, : h.shape[1] - k] * h[:, k:], axis=1) for k in range(17)], axis=1)
    np.testing.assert_allclose(r, want, rtol=0, atol=1e-9 * np.abs(want[:, :1]).max())
    np.testing.assert_allclose(levinson(r, a.shape[1])[0], a, atol=1e-8)
    assert not model_autocorrelation(np.array([[1.5, -0.2, 0.0]]), 3)[1][0]


def test_dynamics_match_the_per_frame_reference():
    rng = np.random.default_rng(3)
    targets = np.where(rng.random((800, 12)) < 0.3, 0.0, rng.random((800, 12)))
    targets[:, 11] *= 20
    # left and right alike in the first and last 300 frames (each twin's output is copied
    # there), apart in between: after it, the twins' states differ, so both are computed
    pairs = [(1, 2), (3, 4), (5, 6), (7, 8), (9, 10)]
    for left, right in pairs:
        targets[:300, right] = targets[:300, left]
        targets[500:, right] = targets[500:, left]
    params = DynamicsParams.default()
    fast = MuscleDynamics(params)
    cuts = [0, 200, 300, 303, 500, 800]  # a block of 3 frames: no copying
    got = np.vstack([fast.process(targets[a:b]) for a, b in zip(cuts, cuts[1:], strict=False)])
    # the loop before issue 28, on 12-vectors
    ka, kr = fast.k_attack, fast.k_release
    y, want = np.zeros(12), []
    for xi in targets:
        y = y + np.where(xi > y, ka, kr) * (xi - y)
        y = np.where((xi == 0.0) & (np.abs(y) < params.snap), 0.0, y)
        want.append(y)
    want = np.array(want)
    np.testing.assert_array_equal(got, want)
    np.testing.assert_array_equal(fast.state, want[-1])
    assert all(np.array_equal(want[:300, a], want[:300, b]) for a, b in pairs)
    assert not any(np.array_equal(want[500:, a], want[500:, b]) for a, b in pairs)


def _reference_loudness(p, e, dt=0.01, windows=6):
    """LevelTracker's loop as written with min() and max() before issue 28's rewrite, one call."""
    loud, rel = np.zeros(e.size), np.zeros(e.size)
    floor, peak, smooth, active = p.initial_floor_db, p.initial_peak_db, p.initial_floor_db, False
    known, minima, block_min, count = p.initial_peak_db is not None, [], np.inf, 0
    block = max(int(round(p.floor_window_s / dt / windows)), 1)
    ks = 1.0 - np.exp(-dt / p.floor_smooth_s) if p.floor_smooth_s > 0 else 1.0
    for i, x in enumerate(np.maximum(e, -150.0).tolist()):
        if floor is None:
            floor, smooth = max(x, p.absolute_floor_db), x
        smooth = smooth + ks * (x - smooth)
        floor = max(min(smooth, floor + p.floor_rise_db_s * dt), p.absolute_floor_db)
        if p.floor_window_s > 0:
            block_min, count = min(block_min, smooth), count + 1
            if count == block:
                minima, block_min, count = (minima + [block_min])[-windows:], np.inf, 0
            if len(minima) == windows:
                floor = max(floor, min(min(minima), block_min) - p.floor_window_margin_db)
        if not known:
            peak = floor + p.min_range_db
            known = x > peak
        peak = peak + p.peak_attack * (x - peak) if x > peak else peak - p.peak_decay_db_s * dt
        peak = min(max(peak, floor + p.min_range_db), floor + p.max_range_db + 30.0)
        eff = max(floor, peak - p.max_range_db)
        above = x - eff - p.gate_db
        active = x >= p.absolute_floor_db and above > (0.0 if active else p.onset_db)
        if active:
            loud[i] = min(max(above / (peak - eff - p.gate_db), 0.0), 1.0)
            rel[i] = min(max(1.0 + (x - peak) / p.max_range_db, 0.0), 1.0)
    return loud, rel


def test_level_tracker_matches_the_min_max_reference(features):
    """The loudness tracker's comparisons give its min()/max() loop's values bit for bit, in
    blocks, with the shipped model's minimum statistics and with a profile's start level."""
    from lipmotion.features import speech_band_db
    from lipmotion.mapping.model import LevelParams, LevelTracker, default_model

    band = speech_band_db(features.energy_db, features.lpc, features.rate)
    band = np.concatenate([np.full(80, -120.0), band, band[::-1] - 30.0])  # silence, a quieter take
    shipped = default_model("offline").dynamics["level"]
    for params in (LevelParams(), LevelParams(**shipped),
                   LevelParams(**shipped, initial_peak_db=-15.0, initial_floor_db=-70.0)):
        tracker = LevelTracker(params)
        parts = [tracker.process(band[i: i + 333]) for i in range(0, band.size, 333)]
        want = _reference_loudness(params, band)
        np.testing.assert_array_equal(np.concatenate([q[0] for q in parts]), want[0])
        np.testing.assert_array_equal(np.concatenate([q[1] for q in parts]), want[1])
        assert 0.2 < np.mean(want[0] > 0) < 0.9  # speech and silence both


def test_cepstral_normalizer_matches_the_per_frame_reference(features):
    c = features.lpcc
    loud = np.clip((features.energy_db + 60) / 40, 0, 1)
    ref_mean = c.mean(axis=0)
    fast = CepstralNormalizer(ref_mean)
    got = np.vstack([fast.process(c[:100], loud[:100]), fast.process(c[100:], loud[100:])])
    mean, want = ref_mean.copy(), []
    alpha = fast.alpha
    for i in range(c.shape[0]):
        if loud[i] > 0.2:
            mean = mean + alpha * (c[i] - mean)
        want.append(c[i] - mean + ref_mean)
    np.testing.assert_allclose(got, np.array(want), atol=1e-12)
    np.testing.assert_allclose(fast.mean, mean, atol=1e-12)
    live = CepstralNormalizer(ref_mean)  # frame by frame, as live
    frames = np.vstack([live.process(c[i : i + 1], loud[i : i + 1]) for i in range(60)])
    np.testing.assert_allclose(frames, np.array(want[:60]), atol=1e-12)


@pytest.mark.parametrize("mode", ["offline", "causal"])
def test_blocks_and_streamed_file_give_the_one_shot_track(features, mode):
    whole = map_features(features, mode=mode)
    blocks = map_features(features, mode=mode, block_frames=37)
    np.testing.assert_allclose(blocks.contractions, whole.contractions, atol=1e-12)
    np.testing.assert_allclose(blocks.jaw_angle, whole.jaw_angle, atol=1e-12)
    # a file is analysed block by block (bounded memory): the track of the loaded samples
    streamed = speech_to_track(sample_path(), mode=mode)
    np.testing.assert_allclose(streamed.contractions, whole.contractions, atol=1e-9)
    np.testing.assert_allclose(streamed.jaw_angle, whole.jaw_angle, atol=1e-9)


def test_frame_outputs_in_blocks_equal_the_network_on_the_whole_input():
    """mapping.frame_outputs builds the stacked inputs a block at a time: the same outputs as
    the network on model_inputs() of the whole recording, for any block size."""
    from lipmotion.audio import ANALYSIS_RATE, load, sample_path
    from lipmotion.features import analyze
    from lipmotion.mapping.mapper import frame_outputs, model_inputs
    from lipmotion.mapping.model import model_or_default

    f = analyze(load(sample_path(), rate=ANALYSIS_RATE))
    model = model_or_default(None, "offline")
    whole = model.forward(model_inputs(f, model)[0])
    for block in (4096, 100, 37):
        got = frame_outputs(f, model, block_frames=block)
        assert got.shape == whole.shape and np.allclose(got, whole, rtol=0, atol=1e-12), block


def test_map_features_returns_the_frame_outputs_it_computed(features):
    """map_features(return_outputs=True) gives the network's outputs that frame_outputs computes
    on its own (what transcript mode reads), in both modes, with the same track as without."""
    from lipmotion.mapping.mapper import frame_outputs
    from lipmotion.mapping.model import model_or_default

    for mode in ("offline", "causal"):
        track, outputs = map_features(features, mode=mode, return_outputs=True, block_frames=97)
        want = frame_outputs(features, model_or_default(None, mode))
        assert outputs.shape == want.shape == (features.n_frames, want.shape[1])
        np.testing.assert_allclose(outputs, want, rtol=0, atol=1e-12)
        plain = map_features(features, mode=mode, block_frames=97)
        np.testing.assert_array_equal(track.jaw_angle, plain.jaw_angle)
        np.testing.assert_array_equal(track.contractions, plain.contractions)
    _, none = map_features(features.slice(0, 0), return_outputs=True)
    assert none.shape == (0, want.shape[1])


def test_model_spectrum_by_tables_matches_the_zero_padded_fft(features):
    """_inverse_filter_power's DFT by cosine and sine tables is the rfft it replaced."""
    from lipmotion.features import _inverse_filter_power

    a = features.lpc
    for n_fft in (256, 512, 1024):
        want = np.maximum(np.abs(np.fft.rfft(np.hstack([np.ones((a.shape[0], 1)), -a]),
                                             n=n_fft, axis=1)) ** 2, 1e-12)
        np.testing.assert_allclose(_inverse_filter_power(a, n_fft), want, rtol=1e-10)


def test_frames_split_over_threads_give_the_values_of_one_thread(monkeypatch):
    """Per-frame work split over threads is one thread's: the analysis bit for bit, the speech
    band and the formants to the rounding of a matrix product, for a recording long enough to
    be split."""
    from lipmotion import threads
    from lipmotion.features import speech_band_db

    audio = load(sample_path())
    long = dataclasses.replace(audio, samples=np.tile(audio.samples, 8))
    monkeypatch.setattr(threads, "THREADS", 1)
    one = analyze(long)
    assert one.n_frames > 3 * threads._THREADED_ABOVE
    one_band = speech_band_db(one.energy_db, one.lpc, one.rate)
    one_fmt = formants(one.lpc, one.rate, 50.0)
    monkeypatch.setattr(threads, "THREADS", 3)
    monkeypatch.setattr(threads, "_POOLS", {})
    many = analyze(long)
    assert threads._POOLS  # it was split
    for name in ("energy", "energy_db", "lpc", "lpcc", "voicing"):
        np.testing.assert_array_equal(getattr(many, name), getattr(one, name), err_msg=name)
    np.testing.assert_allclose(speech_band_db(one.energy_db, one.lpc, one.rate), one_band,
                               rtol=1e-12)
    np.testing.assert_allclose(formants(one.lpc, one.rate, 50.0), one_fmt, rtol=0, atol=1e-9)


def test_a_forked_child_splits_frames_with_threads_of_its_own(monkeypatch):
    """After a fork the parent's helper threads are gone: the child makes its own pool instead
    of waiting on the parent's forever."""
    import multiprocessing

    from lipmotion import threads

    if "fork" not in multiprocessing.get_all_start_methods():
        pytest.skip("no fork here")
    monkeypatch.setattr(threads, "THREADS", 2)
    frames = np.arange(4 * threads._THREADED_ABOVE, dtype=float)[:, None]
    np.testing.assert_array_equal(threads.per_frame(np.square, frames), frames ** 2)
    assert 2 in threads._POOLS  # the parent has its pool now
    with multiprocessing.get_context("fork").Pool(1) as pool:
        got = pool.apply_async(threads.per_frame, (np.square, frames)).get(timeout=60)
    np.testing.assert_array_equal(got, frames ** 2)


def test_the_offline_closure_is_averaged_with_the_natural_readout(features):
    """The shipped offline model's ClosureReadout moves its closures (a model without one maps
    otherwise), blocks or not; the causal model has none."""
    import dataclasses

    from lipmotion.mapping.model import model_or_default

    offline = model_or_default(None, "offline")
    assert offline.closure_readout is not None
    assert model_or_default(None, "causal").closure_readout is None
    plain = dataclasses.replace(offline, closure_readout=None)
    with_it = map_features(features, mode="offline")
    without = map_features(features, mode="offline", model=plain)
    assert np.abs(with_it.contractions - without.contractions).max() > 0.01
    blocks = map_features(features, mode="offline", block_frames=23)
    np.testing.assert_allclose(blocks.contractions, with_it.contractions, rtol=0, atol=1e-12)
