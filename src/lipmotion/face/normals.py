"""Per-vertex normals of a triangle mesh, for one frame or a batch of frames.

Pure numpy and a sparse matrix: the renderer uploads them with every frame and
the glTF export writes them as the mesh's NORMAL attribute, so both read them
from here (the face stage) rather than one from the other.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Cornea:
    """An eye's clear dome over its iris, for shading only: the ``vertices`` under it (iris and
    pupil) take the normals of a sphere, as the cornea's surface would reflect the lights, so
    the eye gets a catchlight that a flat painted iris cannot. The sphere's centre is the
    affine combination ``weights`` (4,) of the eyeball vertices ``anchors`` (4,), so it turns
    and moves with the eyeball (gaze, head motion) exactly."""

    vertices: np.ndarray
    anchors: np.ndarray
    weights: np.ndarray


def _dome(out: np.ndarray, v: np.ndarray, corneas: tuple[Cornea, ...]) -> np.ndarray:
    """Normals [T, V, 3] with each cornea's vertices pointing away from its centre (in place)."""
    for c in corneas:
        centre = np.einsum("a,tai->ti", c.weights, v[:, c.anchors])
        d = v[:, c.vertices] - centre[:, None]
        d /= np.maximum(np.linalg.norm(d, axis=2, keepdims=True), 1e-30)
        out[:, c.vertices] = d
    return out


class VertexNormals:
    """Area-weighted per-vertex normals of a fixed triangle topology.

    The vertex-face incidence is a sparse matrix built once; each call computes
    the face normals (cross products, whose length is twice the face area) and
    sums them into the vertices with one sparse product, for one frame or a
    batch of frames at once.

    Parameters
    ----------
    faces : ndarray, shape (F, 3), int
        Triangle vertex indices.
    n_vertices : int
        Number of vertices V.
    corneas : tuple of Cornea
        Vertices shaded as a cornea's dome instead (:class:`Cornea`; ``Mesh.corneas``).
    """

    def __init__(self, faces: np.ndarray, n_vertices: int, corneas: tuple[Cornea, ...] = ()):
        import scipy.sparse as sp  # when used: importing this module (the glTF exporter does) costs no 0.09 s

        faces = np.ascontiguousarray(faces, dtype=np.int64)
        self.faces = faces
        self.n_vertices = int(n_vertices)
        self.corneas = tuple(corneas)
        n_faces = faces.shape[0]
        self._i0, self._i1, self._i2 = (np.ascontiguousarray(faces[:, k]) for k in range(3))
        self._incidence = sp.csr_matrix(
            (np.ones(3 * n_faces, np.float32), (faces.ravel(), np.repeat(np.arange(n_faces), 3))),
            shape=(self.n_vertices, n_faces),
        )

    def __call__(self, vertices: np.ndarray) -> np.ndarray:
        """Unit normals, shape like ``vertices`` ([V, 3] or [T, V, 3]), float32.

        Vertices that belong to no face (or only to degenerate ones) get a zero
        normal; the shader shades them facing the camera.
        """
        v = np.asarray(vertices, dtype=np.float32)
        single = v.ndim == 2
        if single:
            v = v[None]
        if v.ndim != 3 or v.shape[1:] != (self.n_vertices, 3):
            raise ValueError(f"vertices must have shape (V, 3) or (T, V, 3) with V={self.n_vertices}")
        vn = self._sum_normals(v, self.faces, self._incidence)
        out = _dome(self._unit(vn), v, self.corneas)
        return out[0] if single else out

    @staticmethod
    def _sum_normals(v: np.ndarray, faces: np.ndarray, incidence) -> np.ndarray:
        """Area-weighted normal sums [R, T, 3] of frames v [T, V, 3], over ``faces`` [F', 3].

        ``incidence`` is the [R, F'] vertex-face matrix. Frames are the middle
        axis so that each face's frames are contiguous: the gathers, the cross
        product and the sparse product then stream through memory (about 1.5x
        faster than frames first; the sums are the same to the bit).
        """
        t = v.shape[0]
        vt = np.ascontiguousarray(v.transpose(1, 0, 2)) if t > 1 else v.reshape(v.shape[1], 1, 3)
        a = vt[faces[:, 0]]
        e1 = vt[faces[:, 1]] - a
        e2 = vt[faces[:, 2]] - a
        fn = np.empty_like(e1)
        fn[..., 0] = e1[..., 1] * e2[..., 2] - e1[..., 2] * e2[..., 1]
        fn[..., 1] = e1[..., 2] * e2[..., 0] - e1[..., 0] * e2[..., 2]
        fn[..., 2] = e1[..., 0] * e2[..., 1] - e1[..., 1] * e2[..., 0]
        vn = incidence @ fn.reshape(faces.shape[0], t * 3)
        return np.asarray(vn, dtype=np.float32).reshape(incidence.shape[0], t, 3)

    @staticmethod
    def _unit(vn: np.ndarray) -> np.ndarray:
        """[R, T, 3] normal sums -> unit normals [T, R, 3] float32 (zero sums stay zero)."""
        length = np.sqrt(np.einsum("rti,rti->rt", vn, vn))
        np.maximum(length, 1e-30, out=length)
        vn /= length[..., None]
        return np.ascontiguousarray(vn.transpose(1, 0, 2), dtype=np.float32)

    def _face_normals(self, v: np.ndarray, faces: np.ndarray) -> np.ndarray:
        """Unnormalised face normals (twice the area), [T, F', 3] for frames v [T, V, 3]."""
        a = v[:, faces[:, 0]]
        e1 = v[:, faces[:, 1]] - a
        e2 = v[:, faces[:, 2]] - a
        return np.cross(e1, e2)

    def partial(self, vertices: np.ndarray, rest: np.ndarray) -> np.ndarray:
        """Unit normals of frames [T, V, 3] that differ from ``rest`` [V, 3] in few vertices.

        The same result as calling the object (to the bit), computed only for
        the vertices whose normals can change (those of a face with a moved
        vertex): their sums over all their faces, the rest normals elsewhere.
        Falls back to the full computation when most vertices move.
        """
        v = np.asarray(vertices, dtype=np.float32)
        rest = np.asarray(rest, dtype=np.float32)
        moved = np.any(v != rest[None], axis=(0, 2))
        if moved.mean() > 0.6:
            return self(v)
        cache = getattr(self, "_rest_cache", None)
        if cache is None or not np.array_equal(cache[0], rest):
            cache = (rest.copy(), self(rest))
            self._rest_cache = cache
            self._partial_cache = {}
        rest_unit = cache[1]
        out = np.broadcast_to(rest_unit, v.shape).copy()
        if not moved.any():
            return out
        key = moved.tobytes()  # a talking head moves a few sets again and again (blinks or not)
        subsets = getattr(self, "_partial_cache", None)
        if subsets is None:
            subsets = self._partial_cache = {}
        hit = subsets.get(key)
        if hit is None:
            touched = moved[self.faces].any(axis=1)
            affected = np.zeros(self.n_vertices, dtype=bool)
            affected[self.faces[touched]] = True
            affected = np.flatnonzero(affected)
            # every face of an affected vertex (not only the touched ones): whole sums, so the
            # result equals the full computation
            rows = self._incidence[affected]
            used = np.zeros(self.faces.shape[0], dtype=bool)
            used[rows.indices] = True
            used = np.flatnonzero(used)
            hit = (affected, self.faces[used], rows[:, used].tocsr())
            if len(subsets) >= 8:
                subsets.pop(next(iter(subsets)))
            subsets[key] = hit
        affected, faces_used, rows = hit
        vn = self._sum_normals(v, faces_used, rows)
        out[:, affected] = self._unit(vn)
        return _dome(out, v, self.corneas)


def vertex_normals(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Area-weighted unit vertex normals, float32, shape like ``vertices``."""
    v = np.asarray(vertices)
    return VertexNormals(faces, v.shape[-2])(v)
