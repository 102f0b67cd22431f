"""A dark cavity behind the lips of a mesh that has a hole for the mouth and no interior."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..face.closure import _boundary_loop
from ..face.landmarks import Landmarks
from ..face.mesh import Mesh
from .camera import _face_frame

#: Albedo (linear RGB) of a derived mouth socket (ICT's socket colour), and its ambient
#: occlusion at the rim, the inner ring and the centre.
SOCKET_COLOUR = (0.09, 0.025, 0.022)
SOCKET_OCCLUSION = (0.5, 0.25, 0.08)


@dataclass(frozen=True)
class MouthSocket:
    """A dark cavity behind the lips of a mesh that has a hole for the mouth and no interior.

    A funnel from the mouth's boundary loop (the lip edges) into the head: a
    ring of copies of the loop's vertices, a ring drawn toward their centroid
    c and pushed back, and a centre further back,

        ring_0 = L,  ring_1 = c + SHRINK (L - c) - DEPTH_1 W f,  centre = c - DEPTH_2 W f

    with L the loop's current positions, f the face's forward direction and W
    the mouth width, so it follows the lips in every frame (a linear map of
    the loop). It is drawn with a fixed dark colour and normal, after the
    mesh, and shows only through the hole.

    Attributes
    ----------
    loop : ndarray (K,) int
        The boundary loop's vertices, in order.
    faces : ndarray (F, 3) int
        Triangles over the socket's own 2K + 1 vertices.
    forward : ndarray (3,)
        The face's forward direction (unit).
    width : float
        The mouth width W, mesh units.
    """

    loop: np.ndarray
    faces: np.ndarray
    forward: np.ndarray
    width: float

    #: Share of the loop's size the inner ring keeps, and the depths (in W) of ring and centre.
    SHRINK = 0.6
    DEPTH_1 = 0.15
    DEPTH_2 = 0.35

    @classmethod
    def derive(cls, mesh: Mesh, landmarks: Landmarks) -> MouthSocket | None:
        """The socket of ``mesh``, or None when no boundary loop holds both inner lip midpoints."""
        idx = landmarks.indices
        loop = _boundary_loop(np.asarray(mesh.faces), int(idx["upper_lip_inner"]))
        if loop is None or int(idx["lower_lip_inner"]) not in set(loop.tolist()) or len(loop) < 3:
            return None
        k = len(loop)
        a = np.arange(k)
        b = (a + 1) % k
        # ring 0: 0..k-1, ring 1: k..2k-1, centre: 2k
        quads = np.concatenate([np.column_stack([a, b, k + b]), np.column_stack([a, k + b, k + a])])
        fan = np.column_stack([k + a, k + b, np.full(k, 2 * k)])
        width = float(landmarks.mouth_width)
        return cls(loop, np.concatenate([quads, fan]).astype(np.int64),
                   np.asarray(_face_frame(landmarks)[1], np.float64), width)

    @property
    def n_vertices(self) -> int:
        return 2 * len(self.loop) + 1

    def positions(self, vertices: np.ndarray) -> np.ndarray:
        """The socket's vertices [2K + 1, 3] float32 for the mesh's vertices [V, 3]."""
        rim = np.asarray(vertices, np.float64)[self.loop]
        c = rim.mean(axis=0)
        f = self.forward * self.width
        ring = c + self.SHRINK * (rim - c) - self.DEPTH_1 * f
        return np.concatenate([rim, ring, (c - self.DEPTH_2 * f)[None]]).astype(np.float32)
