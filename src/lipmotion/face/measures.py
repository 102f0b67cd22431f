"""Mouth measures on a deformed mesh: lip gap, mouth width, lip protrusion.

Every downstream consumer (mouth cues, visemes, ARKit weights, the accuracy
benchmark, live streaming) reads the lip state from these numbers.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .landmarks import LANDMARK_NAMES


@dataclass(frozen=True)
class MouthTrack:
    """Mouth measures over time, on the deformed mesh.

    All distances are in the mesh's units; the ``*_norm`` properties divide by
    ``face_size`` (the rig's face scale: mouth width at rest), so any mesh gives
    comparable numbers (0 lip gap = lips touching; ~0.5 = wide open).

    Attributes
    ----------
    times : ndarray, shape (T,)
        Seconds.
    lip_gap : ndarray, shape (T,)
        Distance between the inner midpoints of the upper and lower lip.
    mouth_width : ndarray, shape (T,)
        Distance between the mouth corners.
    lip_protrusion : ndarray, shape (T,)
        Forward offset of the lip midpoints from their rest position (mean of
        upper and lower), positive = toward the viewer.
    face_size : float
        Normalisation length: mouth width of the rest mesh.
    rest_lip_gap, rest_mouth_width : float
        The same measures on the rest mesh.
    """

    times: np.ndarray
    lip_gap: np.ndarray
    mouth_width: np.ndarray
    lip_protrusion: np.ndarray
    face_size: float
    rest_lip_gap: float
    rest_mouth_width: float

    @property
    def lip_gap_norm(self) -> np.ndarray:
        return self.lip_gap / self.face_size

    @property
    def mouth_width_norm(self) -> np.ndarray:
        """Mouth width relative to rest: 1 = rest, > 1 spread, < 1 narrowed/rounded."""
        return self.mouth_width / self.rest_mouth_width

    @property
    def lip_protrusion_norm(self) -> np.ndarray:
        return self.lip_protrusion / self.face_size


def mouth_measures(
    positions: np.ndarray,
    rest: np.ndarray,
    forward: np.ndarray,
    times: np.ndarray,
    face_size: float | None = None,
) -> MouthTrack:
    """Mouth measures from landmark positions over time.

    Parameters
    ----------
    positions : ndarray, shape (T, 8, 3)
        Positions of the landmarks in :data:`lipmotion.face.landmarks.LANDMARK_NAMES`
        order in each frame (mesh units).
    rest : ndarray, shape (8, 3)
        The same landmarks on the rest mesh.
    forward : ndarray, shape (3,)
        The face's forward direction (protrusion is measured along it).
    times : ndarray, shape (T,)
        Seconds.
    face_size : float, optional
        Normalisation length; default: the rest mouth width.

    Returns
    -------
    MouthTrack
        lip gap = |upper_lip_inner - lower_lip_inner|, mouth width =
        |mouth_corner_left - mouth_corner_right|, lip protrusion = forward offset
        of the mean of upper_lip_outer and lower_lip_outer from rest.
    """

    idx = {n: i for i, n in enumerate(LANDMARK_NAMES)}
    pos = np.asarray(positions, dtype=np.float64)
    rest = np.asarray(rest, dtype=np.float64)
    if pos.ndim != 3 or pos.shape[1:] != (len(LANDMARK_NAMES), 3):
        raise ValueError(f"positions must have shape (T, {len(LANDMARK_NAMES)}, 3), got {pos.shape}")
    f = np.asarray(forward, dtype=np.float64)
    f = f / np.linalg.norm(f)

    def gap(p):
        return np.linalg.norm(p[..., idx["upper_lip_inner"], :] - p[..., idx["lower_lip_inner"], :], axis=-1)

    def width(p):
        return np.linalg.norm(
            p[..., idx["mouth_corner_left"], :] - p[..., idx["mouth_corner_right"], :], axis=-1
        )

    def lips(p):
        return 0.5 * (p[..., idx["upper_lip_outer"], :] + p[..., idx["lower_lip_outer"], :])

    rest_width = float(width(rest))
    return MouthTrack(
        times=np.asarray(times, dtype=np.float64),
        lip_gap=gap(pos),
        mouth_width=width(pos),
        lip_protrusion=(lips(pos) - lips(rest)) @ f,
        face_size=float(face_size) if face_size is not None else rest_width,
        rest_lip_gap=float(gap(rest)),
        rest_mouth_width=rest_width,
    )
