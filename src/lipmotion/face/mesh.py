"""Triangle meshes: the plain value every face stage passes along.

Loading and saving go through trimesh (OBJ, PLY, STL, OFF, glTF/GLB) with the
vertex order of the file kept, so landmark indices stay valid.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Mesh:
    """A triangle mesh.

    Attributes
    ----------
    vertices : ndarray, shape (V, 3), float64
        Rest positions in the mesh's own units. Convention: +Y up, the face looks
        toward +Z, the subject's left is +X (other orientations are declared in
        the landmark file and handled by the rig).
    faces : ndarray, shape (F, 3), int64
        Vertex indices of each triangle, counter-clockwise seen from outside.
    vertex_colors : ndarray, shape (V, 3), float32, optional
        Linear RGB in [0, 1] per vertex (the built-in head paints skin, lips,
        mouth cavity, teeth and eyes this way); None means uniform skin.
    name : str
        Where the mesh came from (file name or "built-in head").
    """

    vertices: np.ndarray
    faces: np.ndarray
    vertex_colors: np.ndarray | None = None
    name: str = "mesh"

    def __post_init__(self) -> None:
        v = np.ascontiguousarray(self.vertices, dtype=np.float64)
        f = np.ascontiguousarray(self.faces, dtype=np.int64)
        object.__setattr__(self, "vertices", v)
        object.__setattr__(self, "faces", f)
        if self.vertex_colors is not None:
            object.__setattr__(
                self, "vertex_colors", np.ascontiguousarray(self.vertex_colors, dtype=np.float32)
            )

    @property
    def n_vertices(self) -> int:
        return self.vertices.shape[0]
