"""The training recordings' variants: recording conditions and speed perturbation, all seeded.

Each utterance is used as recorded, in :data:`CONDITION_VARIANTS` recording-condition variants
(:func:`conditions`: a spectral tilt, low-frequency rumble, a short synthetic room
reverberation, a high-pass or band-limited channel of Butterworth order 1-4, low corner
80-600 Hz, high corner 2.8-5.4 kHz, or background noise at 15-35 dB SNR), and read at each of
:data:`SPEED_FACTORS` times its sample rate (:func:`speed_perturb`; speed perturbation, Ko et
al. 2015: formants, pitch and tempo x alpha), clean or in a condition variant. Natural speech
of many speakers (the project's speechocean762 set) has fewer condition variants and no speed
versions: its speakers already span children's and men's vocal tracts.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Iterator, Sequence

import numpy as np
from scipy.signal import butter, lfilter, sosfilt

from .corpus import Utterance

#: Speed-perturbation factors (speaker diversity): x1.12/x1.24 beat 0.88/1.12 on new speakers.
SPEED_FACTORS = (1.12, 1.24)
#: Recording-condition variants of each utterance (natural speech: ``natural_variants``).
CONDITION_VARIANTS = 2


def conditions(x: np.ndarray, rate: int, seed: int) -> np.ndarray:
    """A recording-condition variant of x (tilt, rumble, reverberation, band limit, noise), seeded."""
    rng = np.random.default_rng(seed)
    y = np.asarray(x, np.float64)
    kind = rng.integers(0, 5)
    if kind == 0:  # spectral tilt
        a = rng.uniform(0.3, 0.95)
        y = lfilter([1.0, -a], [1.0], y) if rng.random() < 0.5 else lfilter([1.0 - a], [1.0, -a], y)
    elif kind == 1:  # low-frequency rumble (e.g. traffic, HVAC, handling)
        sos = butter(4, rng.uniform(40, 90), "low", fs=rate, output="sos")
        noise = sosfilt(sos, rng.standard_normal(y.size))
        noise *= 10 ** (rng.uniform(-45, -20) / 20) / (np.sqrt(np.mean(noise**2)) + 1e-12)
        y = y + noise
    elif kind == 2:  # a small room
        rt60 = rng.uniform(0.15, 0.5)
        n = int(rt60 * rate)
        ir = rng.standard_normal(n) * np.exp(-6.9 * np.arange(n) / n)
        ir = 0.3 * ir / np.sqrt(np.sum(ir**2))
        ir[0] = 1.0
        y = np.convolve(y, ir)[: y.size]
    elif kind == 3:  # a high-pass (small microphones, calls) or a band limit (telephone, small
        order = int(rng.integers(1, 5))  # loudspeaker, cheap microphone)
        lo = float(np.exp(rng.uniform(np.log(80.0), np.log(600.0))))
        if rng.random() < 0.5:
            y = sosfilt(butter(order, lo, "high", fs=rate, output="sos"), y)
        else:
            hi = rng.uniform(2800, 5400)
            y = sosfilt(butter(order, [lo, hi], "bandpass", fs=rate, output="sos"), y)
    else:  # broadband background noise (pinkish) at 15-35 dB SNR
        noise = lfilter([1.0], [1.0, -rng.uniform(0.0, 0.95)], rng.standard_normal(y.size))
        speech = np.sqrt(np.mean(y[np.abs(y) > 0.1 * np.max(np.abs(y))] ** 2))
        noise *= speech * 10 ** (-rng.uniform(15, 35) / 20) / (np.sqrt(np.mean(noise**2)) + 1e-12)
        y = y + noise
    peak = np.max(np.abs(y)) + 1e-12
    return (y / max(peak, 1.0)).astype(np.float32)


def speed_perturb(u: Utterance, alpha: float) -> Utterance:
    """u with its samples read at rate * alpha: every frequency x alpha, every time / alpha."""
    rate = int(round(u.rate * alpha))
    k = rate / u.rate
    phones = [(s / k, e / k, lab) for s, e, lab in u.phones]
    return dataclasses.replace(u, name=f"{u.name}@{alpha:g}", rate=rate, phones=phones)


def versions(utts: Sequence[tuple[Utterance, str]], seed: int,
             natural: Callable[[str], bool] | None = None, natural_variants: int = 1,
             speed_factors: Sequence[float] = SPEED_FACTORS
             ) -> Iterator[tuple[Utterance, str]]:
    """Every version of every utterance trained on, as (utterance, its label set), one at a time.

    First each utterance in order, as recorded and then in its :data:`CONDITION_VARIANTS`
    condition variants (named ``<name>~0``, ``<name>~1``); then, after all of them, the
    speed-perturbed versions (``<name>@1.12``), every third one clean and the others in a
    condition variant. The variant of utterance ``i`` is seeded by ``seed * 1000 + 10 * i + v``,
    so adding utterances at the end keeps the earlier ones' variants.

    Parameters
    ----------
    utts : sequence of (Utterance, labels)
        ``labels`` is the phone set of its phones (``"arpabet"`` or ``"espeak"``).
    seed : int
    natural : callable, optional
        ``natural(name)`` is True for natural speech of many speakers: ``natural_variants``
        condition variants, no speed versions.
    speed_factors : sequence of float
    """
    natural = natural or (lambda name: False)
    for i, (u, labels) in enumerate(utts):
        yield u, labels
        for v in range(natural_variants if natural(u.name) else CONDITION_VARIANTS):
            x = conditions(u.samples, u.rate, seed * 1000 + 10 * i + v)
            yield dataclasses.replace(u, name=f"{u.name}~{v}", samples=x), labels
    # the speed-perturbed versions, after all the originals (the training-fit report samples those)
    for j, alpha in enumerate(speed_factors):
        for i, (u, labels) in enumerate(utts):
            if natural(u.name):
                continue
            v = speed_perturb(u, alpha)
            if (i + j) % 3 != 0:
                v = dataclasses.replace(v, samples=conditions(
                    v.samples, v.rate, seed * 1000 + 10 * i + CONDITION_VARIANTS + j))
            yield v, labels
