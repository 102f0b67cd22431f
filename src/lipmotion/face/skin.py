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
in ``f``, so the rig still stores one field per control. The rig relaxes its muscles'
fields; the jaw keeps its own tissue field (docs/face-model.md).
"""

from __future__ import annotations

import numpy as np

from . import derived

#: Displacements below this share of a field's largest are set to 0: the relaxed field
#: reaches the whole sheet, and the rig moves only the vertices a field really moves.
NEGLIGIBLE = 1e-4


def couple(fields: np.ndarray, vertices: np.ndarray, faces: np.ndarray, skin: np.ndarray,
           length: float, apart: np.ndarray | None = None) -> np.ndarray:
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
    apart : ndarray (V,) of int, optional
        Copies of one position (a UV or normal seam) are one node of the sheet, unless their
        labels here differ (the two lips, modelled touching).

    Returns
    -------
    ndarray (K, V, 3)
        The relaxed fields, float64.
    """
    fields = np.asarray(fields, dtype=np.float64)
    tris = faces[np.all(skin[faces], axis=1)]
    if length <= 0 or len(tris) == 0:
        return fields
    apart = np.zeros(len(vertices), np.int64) if apart is None else np.asarray(apart, np.int64)
    inputs = (fields, vertices, tris, float(length), apart)
    return derived.cached("skin_couple", inputs,
                          lambda: _couple(fields, vertices, tris, length, apart))


def _couple(fields: np.ndarray, vertices: np.ndarray, tris: np.ndarray, length: float,
            apart: np.ndarray) -> np.ndarray:
    import robust_laplacian  # the sparse solvers load only when a rig is computed
    import scipy.sparse as sp
    import scipy.sparse.linalg as spl

    used = np.unique(tris)
    # one sheet node per position (and label): copies along a UV or normal seam move together
    keys = np.column_stack([vertices[used], apart[used]])
    _, first, node = np.unique(keys, axis=0, return_index=True, return_inverse=True)
    node = node.ravel()
    points = vertices[used][first]
    local = np.full(len(vertices), -1)
    local[used] = node
    sheet = local[tris]
    sheet = sheet[(sheet[:, 0] != sheet[:, 1]) & (sheet[:, 1] != sheet[:, 2])
                  & (sheet[:, 2] != sheet[:, 0])]
    if len(sheet) == 0:  # every skin triangle degenerate: nothing to relax over
        return fields
    lap, mass = robust_laplacian.mesh_laplacian(np.ascontiguousarray(points, np.float64), sheet)
    mass = mass.diagonal()
    mass = np.maximum(mass, 1e-12 * max(float(mass.max()), 1e-300))
    system = sp.diags(mass) + (length * length) * lap
    k = fields.shape[0]
    given = fields[:, used].transpose(1, 0, 2).reshape(len(used), 3 * k)
    copies = np.bincount(node, minlength=len(points)).astype(np.float64)
    mean = np.zeros((len(points), 3 * k))
    np.add.at(mean, node, given)
    mean /= copies[:, None]
    solution = spl.splu(system.tocsc()).solve(mass[:, None] * mean)
    relaxed = solution[node].reshape(len(used), k, 3).transpose(1, 0, 2)
    out = fields.copy()
    out[:, used] = relaxed
    size = np.linalg.norm(out, axis=2)  # [K, V]
    small = size < NEGLIGIBLE * size.max(axis=1, keepdims=True)
    out[small] = 0.0
    return out
