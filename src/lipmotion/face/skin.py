"""The skin as one sheet: a muscle's pull spreads to the skin around its zone.

Waters' muscles (:mod:`lipmotion.face.muscles`) move only the points inside
their zones, and the jaw only the tissue over it; real skin is one connected,
elastic sheet, so the skin around a zone is dragged along (Terzopoulos and
Waters 1990 model it as a lattice of springs). Here each displacement field
``f`` is relaxed to the sheet's static equilibrium: the field ``d`` that stays
closest to ``f`` while the sheet's tension evens it out,

    minimise  integral |d - f|^2 + l^2 |grad d|^2   over the skin surface,
    i.e.      (M + l^2 L) d = M f,

with ``L`` the surface's cotangent Laplacian and ``M`` its lumped mass
(``robust_laplacian``, which copes with the non-manifold and degenerate
triangles of scanned and hand-made meshes). ``l`` is the coupling length: a
displacement fades over about that distance beyond a zone. The result is linear
in ``f``, so the rig still stores one field per control (docs/face-model.md).
"""

from __future__ import annotations

import numpy as np

from . import derived

#: Displacements below this share of a field's largest are set to 0: the relaxed field
#: reaches the whole sheet, and the rig moves only the vertices a field really moves.
NEGLIGIBLE = 1e-4


def couple(fields: np.ndarray, vertices: np.ndarray, faces: np.ndarray, skin: np.ndarray,
           length: float) -> np.ndarray:
    """Each field relaxed over the skin sheet with coupling length ``length``.

    Parameters
    ----------
    fields : ndarray (K, V, 3)
        Displacement fields of the mesh's vertices, mesh units.
    vertices : ndarray (V, 3)
        Rest positions the fields act on.
    faces : ndarray (T, 3)
        The mesh's triangles; those with a vertex off the skin are left out.
    skin : ndarray (V,) of bool
        The skin vertices: only they are relaxed, every other row is returned as given.
    length : float
        The coupling length l, mesh units; 0 returns the fields unchanged.

    Returns
    -------
    ndarray (K, V, 3)
        The relaxed fields, float64.
    """
    fields = np.asarray(fields, dtype=np.float64)
    tris = faces[np.all(skin[faces], axis=1)]
    if length <= 0 or len(tris) == 0:
        return fields
    inputs = (fields, vertices, tris, float(length))
    return derived.cached("skin_couple", inputs, lambda: _couple(fields, vertices, tris, length))


def _couple(fields: np.ndarray, vertices: np.ndarray, tris: np.ndarray, length: float) -> np.ndarray:
    import robust_laplacian  # the sparse solvers load only when a rig is computed
    import scipy.sparse as sp
    import scipy.sparse.linalg as spl

    used = np.unique(tris)
    local = np.full(len(vertices), -1)
    local[used] = np.arange(len(used))
    lap, mass = robust_laplacian.mesh_laplacian(
        np.ascontiguousarray(vertices[used], dtype=np.float64), local[tris])
    mass = mass.diagonal()
    system = sp.diags(mass) + (length * length) * lap
    k = fields.shape[0]
    rhs = mass[:, None] * fields[:, used].transpose(1, 0, 2).reshape(len(used), 3 * k)
    solution = spl.splu(system.tocsc()).solve(rhs)
    relaxed = solution.reshape(len(used), k, 3).transpose(1, 0, 2)
    out = fields.copy()
    out[:, used] = relaxed
    size = np.linalg.norm(out, axis=2)  # [K, V]
    small = size < NEGLIGIBLE * size.max(axis=1, keepdims=True)
    out[small] = 0.0
    return out
