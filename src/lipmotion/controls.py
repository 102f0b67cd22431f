"""The control vector V = (m_1 .. m_11, theta) and the control track.

The control track is the one central time series of lipmotion: every renderer,
exporter and streamer takes a :class:`ControlTrack`. A track holds, per frame,
the contraction of each of the paper's 11 muscles (dimensionless, 0 = rest,
1 = full contraction) and the jaw rotation angle in degrees (0 = closed, positive
opens the mouth).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .errors import LipmotionError

#: The paper's muscles (Table 1), in the order used by every array in lipmotion.
MUSCLE_NAMES: tuple[str, ...] = (
    "orbicularis_oris",
    "risorius_left",
    "risorius_right",
    "levator_labii_superioris_left",
    "levator_labii_superioris_right",
    "depressor_labii_inferioris_left",
    "depressor_labii_inferioris_right",
    "zygomaticus_major_left",
    "zygomaticus_major_right",
    "depressor_anguli_oris_left",
    "depressor_anguli_oris_right",
)

#: Number of muscles n in V = (m_1 .. m_n, theta).
N_MUSCLES: int = len(MUSCLE_NAMES)

#: Name of the jaw rotation control (degrees).
JAW_ANGLE: str = "jaw_angle"

#: All control names: the 11 contractions, then the jaw angle.
CONTROL_NAMES: tuple[str, ...] = MUSCLE_NAMES + (JAW_ANGLE,)

#: Largest jaw angle lipmotion accepts, degrees (a human jaw opens ~25-30 degrees).
MAX_JAW_ANGLE_DEG: float = 35.0


def control_range(name: str) -> tuple[float, float]:
    """The values a control may take: contractions 0..1, the jaw 0..MAX_JAW_ANGLE_DEG degrees."""
    if name == JAW_ANGLE:
        return 0.0, MAX_JAW_ANGLE_DEG
    muscle_index(name)
    return 0.0, 1.0


def check_control(name: str, value: float) -> float:
    """``value`` if it is within :func:`control_range`; a one-line error giving the range otherwise.

    Beyond the range the face model tears (a 200-degree jaw, a contraction of 5).
    """
    lo, hi = control_range(name)
    value = float(value)
    if not lo <= value <= hi:
        unit = " degrees" if name == JAW_ANGLE else ""
        raise LipmotionError(f"control {name}={value:g} is out of range; use {lo:g} to {hi:g}{unit}")
    return value


def muscle_index(name: str) -> int:
    """Index of a muscle in :data:`MUSCLE_NAMES`; a clear error for an unknown name."""
    try:
        return MUSCLE_NAMES.index(name)
    except ValueError:
        raise LipmotionError(
            f"unknown muscle {name!r}; known controls: {', '.join(CONTROL_NAMES)}"
        ) from None


@dataclass(frozen=True)
class ControlVector:
    """One frame of controls: V = (contractions [11], jaw angle in degrees)."""

    contractions: np.ndarray
    jaw_angle: float = 0.0

    @classmethod
    def rest(cls) -> ControlVector:
        """V = 0: the neutral face."""
        return cls(np.zeros(N_MUSCLES), 0.0)

    @classmethod
    def from_dict(cls, values: dict[str, float]) -> ControlVector:
        """Build from ``{"risorius_left": 0.6, "jaw_angle": 12, ...}``; others are 0."""
        contractions = np.zeros(N_MUSCLES)
        jaw = 0.0
        for name, value in values.items():
            value = float(value)
            if not np.isfinite(value):
                raise LipmotionError(f"control {name} must be a finite number, got {value}")
            if name == JAW_ANGLE:
                jaw = value
            else:
                contractions[muscle_index(name)] = value
        return cls(contractions, jaw)

    def as_dict(self) -> dict[str, float]:
        d = {n: float(c) for n, c in zip(MUSCLE_NAMES, self.contractions, strict=True)}
        d[JAW_ANGLE] = float(self.jaw_angle)
        return d


@dataclass(frozen=True)
class ControlTrack:
    """V over time: what the mapping produces and everything downstream consumes.

    Attributes
    ----------
    times : ndarray, shape (T,)
        Frame times in seconds, strictly increasing.
    contractions : ndarray, shape (T, 11)
        Muscle contractions in :data:`MUSCLE_NAMES` order, dimensionless, 0 = rest.
    jaw_angle : ndarray, shape (T,)
        Jaw rotation in degrees, 0 = closed.
    duration : float
        Length of the audio the track belongs to, seconds (>= last time).
    """

    times: np.ndarray
    contractions: np.ndarray
    jaw_angle: np.ndarray
    duration: float

    def __post_init__(self) -> None:
        times = np.asarray(self.times, dtype=np.float64)
        contractions = np.asarray(self.contractions, dtype=np.float64)
        jaw = np.asarray(self.jaw_angle, dtype=np.float64)
        if times.ndim != 1:
            raise LipmotionError("a control track's times must be 1-D")
        if contractions.shape != (times.size, N_MUSCLES):
            raise LipmotionError(
                f"contractions must have shape ({times.size}, {N_MUSCLES}), got {contractions.shape}"
            )
        if jaw.shape != times.shape:
            raise LipmotionError(f"jaw_angle must have shape {times.shape}, got {jaw.shape}")
        object.__setattr__(self, "times", times)
        object.__setattr__(self, "contractions", contractions)
        object.__setattr__(self, "jaw_angle", jaw)
        object.__setattr__(self, "duration", float(self.duration))

    def __len__(self) -> int:
        return self.times.size

    @property
    def n_frames(self) -> int:
        return self.times.size

    @classmethod
    def rest(cls, times: np.ndarray, duration: float | None = None) -> ControlTrack:
        """A track that stays at V = 0."""
        times = np.asarray(times, dtype=np.float64)
        dur = float(times[-1]) if duration is None and times.size else float(duration or 0.0)
        return cls(times, np.zeros((times.size, N_MUSCLES)), np.zeros(times.size), dur)

    def frame(self, index: int) -> ControlVector:
        """The control vector of one frame."""
        return ControlVector(self.contractions[index].copy(), float(self.jaw_angle[index]))

    def muscle(self, name: str) -> np.ndarray:
        """The contraction curve of one muscle (or the jaw angle), shape (T,)."""
        if name == JAW_ANGLE:
            return self.jaw_angle
        return self.contractions[:, muscle_index(name)]

    def controls(self) -> np.ndarray:
        """All controls as one array, shape (T, 12): contractions then jaw angle."""
        return np.column_stack([self.contractions, self.jaw_angle])

    def at_rest(self) -> np.ndarray:
        """(T,) bool: the frames where every control is exactly 0, as the mapping holds the
        mouth in pauses."""
        return (self.jaw_angle == 0) & ~np.any(self.contractions, axis=1)

    def at(self, times: np.ndarray) -> ControlTrack:
        """The track sampled at other times (linear interpolation, held at the ends)."""
        times = np.asarray(times, dtype=np.float64)
        if self.times.size == 0:
            return ControlTrack.rest(times, self.duration)
        c = np.empty((times.size, N_MUSCLES))
        for j in range(N_MUSCLES):
            c[:, j] = np.interp(times, self.times, self.contractions[:, j])
        jaw = np.interp(times, self.times, self.jaw_angle)
        return ControlTrack(times, c, jaw, self.duration)

    def resample(self, fps: float) -> ControlTrack:
        """The track at a frame rate: frame k at time k / fps, from 0 to the duration
        (:func:`frame_times`; ``fps`` checked by :func:`check_fps`)."""
        return self.at(frame_times(self.duration, check_fps(fps)))


#: The highest frame rate of a track or an export, frames/s (a video's: MAX_VIDEO_FPS).
MAX_FPS: float = 1000.0

#: The highest frame rate of a rendered video, frames/s.
MAX_VIDEO_FPS: float = 240.0


def check_fps(fps, maximum: float = MAX_FPS) -> float:
    """``fps`` as a float, frames/s: a :class:`LipmotionError` unless 1 <= fps <= ``maximum``."""
    try:
        rate = float(fps)
    except (TypeError, ValueError):
        raise LipmotionError(f"frame rate {fps!r} is not a number; give frames/s") from None
    if not (math.isfinite(rate) and 1.0 <= rate <= maximum):
        raise LipmotionError(f"frame rate {rate:g} frames/s: use 1-{maximum:g} frames/s")
    return rate


def frame_times(duration: float, fps: float, span: bool = False) -> np.ndarray:
    """The one frame grid: frame k at time k / fps, seconds, shape (n,).

    Parameters
    ----------
    duration : float
        Seconds to cover.
    fps : float
        Frames per second (checked by the caller: :func:`check_fps`).
    span : bool
        False: floor(duration * fps) + 1 samples from 0 to ``duration`` inclusive (a track,
        animation keys). True: ceil(duration * fps) frames, at least one, each shown for
        1 / fps, so together they last between ``duration`` and ``duration + 1 / fps`` (video).
    """
    fps = float(fps)
    if span:
        n = max(1, math.ceil(float(duration) * fps - 1e-6))
    else:
        n = int(np.floor(duration * fps + 1e-9)) + 1
    return np.arange(n) / fps
