"""Speaker profiles: a small JSON file that adapts the default mapping to one voice.

Made by ``lipmotion calibrate`` from one recording per vowel
(:func:`lipmotion.mapping.calibrate.calibrate`), used everywhere with
``--profile profile.json``. Every field but ``format`` and ``version`` may be
left out (the default mapping's value is used)::

    {
      "format": "lipmotion-profile",
      "version": 1,
      "name": "alice",                       # free text
      "level": {                             # dB of the short-time energy (full scale = 0 dB)
        "speech_db": -21.5,                  #   typical loud-vowel level: starts the speech-level tracker
        "noise_floor_db": -68.0              #   read but not used (older profiles have it; the
      },                                     #   floor is each recording's own: calibrate.py)
      "cepstrum": {
        "mean": [c1, ..., c12],              # optional, by hand (calibrate does not write it): the
                                             #   speaker's long-term mean LPC cepstrum, which starts
                                             #   the cepstral-mean tracker
        "scale": [s1, ..., s12]              # 0.5..2: per-coefficient scale of the speaker's vowel
                                             #   space onto the training voices' (c - mean) * scale
      },
      "gains": {"open": 1.0, "round": 1.0, "spread": 1.0},   # 0.25..4: scale the lip targets
      "jaw_max_deg": 14.0,                   # jaw angle at full opening, 2..30 degrees
      "vowels": {"a": {"files": ["a.wav"], "energy_db": -20.1, "frames": 81}, ...}   # provenance only
    }

A file that is not JSON, not a lipmotion profile, of a newer version, or has
a field of the wrong type or out of range is refused with a
:class:`~lipmotion.errors.LipmotionError` that names the file and the field.
"""

from __future__ import annotations

import json
import math
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import LipmotionError
from ..io import atomic_output, read_json
from .articulation import JAW_MAX_DEG

PROFILE_FORMAT = "lipmotion-profile"
PROFILE_VERSION = 1
GAIN_RANGE = (0.25, 4.0)
JAW_RANGE = (2.0, 30.0)
N_CEPSTRUM = 12
SCALE_RANGE = (0.5, 2.0)


@dataclass(frozen=True)
class Profile:
    """A speaker profile (see the module docstring for the JSON form).

    Attributes
    ----------
    name : str
    speech_db : float or None
        Start value of the speech-level tracker, dB.
    noise_floor_db : float or None
        Read and written back, not used: the noise floor is each recording's own.
    cepstrum_mean : ndarray (12,) or None
        The speaker's mean LPCC (by hand; ``calibrate`` does not write it); starts the
        cepstral-mean tracker.
    cepstrum_scale : ndarray (12,) or None
        Per-coefficient scale of the mean-normalised LPCC before the frame model.
    gains : dict
        ``open``, ``round``, ``spread`` multipliers.
    jaw_max_deg : float
    vowels : dict
        Calibration provenance, not used by the mapping.
    """

    name: str = ""
    speech_db: float | None = None
    noise_floor_db: float | None = None
    cepstrum_mean: np.ndarray | None = None
    cepstrum_scale: np.ndarray | None = None
    gains: dict = field(default_factory=lambda: {"open": 1.0, "round": 1.0, "spread": 1.0})
    jaw_max_deg: float = JAW_MAX_DEG
    vowels: dict = field(default_factory=dict)

    def to_dict(self) -> dict:
        d: dict = {"format": PROFILE_FORMAT, "version": PROFILE_VERSION, "name": self.name}
        level = {}
        if self.speech_db is not None:
            level["speech_db"] = round(float(self.speech_db), 3)
        if self.noise_floor_db is not None:
            level["noise_floor_db"] = round(float(self.noise_floor_db), 3)
        if level:
            d["level"] = level
        cep = {}
        if self.cepstrum_mean is not None:
            cep["mean"] = [round(float(x), 6) for x in self.cepstrum_mean]
        if self.cepstrum_scale is not None:
            cep["scale"] = [round(float(x), 6) for x in self.cepstrum_scale]
        if cep:
            d["cepstrum"] = cep
        d["gains"] = {k: round(float(v), 4) for k, v in self.gains.items()}
        d["jaw_max_deg"] = round(float(self.jaw_max_deg), 3)
        if self.vowels:
            d["vowels"] = self.vowels
        return d

    @classmethod
    def from_dict(cls, d: object, source: str = "profile") -> Profile:
        """Check and build; every problem is one clear LipmotionError naming ``source``."""
        def bad(what: str) -> LipmotionError:
            return LipmotionError(f"{source}: {what}; make a new one with `lipmotion calibrate`")

        if not isinstance(d, dict):
            raise bad("a profile must be a JSON object")
        if d.get("format") != PROFILE_FORMAT:
            raise bad(f"not a lipmotion speaker profile (\"format\" must be \"{PROFILE_FORMAT}\")")
        version = d.get("version")
        if not isinstance(version, int) or isinstance(version, bool) or version < 1:
            raise bad("\"version\" must be a positive integer")
        if version > PROFILE_VERSION:
            raise LipmotionError(
                f"{source}: profile version {version} is newer than this lipmotion reads "
                f"({PROFILE_VERSION}); upgrade lipmotion")

        def number(value, name: str, lo: float, hi: float) -> float:
            if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
                raise bad(f"\"{name}\" must be a number")
            if not lo <= value <= hi:
                raise bad(f"\"{name}\" = {value} is out of range {lo}..{hi}")
            return float(value)

        def vector(value, name: str, lo: float = -100.0, hi: float = 100.0) -> np.ndarray:
            if not isinstance(value, list) or len(value) != N_CEPSTRUM:
                raise bad(f"\"{name}\" must be a list of {N_CEPSTRUM} numbers")
            return np.array([number(v, name, lo, hi) for v in value])

        name = d.get("name", "")
        if not isinstance(name, str):
            raise bad("\"name\" must be a string")
        level = d.get("level", {})
        if not isinstance(level, dict):
            raise bad("\"level\" must be an object")
        speech = level.get("speech_db")
        floor = level.get("noise_floor_db")
        speech = None if speech is None else number(speech, "level.speech_db", -120.0, 10.0)
        floor = None if floor is None else number(floor, "level.noise_floor_db", -150.0, 10.0)
        if speech is not None and floor is not None and floor >= speech:
            raise bad("\"level.noise_floor_db\" must be below \"level.speech_db\"")
        cep = d.get("cepstrum", {})
        if not isinstance(cep, dict):
            raise bad("\"cepstrum\" must be an object")
        mean = None if cep.get("mean") is None else vector(cep["mean"], "cepstrum.mean")
        scale = None if cep.get("scale") is None else vector(cep["scale"], "cepstrum.scale", *SCALE_RANGE)
        gains_in = d.get("gains", {})
        if not isinstance(gains_in, dict):
            raise bad("\"gains\" must be an object")
        unknown = sorted(set(gains_in) - {"open", "round", "spread"})
        if unknown:
            raise bad(f"unknown gain {unknown[0]!r} (known: open, round, spread)")
        gains = {"open": 1.0, "round": 1.0, "spread": 1.0}
        for k, v in gains_in.items():
            gains[k] = number(v, f"gains.{k}", *GAIN_RANGE)
        jaw = number(d.get("jaw_max_deg", JAW_MAX_DEG), "jaw_max_deg", *JAW_RANGE)
        vowels = d.get("vowels", {})
        if not isinstance(vowels, dict):
            raise bad("\"vowels\" must be an object")
        return cls(name, speech, floor, mean, scale, gains, jaw, vowels)

    def save(self, path: str | os.PathLike) -> Path:
        """Write the profile as JSON (atomically)."""
        with atomic_output(path) as tmp:
            Path(tmp).write_text(json.dumps(self.to_dict(), indent=2) + "\n", encoding="utf-8")
        return Path(path)


def load_profile(path: str | os.PathLike) -> Profile:
    """Read and check a profile file; a one-line LipmotionError for every problem."""
    p = Path(path)
    if not p.exists():
        raise LipmotionError(f"{p}: no such profile; check the path or make one with "
                             "`lipmotion calibrate -o profile.json`")
    if p.is_dir():
        raise LipmotionError(f"{p}: is a folder, expected a profile JSON file")
    from .schema import ProfileSchema

    checked = read_json(p, ProfileSchema, "speaker profile", "make a new one with `lipmotion calibrate`")
    return Profile.from_dict(checked.model_dump(exclude_unset=True), source=str(p))


def as_profile(profile: Profile | str | os.PathLike | dict | None) -> Profile | None:
    """Accept a Profile, a path to one, a dict, or None."""
    if profile is None or isinstance(profile, Profile):
        return profile
    if isinstance(profile, dict):
        return Profile.from_dict(profile)
    return load_profile(profile)
