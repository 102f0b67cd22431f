"""Muscle dynamics: muscles are slow, so each control follows its target with
its own attack (rising) and release (falling) time constant.

Per control j and frame, with target x and state y::

    tau = attack_j if x > y else release_j
    y  += (1 - exp(-dt / tau)) * (x - y)
    y   = 0 if x == 0 and |y| < snap_j          (the face comes to rest exactly)

A one-pole follower per control, causal and stateful; chunked input gives the
same output as one call. The time constants (20-80 ms) let the mouth follow 4-6
syllables per second (a 6 Hz syllable has a 170 ms period) while removing the
frame-to-frame jitter of the acoustic estimates.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..controls import CONTROL_NAMES, MUSCLE_NAMES
from ..errors import LipmotionError


def per_control(values: dict[str, float], default: float) -> np.ndarray:
    """One value per :data:`CONTROL_NAMES` from ``{control or muscle name: value}``.

    A muscle name without ``_left``/``_right`` sets both sides; controls not named get
    ``default``. Raises :class:`~lipmotion.errors.LipmotionError` for a name that is neither.
    """
    stems = [name.replace("_left", "").replace("_right", "") for name in CONTROL_NAMES]
    unknown = sorted(set(values) - set(CONTROL_NAMES) - set(stems))
    if unknown:
        raise LipmotionError(f"unknown control {unknown[0]!r}; use one of {', '.join(dict.fromkeys(stems))}")
    out = np.full(len(CONTROL_NAMES), default)
    for i, (name, stem) in enumerate(zip(CONTROL_NAMES, stems, strict=True)):
        if name in values:
            out[i] = values[name]
        elif stem in values:
            out[i] = values[stem]
    return out


#: Default attack / release time constants, seconds, by muscle (left/right share one). The
#: sphincter's are 0.6 of the other slow muscles' (50/70 ms): the frame model's rounding is
#: already smooth, and slower it lagged the rounded vowels (docs/experiments.md).
ATTACK_S: dict[str, float] = {
    "orbicularis_oris": 0.030, "risorius": 0.045, "levator_labii_superioris": 0.030,
    "depressor_labii_inferioris": 0.030, "zygomaticus_major": 0.060,
    "depressor_anguli_oris": 0.050, "jaw_angle": 0.030,
}
RELEASE_S: dict[str, float] = {
    "orbicularis_oris": 0.042, "risorius": 0.060, "levator_labii_superioris": 0.020,
    "depressor_labii_inferioris": 0.020, "zygomaticus_major": 0.080,
    "depressor_anguli_oris": 0.060, "jaw_angle": 0.020,
}
#: Below this a control with a zero target snaps to 0 (contraction units; degrees for the jaw).
SNAP: dict[str, float] = {name: 0.01 for name in MUSCLE_NAMES} | {"jaw_angle": 0.1}
#: Blocks of at least this many frames copy a twin control's output (``MuscleDynamics.process``).
_TWINS_ABOVE = 16


@dataclass(frozen=True)
class DynamicsParams:
    """Attack/release time constants (s) and snap thresholds, one per control."""

    attack_s: np.ndarray
    release_s: np.ndarray
    snap: np.ndarray

    @classmethod
    def default(cls, scale: float = 1.0) -> DynamicsParams:
        """The defaults, with all time constants multiplied by ``scale``."""
        return cls(per_control(ATTACK_S, 0.05) * scale, per_control(RELEASE_S, 0.07) * scale,
                   per_control(SNAP, 0.01))


class MuscleDynamics:
    """Per-control attack/release follower (causal, stateful).

    Parameters
    ----------
    params : DynamicsParams
    frame_rate : float
        Frames per second of the targets.
    """

    def __init__(self, params: DynamicsParams | None = None, frame_rate: float = 100.0):
        self.params = params or DynamicsParams.default()
        dt = 1.0 / float(frame_rate)
        self.k_attack = 1.0 - np.exp(-dt / np.maximum(self.params.attack_s, 1e-6))
        self.k_release = 1.0 - np.exp(-dt / np.maximum(self.params.release_s, 1e-6))
        self.state = np.zeros(len(CONTROL_NAMES))
        # per control, the earlier controls with the same constants (its left/right twin)
        same = list(zip(self.k_attack.tolist(), self.k_release.tolist(),
                        self.params.snap.tolist(), strict=True))
        self._twins = [[i for i in range(j) if same[i] == same[j]] for j in range(len(same))]

    def process(self, targets: np.ndarray) -> np.ndarray:
        """Follow targets (T, 12) -> controls (T, 12)."""
        x = np.asarray(targets, dtype=np.float64).reshape(-1, len(CONTROL_NAMES))
        # control by control over the frames in plain floats: the same arithmetic as numpy on
        # 12-vectors, bit for bit, without its per-call overhead (8 times as fast; frame by
        # frame over the 12 controls was 5 times)
        out = np.empty_like(x)
        state = self.state.tolist()
        # a left/right pair with the same constants, state and targets follows the same path: on
        # long blocks its output is copied, not computed again (the mapping drives both sides
        # alike); for a live block of a few frames the comparison costs more than it saves
        pairs = x.shape[0] >= _TWINS_ABOVE
        for j, (column, ka, kr, snap) in enumerate(zip(
                x.T.tolist(), self.k_attack.tolist(), self.k_release.tolist(),
                self.params.snap.tolist(), strict=True)):
            twin = next((i for i in self._twins[j] if self.state[i] == self.state[j]
                         and np.array_equal(x[:, i], x[:, j])), None) if pairs else None
            if twin is not None:
                out[:, j] = out[:, twin]
                state[j] = state[twin]
                continue
            y = state[j]
            followed = []
            keep = followed.append
            for xj in column:
                y = y + (ka if xj > y else kr) * (xj - y)
                if xj == 0.0 and -snap < y < snap:
                    y = 0.0
                keep(y)
            out[:, j] = followed
            state[j] = y
        self.state = np.array(state, dtype=np.float64)
        return out.reshape(np.shape(targets))
