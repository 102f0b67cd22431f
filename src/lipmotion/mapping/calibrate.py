"""Speaker calibration: one recording per vowel -> a :class:`~lipmotion.mapping.profile.Profile`.

Each recording holds one sustained vowel (``a`` as in father, ``e`` as in
bed, ``i`` as in see, ``o`` as in go, ``u`` as in boot); any subset of at
least one works, all five work best. From them:

* **level**: ``speech_db`` = the median over the vowels of each file's 90th
  percentile frame energy (dB), ``noise_floor_db`` = the 5th percentile of all
  frames if the files contain silence, else ``speech_db - 40``. They start the
  adaptive level trackers, so the first syllable of a quiet speaker already
  opens fully.
* **cepstrum.mean**: the speaker's long-term LPCC mean, estimated as the mean
  of the vowel means plus the training voices' offset between their speech
  mean and their vowel mean. It starts the cepstral-mean tracker.
* **cepstrum.scale** (two or more vowels): the least-squares scale s that maps
  the speaker's vowel means (minus their mean) onto the training voices' vowel
  prototypes (minus theirs), one number for all coefficients (five points do
  not support more), clipped to 0.5..2: a simple normalisation of the
  speaker's vowel space onto the model's.

:func:`record_vowels` runs a guided microphone session (prompts for each
vowel, records it) with the optional ``sounddevice`` package.
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable, Iterable, Mapping

import numpy as np

from ..errors import LipmotionError
from .model import FrameModel, default_model, speech_band_db
from .profile import SCALE_RANGE, Profile

#: Calibration vowels and a prompt word for each.
VOWELS: dict[str, str] = {
    "a": "a as in 'father'",
    "e": "e as in 'bed'",
    "i": "i as in 'see'",
    "o": "o as in 'go'",
    "u": "u as in 'boot'",
}


def _audio(source):
    from ..audio import ANALYSIS_RATE, Audio, load, resample

    if isinstance(source, Audio):
        if source.rate == ANALYSIS_RATE:
            return source
        return Audio(resample(source.samples, source.rate, ANALYSIS_RATE), ANALYSIS_RATE,
                     source.source_rate, source.path)
    from ..io import require_file

    require_file(source, "vowel recording")
    return load(source, rate=ANALYSIS_RATE)


def vowel_statistics(source) -> dict:
    """Energy and mean LPCC of the steady part of one vowel recording.

    The steady part is the frames within 10 dB of the recording's 95th
    percentile energy. Raises :class:`LipmotionError` if the recording is
    (nearly) silent or has fewer than 10 such frames (0.1 s).
    """
    from ..features import analyze

    audio = _audio(source)
    name = audio.path or "vowel recording"
    f = analyze(audio)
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
        "quiet_db": float(np.percentile(e, 5)),
        "frames": int(steady.sum()),
        "file": audio.path or "",
        "silence": bool((e < top - 30.0).sum() >= 10),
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
        The model the profile adapts (default: the shipped one).

    Returns
    -------
    Profile
    """
    model = model or default_model()
    if not vowels:
        raise LipmotionError("calibration needs at least one vowel recording (e.g. --vowel a=a.wav)")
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
    quiet = [s["quiet_db"] for ss in stats.values() for s in ss if s["silence"]]
    floor_db = float(np.min(quiet)) if quiet else speech_db - 40.0
    floor_db = min(floor_db, speech_db - 20.0)

    protos = {v: np.asarray(p) for v, p in model.vowel_prototypes.items()}
    known = [v for v in means if v in protos]
    spk_vowel_mean = np.mean([means[v] for v in means], axis=0)
    if protos:
        proto_mean = np.mean([protos[v] for v in (known or protos)], axis=0)
        speech_mean = spk_vowel_mean + (model.lpcc_mean - proto_mean)
    else:
        speech_mean = spk_vowel_mean
    scale = None
    if len(known) >= 2:
        a = np.array([means[v] - np.mean([means[k] for k in known], axis=0) for v in known])
        b = np.array([protos[v] - proto_mean for v in known])
        num = float(np.sum(a * b))
        den = float(np.sum(a * a))
        scale = np.full(a.shape[1], num / den if den > 1e-9 else 1.0)
        scale = np.clip(scale, *SCALE_RANGE)
    provenance = {
        v: {"files": [s["file"] for s in ss], "energy_db": round(float(np.median(
            [s["energy_db"] for s in ss])), 2), "frames": int(sum(s["frames"] for s in ss))}
        for v, ss in stats.items()
    }
    return Profile(name=name, speech_db=speech_db, noise_floor_db=floor_db,
                   cepstrum_mean=speech_mean, cepstrum_scale=scale, vowels=provenance)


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
            "pip install sounddevice, or pass recordings with --vowel a=a.wav") from None
    from ..audio import ANALYSIS_RATE, Audio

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
