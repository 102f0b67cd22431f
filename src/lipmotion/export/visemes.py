"""The 15 MPEG-4 / Oculus visemes as weights per frame, from lipmotion's lip state.

Oculus (Meta) Lipsync and many game engines drive a face with 15 visemes: sil
(silence) and PP FF TH DD kk CH SS nn RR aa E ih oh ou, in that order.
lipmotion recognises no phonemes, so it assigns the visemes softly from what a
viseme looks like: how far the lips are apart, how spread or rounded they are,
whether the upper lip is raised. Each frame's weights are >= 0 and sum to 1.

Features (per frame, from :class:`~lipmotion.export.base.LipState`)
--------------------------------------------------------------------
* o, openness = clip(lip gap beyond rest / 0.30, 0, 1) (over face size; 0.30 is wide open)
* s, spread = clip((mouth width - 1) / 0.10, 0, 1) (width over rest width)
* r, rounding = clip(max((1 - width) / 0.15, protrusion / 0.10), 0, 1)
* u, upper-lip raise = clip(mean levator labii superioris contraction, 0, 1)
* a, activity = clip(max(largest contraction / 0.1, jaw angle / 1.5 deg), 0, 1), and 1
  where the lips meet in speech (``LipState.lips_closed``: a p/b/m relaxes every
  muscle for a moment, and is PP, not silence)

Table of prototypes (o, s, r, u)
--------------------------------
=====  =====  ====  ====  ====  ==============================
sil    (the face at rest: weight 1 - a)
PP     0.00   0.0   0.2   0.0   p b m: lips closed
FF     0.10   0.2   0.0   0.8   f v: upper lip raised, nearly closed
TH     0.20   0.2   0.0   0.2   th
DD     0.25   0.3   0.0   0.0   t d
kk     0.35   0.2   0.0   0.0   k g
CH     0.20   0.0   0.7   0.2   ch j sh: lips forward
SS     0.10   0.6   0.0   0.1   s z: teeth close, spread
nn     0.20   0.2   0.1   0.0   n l
RR     0.25   0.0   0.5   0.0   r: slight rounding
aa     0.90   0.2   0.0   0.0   a: wide open
E      0.50   0.6   0.0   0.0   e: open, spread
ih     0.30   0.9   0.0   0.0   i: spread, small opening
oh     0.60   0.0   0.8   0.0   o: open, rounded
ou     0.20   0.0   1.0   0.0   u: small opening, rounded
=====  =====  ====  ====  ====  ==============================

The speech visemes get a * softmax(-d^2 / (2 * 0.15^2)) where d is the
distance to each prototype (openness counted twice, as the most reliable
feature); sil gets 1 - a. TH, DD, kk, nn (and SS) differ mostly in the tongue,
which the lip model does not have, so their weights share out the frames with
their lip posture rather than tell them apart.

File (``visemes-json``)
-----------------------
::

    {"format": "lipmotion-visemes", "version": 1,
     "soundFile": "/abs/path.wav", "duration": 2.5, "fps": 100.0,
     "visemes": ["sil", "PP", ..., "ou"],
     "frames": [{"time": 0.0, "weights": [1.0, 0.0, ...]}, ...]}

``fps`` is the frame rate of ``frames`` (the track's own evenly spaced frames,
or the ``fps`` option); times are seconds, weights have 6 decimals.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from ..result import LipSyncResult
from .base import (
    ACTIVE_CONTRACTION,  # the contraction and jaw angle (degrees) of a fully active face
    ACTIVE_JAW_DEG,
    Exporter,
    LipState,
    json_document,
    output_times,
    require_mouth,
)

#: The 15 visemes, in MPEG-4 / Oculus order.
VISEME_NAMES: tuple[str, ...] = (
    "sil", "PP", "FF", "TH", "DD", "kk", "CH", "SS", "nn", "RR", "aa", "E", "ih", "oh", "ou",
)

#: Prototype (openness, spread, rounding, upper-lip raise) of each speech viseme.
VISEME_PROTOTYPES: dict[str, tuple[float, float, float, float]] = {
    "PP": (0.00, 0.0, 0.2, 0.0),
    "FF": (0.10, 0.2, 0.0, 0.8),
    "TH": (0.20, 0.2, 0.0, 0.2),
    "DD": (0.25, 0.3, 0.0, 0.0),
    "kk": (0.35, 0.2, 0.0, 0.0),
    "CH": (0.20, 0.0, 0.7, 0.2),
    "SS": (0.10, 0.6, 0.0, 0.1),
    "nn": (0.20, 0.2, 0.1, 0.0),
    "RR": (0.25, 0.0, 0.5, 0.0),
    "aa": (0.90, 0.2, 0.0, 0.0),
    "E": (0.50, 0.6, 0.0, 0.0),
    "ih": (0.30, 0.9, 0.0, 0.0),
    "oh": (0.60, 0.0, 0.8, 0.0),
    "ou": (0.20, 0.0, 1.0, 0.0),
}

#: Lip gap (over face size) that counts as fully open.
OPEN_GAP: float = 0.30
#: Widening (width over rest - 1) that counts as fully spread.
SPREAD_WIDENING: float = 0.10
#: Narrowing and protrusion that count as fully rounded (as for the mouth cues).
ROUND_NARROWING: float = 0.15
ROUND_PROTRUSION: float = 0.10
#: Relative weight of each feature in the prototype distance.
FEATURE_WEIGHTS: tuple[float, float, float, float] = (2.0, 1.0, 1.0, 1.0)
#: Width (in feature units) of the soft assignment.
SOFTNESS: float = 0.15


def viseme_features(state: LipState) -> tuple[np.ndarray, np.ndarray]:
    """Features [T, 4] (openness, spread, rounding, upper-lip raise) and activity [T]."""
    o = np.clip(state.opening / OPEN_GAP, 0.0, 1.0)
    s = np.clip((state.width - 1.0) / SPREAD_WIDENING, 0.0, 1.0)
    r = np.clip(
        np.maximum((1.0 - state.width) / ROUND_NARROWING, state.protrusion / ROUND_PROTRUSION),
        0.0, 1.0,
    )
    u = np.clip(state.pair("levator_labii_superioris"), 0.0, 1.0)
    largest = np.max(np.abs(state.contractions), axis=1, initial=0.0)
    a = np.clip(
        np.maximum(largest / ACTIVE_CONTRACTION, np.abs(state.jaw_angle) / ACTIVE_JAW_DEG),
        0.0, 1.0,
    )
    a = np.maximum(a, state.lips_closed())  # a p/b/m relaxes every muscle: PP, not sil
    return np.column_stack([o, s, r, u]), a


def weights_from_state(state: LipState) -> np.ndarray:
    """Viseme weights [T, 15] in :data:`VISEME_NAMES` order; rows sum to 1."""
    features, activity = viseme_features(state)
    protos = np.array([VISEME_PROTOTYPES[v] for v in VISEME_NAMES[1:]])
    fw = np.sqrt(np.asarray(FEATURE_WEIGHTS))
    d2 = (((features[:, None, :] - protos[None, :, :]) * fw) ** 2).sum(axis=2)
    logits = -d2 / (2.0 * SOFTNESS**2)
    logits -= logits.max(axis=1, keepdims=True)
    soft = np.exp(logits)
    soft /= soft.sum(axis=1, keepdims=True)
    weights = np.empty((features.shape[0], len(VISEME_NAMES)))
    weights[:, 0] = 1.0 - activity
    weights[:, 1:] = activity[:, None] * soft
    return weights


def viseme_weights(
    result: LipSyncResult, times: np.ndarray | None = None
) -> tuple[tuple[str, ...], np.ndarray]:
    """The 15 viseme weights per frame.

    Parameters
    ----------
    result : LipSyncResult
        Needs ``result.mouth``.
    times : ndarray, optional
        Frame times in seconds; default the track's own frame times.

    Returns
    -------
    names : tuple of 15 str
        :data:`VISEME_NAMES`.
    weights : ndarray, shape (T, 15)
        In [0, 1], each row summing to 1.
    """
    mouth = require_mouth(result, "visemes")
    times = result.track.times if times is None else np.asarray(times, dtype=np.float64)
    return VISEME_NAMES, weights_from_state(LipState.sample(result.track, mouth, times))


def _num(x: float, digits: int = 6) -> float:
    v = round(float(x), digits)
    return 0.0 if v == 0 else v


@dataclass(frozen=True)
class VisemesJsonExporter(Exporter):
    """The 15 visemes as weights per frame, JSON (see the module docstring).

    Option ``fps``: output frame rate (frames/s); None keeps the track's frames.
    """

    name: ClassVar[str] = "visemes-json"
    suffixes: ClassVar[tuple[str, ...]] = (".visemes.json",)
    description: ClassVar[str] = "MPEG-4 / Oculus viseme weights per frame (JSON)"

    fps: float | None = None

    def render(self, result: LipSyncResult) -> str:
        times, rate = output_times(result.track, result.duration, self.fps)
        names, weights = viseme_weights(result, times)
        header = {
            "format": "lipmotion-visemes",
            "version": 1,
            "soundFile": result.absolute_sound_file(),
            "duration": _num(result.duration),
            "fps": None if rate is None else _num(rate),
            "visemes": list(names),
        }
        frames = [
            {"time": _num(t), "weights": [_num(w) for w in row]}
            for t, row in zip(times, weights, strict=True)
        ]
        return json_document(header, "frames", frames)
