"""Closing a mouth that is open at rest: the rig's rest pose with the lips together.

Some meshes are modelled with the lips apart (MediaPipe's canonical face: about
0.12 W, 6 mm on an adult, with a hole for the mouth). The rig's controls start
from the rest pose, and a p, b or m shuts the jaw and relaxes every muscle
(``mapping/articulation.py``): on such a mesh the lips would never meet. So
the rig closes the rest: the upper and lower lip edges move to meet halfway
and the tissue around them follows, fading away from the slit, and every
control acts on top of that closed rest (the jaw then opens it).

The lip edges are the mouth's boundary loop when the mesh has one (a hole
bounded by both inner lip midpoints), split at its leftmost and rightmost
points into an upper and a lower chain; otherwise (lips that run on into the
mouth, as ICT's) the upper lip's lowest and the lower lip's highest vertex near
the slit, column by column across the middle of the mouth, joined to the inner
lip midpoints and the corners (:func:`lip_edges`). Per position x along the mouth (toward
the subject's left, from the stomion, in the face frame), the chains give the
edge's height and depth, and the meeting point is their mean:

    m(x)     = (e_u(x) + e_l(x)) / 2                      in (up, forward)
    d_u(x)   = m(x) - e_u(x),  d_l(x) = m(x) - e_l(x)     at the edges
    d(p)     = s * [(1 - lower) d_u(x) f_u + lower d_l(x) f_l] * back(p)
    lower    = 1 - smoothstep((h - m_h(x)) / (0.01 W) + 1/2)  below the meeting line
    f_u      = 1 - smoothstep((h - h_u(x)) / H_u)         above the upper edge
    f_l      = 1 - smoothstep((h_l(x) - h) / H_l)         below the lower edge
    back(p)  = 1 - smoothstep((z_e(x) - z - B_0) / B_1)   behind the lips

with h the height and z the depth in the face frame, h_u, h_l the edges'
heights and z_e their mean depth at x, s the rig's ``rest_closure`` (1: the lips meet), H_u = 0.45 W (the
upper lip, subnasale to lip line, is 0.44 W in FACE.md), H_l = 0.6 W (the
lower lip and the chin follow), B_0 = 0.3 W and B_1 = 0.3 W. A slit narrower
than 0.1 W closes within H_u and H_l times its width over 0.1 W (at least 0.15). Beyond the mouth
corners the chains meet, so d is 0 there. Each edge vertex moves exactly to
the meeting point; the skin above and below stretches over 0.45-0.6 W.
"""

from __future__ import annotations

import numpy as np

from .landmarks import Landmarks
from .muscles import smoothstep

#: A rest lip gap (inner midpoints) above this share of the mouth width is closed by the
#: rig (ICT's head: 0.016, the procedural head: 0.015, MediaPipe's canonical face: 0.12; at
#: ICT's 0.016 the upper teeth show through the slit, 0.6 mm, on every p, b and m).
OPEN_AT_REST_GAP: float = 0.01

#: Heights (in W) over which the closing fades above the upper and below the lower lip edge,
#: for a mouth :data:`WIDE_OPEN_GAP` open or more; a narrower slit closes within a share of
#: them in proportion (at least :data:`MIN_REACH_SHARE`), so the skin the muscles act on stays
#: where it was modelled except at the lips.
UPPER_REACH, LOWER_REACH = 0.45, 0.6
WIDE_OPEN_GAP, MIN_REACH_SHARE = 0.1, 0.15
#: Depth behind the lip edge (in W) where the closing starts to fade, and over how much.
BACK_START, BACK_FADE = 0.3, 0.3
#: Width (in W) of the blend between the upper and the lower lip's closing, at the meeting line.
SIDE_BAND = 0.01


def rest_gap(landmarks: Landmarks) -> float:
    """Distance between the inner lip midpoints at rest, in mouth widths."""
    p = landmarks.points
    width = landmarks.mouth_width
    return float(np.linalg.norm(p["upper_lip_inner"] - p["lower_lip_inner"]) / width) if width > 0 else 0.0


def _boundary_loop(faces: np.ndarray, start: int) -> np.ndarray | None:
    """The boundary loop (vertices in order) through vertex ``start``, or None."""
    e = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]]).astype(np.int64)
    # each undirected edge as one integer (12 times as fast to count as vertex pairs)
    key = np.minimum(e[:, 0], e[:, 1]) * (int(e.max(initial=0)) + 1) + np.maximum(e[:, 0], e[:, 1])
    _, inverse, counts = np.unique(key, return_inverse=True, return_counts=True)
    border = e[counts[inverse] == 1]
    if border.size == 0:
        return None
    nbrs: dict[int, list[int]] = {}
    for a, b in border:
        nbrs.setdefault(int(a), []).append(int(b))
        nbrs.setdefault(int(b), []).append(int(a))
    loop = [start]
    prev, cur = None, start
    for _ in range(len(nbrs)):
        if len(nbrs.get(cur, [])) != 2:  # not on the border, or where borders touch
            return None
        options = [v for v in nbrs[cur] if v != prev]
        if not options:
            return None
        prev, cur = cur, options[0]
        if cur == start:
            return np.array(loop)
        loop.append(cur)
    return None


#: Columns (across the middle :data:`EDGE_SPAN` of the mouth) in which :func:`lip_edges` finds
#: each lip's edge vertex; toward the corners the lips fold into the commissure, and the chains
#: run on to the corners themselves.
EDGE_COLUMNS, EDGE_SPAN = 24, 0.7
#: Where those vertices are sought: within this height of the stomion and this depth behind it, W.
EDGE_HEIGHT, EDGE_DEPTH = 0.1, 0.3
#: A column's edge this far (W) above or below the median of it and its two neighbours is dropped.
EDGE_OUTLIER = 0.01


def lip_edges(vertices: np.ndarray, faces: np.ndarray, landmarks: Landmarks,
              side: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """The upper and lower inner lip edges in face coordinates, each [K, 3] sorted by x.

    Columns: x (toward the subject's left), h (up), z (forward), relative to the
    stomion, mesh units. From the mouth's boundary loop when both inner lip
    midpoints lie on one. Otherwise (lips that run on into the mouth, as ICT's), given each
    vertex's lip ``side`` (:func:`~lipmotion.face.jaw.slit_side`), the lowest vertex of the
    upper lip and the highest of the lower one in each of :data:`EDGE_COLUMNS` columns across
    the middle of the mouth, near the slit, joined to the corners; without ``side``, the
    midpoints joined to the corners.
    """
    idx = landmarks.indices
    p = landmarks.points
    frame = landmarks.frame  # rows: left, up, forward
    stomion = 0.5 * (p["upper_lip_inner"] + p["lower_lip_inner"])

    def local(q):
        return (np.asarray(q, dtype=np.float64) - stomion) @ frame.T

    loop = _boundary_loop(np.asarray(faces), int(idx["upper_lip_inner"]))
    if loop is not None and int(idx["lower_lip_inner"]) in set(loop.tolist()):
        q = local(vertices[loop])
        ends = sorted((int(np.argmin(q[:, 0])), int(np.argmax(q[:, 0]))))
        first = np.r_[ends[0]:ends[1] + 1]
        second = np.r_[ends[1]:len(loop), 0:ends[0] + 1]
        up_pos = int(np.flatnonzero(loop == idx["upper_lip_inner"])[0])
        upper, lower = (first, second) if up_pos in set(first.tolist()) else (second, first)
        chains = [q[upper], q[lower]]
    else:
        corners = local(np.stack([p["mouth_corner_right"], p["mouth_corner_left"]]))
        chains = [np.vstack([corners[0], local(p["upper_lip_inner"]), corners[1]]),
                  np.vstack([corners[0], local(p["lower_lip_inner"]), corners[1]])]
        if side is not None:  # the midpoints' own column is theirs
            half = EDGE_SPAN * abs(corners[1, 0] - corners[0, 0]) / EDGE_COLUMNS
            chains = [np.vstack([c, e[np.abs(e[:, 0] - c[1, 0]) > half]]) for c, e in zip(
                chains, _column_edges(local(vertices), np.asarray(side, np.float64), corners,
                                      landmarks.mouth_width), strict=True)]
    return tuple(c[np.argsort(c[:, 0], kind="stable")] for c in chains)


def _column_edges(q: np.ndarray, side: np.ndarray, corners: np.ndarray,
                  width: float) -> tuple[np.ndarray, np.ndarray]:
    """Per column across the middle :data:`EDGE_SPAN` of the mouth, the upper lip's lowest and
    the lower lip's highest vertex near the slit (``q`` in face coordinates), where a column
    holds both and neither stands out from its neighbours (:data:`EDGE_OUTLIER`)."""
    x, h, z = q[:, 0], q[:, 1], q[:, 2]
    near = (np.abs(h) < EDGE_HEIGHT * width) & (z > -EDGE_DEPTH * width)
    edges = np.linspace(EDGE_SPAN * corners[0, 0], EDGE_SPAN * corners[1, 0], EDGE_COLUMNS + 1)
    column = np.searchsorted(edges, x) - 1
    upper, lower = [], []
    for k in range(EDGE_COLUMNS):
        inside = near & (column == k)
        up, lo = np.flatnonzero(inside & (side > 0.5)), np.flatnonzero(inside & (side < -0.5))
        if up.size and lo.size:
            upper.append(q[up[np.argmin(h[up])]])
            lower.append(q[lo[np.argmax(h[lo])]])
    if not upper:
        return np.zeros((0, 3)), np.zeros((0, 3))
    upper, lower = np.array(upper), np.array(lower)
    # a column whose edge is no edge (a vertex of the lip's face or of the mouth behind it,
    # where the slit's vertices have no clear side) stands out from its neighbours: drop it
    keep = np.ones(len(upper), bool)
    for chain in (upper, lower):
        hs = chain[:, 1]
        padded = np.concatenate([hs[:1], hs, hs[-1:]])
        median = np.median(np.stack([padded[:-2], padded[1:-1], padded[2:]]), axis=0)
        keep &= np.abs(hs - median) <= EDGE_OUTLIER * width
    return upper[keep], lower[keep]


def closing_field(
    vertices: np.ndarray, faces: np.ndarray, landmarks: Landmarks, movable: np.ndarray,
    share: float = 1.0, side: np.ndarray | None = None,
) -> np.ndarray:
    """The displacement that closes the lips of a mouth open at rest, (V, 3) mesh units.

    Parameters
    ----------
    vertices : ndarray (V, 3)
        Rest positions.
    faces : ndarray (F, 3)
    landmarks : Landmarks
        The rig's landmarks (the face frame, the lip midpoints and corners).
    movable : ndarray (V,) bool
        Vertices the closing may move (the skin; separate parts stay).
    share : float
        1 closes the lips fully, 0 leaves the rest as it is.
    side : ndarray (V,), optional
        Each vertex's lip side, for the lip edges of a mouth without a boundary loop
        (:func:`lip_edges`).

    Returns
    -------
    ndarray (V, 3), float64: zero outside the mouth's region.
    """
    v = np.asarray(vertices, dtype=np.float64)
    out = np.zeros_like(v)
    width = landmarks.mouth_width
    if not (share > 0 and width > 0):
        return out
    upper, low = lip_edges(v, faces, landmarks, side)
    p = landmarks.points
    frame = landmarks.frame
    stomion = 0.5 * (p["upper_lip_inner"] + p["lower_lip_inner"])
    q = (v - stomion) @ frame.T
    x = q[:, 0]
    lo = max(upper[0, 0], low[0, 0])
    hi = min(upper[-1, 0], low[-1, 0])
    inside = (x > lo) & (x < hi) & np.asarray(movable, dtype=bool)
    if not inside.any():
        return out
    xs = x[inside]
    hu, zu = np.interp(xs, upper[:, 0], upper[:, 1]), np.interp(xs, upper[:, 0], upper[:, 2])
    hl, zl = np.interp(xs, low[:, 0], low[:, 1]), np.interp(xs, low[:, 0], low[:, 2])
    mh, mz = 0.5 * (hu + hl), 0.5 * (zu + zl)
    h, z = q[inside, 1], q[inside, 2]
    reach = float(np.clip(rest_gap(landmarks) / WIDE_OPEN_GAP, MIN_REACH_SHARE, 1.0)) * width
    f_u = 1.0 - smoothstep((h - hu) / (UPPER_REACH * reach))
    f_l = 1.0 - smoothstep((hl - h) / (LOWER_REACH * reach))
    back = 1.0 - smoothstep((0.5 * (zu + zl) - z - BACK_START * width) / (BACK_FADE * width))
    # which lip: below the meeting line is the lower one (the lip-side field blends near the
    # corners, where a blend would stop the edges short of each other); a band of
    # SIDE_BAND W keeps the field smooth where the chains meet
    w_low = 1.0 - smoothstep((h - mh) / (SIDE_BAND * width) + 0.5)
    dh = ((1.0 - w_low) * (mh - hu) * f_u + w_low * (mh - hl) * f_l) * back * share
    dz = ((1.0 - w_low) * (mz - zu) * f_u + w_low * (mz - zl) * f_l) * back * share
    out[inside] = np.outer(dh, frame[1]) + np.outer(dz, frame[2])
    return out
