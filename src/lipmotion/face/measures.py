"""Mouth measures on a deformed mesh: lip gap, mouth width, lip protrusion.

Every downstream consumer (mouth cues, visemes, ARKit weights, the accuracy
benchmark, live streaming) reads the lip state from these numbers.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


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
