"""Speaker calibration: one recording per vowel -> a :class:`~lipmotion.mapping.profile.Profile`.

Each recording holds one sustained vowel (``a`` as in father, ``e`` as in
bed, ``i`` as in see, ``o`` as in go, ``u`` as in boot); any subset of at
least one works, all five work best. From them:

* **level**: ``speech_db`` = the median over the vowels of each file's 90th
  percentile frame energy (dB). It starts the speech-level tracker, so the
  first syllable of a quiet speaker already opens fully.
* **cepstrum.scale** (two or more vowels): the least-squares scale s that maps
  the speaker's vowel means (minus their mean) onto the model's
  ``vowel_prototypes``, the same five vowels held by the training voices
  (minus each voice's mean; ``tools/train_mapping.py``), one number for all
  coefficients (five points do not support more), clipped to 0.5..2: a simple
  normalisation of the speaker's vowel space onto the model's.

What a profile does, measured (``python benchmarks/accuracy.py --calibrated``:
each held-out synthetic voice calibrated from its own five held vowels) is in
the benchmark's table. Calibration does not start the noise-floor tracker at
the calibration room's floor (a quieter room held the mouth open in the pauses)
nor the cepstral-mean tracker at the speaker's mean (the network expects
cepstra not yet normalised): both made the mapping worse (docs/experiments.md).

A profile may still set ``cepstrum.mean`` by hand; ``level.noise_floor_db``
is read (older profiles have it) but not used.

:func:`record_vowels` runs a guided microphone session (prompts for each
vowel, records it) with the optional ``sounddevice`` package.
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable, Iterable, Mapping

import numpy as np

from ..audio import ANALYSIS_RATE, Audio, load
from ..errors import LipmotionError
from ..features import analyze, speech_band_db
from ..io import require_file
from .model import FrameModel, default_model
from .profile import N_CEPSTRUM, SCALE_RANGE, Profile

#: Calibration vowels and a prompt word for each.
VOWELS: dict[str, str] = {
    "a": "a as in 'father'",
    "e": "e as in 'bed'",
    "i": "i as in 'see'",
    "o": "o as in 'go'",
    "u": "u as in 'boot'",
}


def _audio(source):

    if isinstance(source, Audio):
        return source.at_rate(ANALYSIS_RATE)

    require_file(source, "vowel recording")
    return load(source, rate=ANALYSIS_RATE)


def vowel_statistics(source) -> dict:
    """Energy and mean LPCC of the steady part of one vowel recording.

    The steady part is the frames within 10 dB of the recording's 95th
    percentile energy. Raises :class:`LipmotionError` if the recording is
    (nearly) silent or has fewer than 10 such frames (0.1 s).
    """

    audio = _audio(source)
    name = audio.path or "vowel recording"
    f = analyze(audio, voicing=False)  # level and cepstrum only
    e = speech_band_db(f.energy_db, f.lpc, f.rate)
    top = float(np.percentile(e, 95))
    if top < -70.0:
        raise LipmotionError(f"{name}: the recording is silent ({top:.0f} dB); record the vowel "
                             "louder or closer to the microphone")
    steady = e > top - 10.0
    if steady.sum() < 10:
        raise LipmotionError(f"{name}: less than 0.1 s of steady vowel; hold the vowel for 1-2 s")
    return {
        "lpcc": f.lpcc[steady, :12].mean(axis=0),
        "energy_db": float(np.percentile(e, 90)),
        "frames": int(steady.sum()),
        "file": audio.path or "",
    }


def calibrate(vowels: Mapping[str, Iterable | str | os.PathLike], name: str = "",
              model: FrameModel | None = None) -> Profile:
    """Build a speaker profile from vowel recordings.

    Parameters
    ----------
    vowels : mapping
        Vowel name (``a``, ``e``, ``i``, ``o``, ``u``) -> one recording (path
        or :class:`~lipmotion.audio.Audio`) or a list of them.
    name : str
        Free text stored in the profile.
    model : FrameModel, optional
        The model the profile adapts (default: the shipped causal one, whose cepstral reference
        and vowel prototypes the offline one shares, so the profile serves both modes).

    Returns
    -------
    Profile
    """
    model = model or default_model()
    if not vowels:
        raise LipmotionError("calibration needs at least one vowel recording (e.g. a=a.wav)",
                             parameter="vowels")
    stats: dict[str, list[dict]] = {}
    for v, sources in vowels.items():
        if v not in VOWELS:
            raise LipmotionError(f"unknown calibration vowel {v!r}; use one of {', '.join(VOWELS)}")
        if isinstance(sources, str | os.PathLike) or hasattr(sources, "samples"):
            sources = [sources]
        stats[v] = [vowel_statistics(s) for s in sources]
        if not stats[v]:
            raise LipmotionError(f"vowel {v!r} has no recording")
    means = {v: np.mean([s["lpcc"] for s in ss], axis=0) for v, ss in stats.items()}
    levels = [np.median([s["energy_db"] for s in ss]) for ss in stats.values()]
    speech_db = float(np.median(levels))
    protos = {v: np.asarray(p)[:N_CEPSTRUM] for v, p in model.vowel_prototypes.items()}
    known = [v for v in means if v in protos]
    scale = None
    if len(known) >= 2:
        a = np.array([means[v][:N_CEPSTRUM] for v in known])
        b = np.array([protos[v] for v in known])
        a, b = a - a.mean(axis=0), b - b.mean(axis=0)
        num = float(np.sum(a * b))
        den = float(np.sum(a * a))
        scale = np.full(N_CEPSTRUM, num / den if den > 1e-9 else 1.0)
        scale = np.clip(scale, *SCALE_RANGE)
    provenance = {
        v: {"files": [s["file"] for s in ss], "energy_db": round(float(np.median(
            [s["energy_db"] for s in ss])), 2), "frames": int(sum(s["frames"] for s in ss))}
        for v, ss in stats.items()
    }
    return Profile(name=name, speech_db=speech_db, cepstrum_scale=scale, vowels=provenance)


def record_vowels(vowels: Iterable[str] = tuple(VOWELS), seconds: float = 2.0,
                  device: str | int | None = None, say: Callable[[str], None] = print,
                  countdown_s: float = 1.0) -> dict:
    """Guided microphone session: prompt for each vowel, record it, return Audio per vowel.

    Needs the optional ``sounddevice`` package (``pip install lipmotion[live]``)
    and a working input device.
    """
    try:
        import sounddevice as sd
    except (ImportError, OSError) as exc:
        raise LipmotionError(
            f"microphone calibration needs the sounddevice package and PortAudio ({exc}); "
            "pip install sounddevice, or give vowel recordings", parameter="vowels") from None

    out = {}
    for v in vowels:
        if v not in VOWELS:
            raise LipmotionError(f"unknown calibration vowel {v!r}; use one of {', '.join(VOWELS)}")
        say(f"Say and hold the vowel {VOWELS[v]} for {seconds:g} seconds, starting now...")
        time.sleep(countdown_s)
        try:
            rec = sd.rec(int(seconds * ANALYSIS_RATE), samplerate=ANALYSIS_RATE, channels=1,
                         dtype="float32", device=device)
            sd.wait()
        except Exception as exc:  # PortAudio errors have their own types
            raise LipmotionError(f"could not record from the microphone: {exc}") from None
        out[v] = Audio(np.asarray(rec).ravel(), ANALYSIS_RATE)
        say("  recorded.")
    return out
