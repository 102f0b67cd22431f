"""Face landmarks: the few points the rig is fitted from.

The landmark file format is the one of ``shared/meshes/README.md``::

    {"up": [0,1,0], "forward": [0,0,1], "subject_left": [1,0,0],
     "landmarks": {"mouth_corner_right": i, "mouth_corner_left": i,
                   "upper_lip_outer": i, "lower_lip_outer": i,
                   "upper_lip_inner": i, "lower_lip_inner": i,
                   "chin": i, "nose_tip": i}}

Values are 0-based vertex indices; a 3-D point ``[x, y, z]`` is accepted too
(it is snapped to the nearest vertex for the measures, kept as given for the rig).
``up``, ``forward`` and ``subject_left`` are optional (the defaults above).

Without a file, :func:`find_landmarks` finds them on a mesh with an open mouth
slit (see there).
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import LipmotionError
from ..io import atomic_output, read_json
from .mesh import Mesh

#: Landmarks every rig needs, in file order.
LANDMARK_NAMES: tuple[str, ...] = (
    "mouth_corner_right",
    "mouth_corner_left",
    "upper_lip_outer",
    "lower_lip_outer",
    "upper_lip_inner",
    "lower_lip_inner",
    "chin",
    "nose_tip",
)


@dataclass(frozen=True)
class Landmarks:
    """Named landmark positions on one mesh, plus the mesh's orientation.

    Attributes
    ----------
    points : dict[str, ndarray (3,)]
        Position of each landmark in mesh units.
    indices : dict[str, int]
        Vertex index of each landmark (the given index, or the vertex nearest
        to a given point).
    up, forward, subject_left : ndarray (3,)
        Unit vectors of the face's frame in mesh coordinates.
    """

    points: dict[str, np.ndarray]
    indices: dict[str, int]
    up: np.ndarray = field(default_factory=lambda: np.array([0.0, 1.0, 0.0]))
    forward: np.ndarray = field(default_factory=lambda: np.array([0.0, 0.0, 1.0]))
    subject_left: np.ndarray = field(default_factory=lambda: np.array([1.0, 0.0, 0.0]))

    @classmethod
    def from_indices(
        cls,
        mesh: Mesh,
        indices: dict[str, int],
        up=(0.0, 1.0, 0.0),
        forward=(0.0, 0.0, 1.0),
        subject_left=(1.0, 0.0, 0.0),
        source: str = "landmarks",
    ) -> Landmarks:
        """Landmarks given as vertex indices of ``mesh`` (checked, one-line errors)."""
        return cls.from_values(mesh, dict(indices), up, forward, subject_left, source)

    @classmethod
    def from_values(
        cls, mesh: Mesh, values: dict, up, forward, subject_left, source: str = "landmarks"
    ) -> Landmarks:
        missing = [n for n in LANDMARK_NAMES if n not in values]
        if missing:
            raise LipmotionError(
                f"{source}: missing landmark {missing[0]!r} (needed: {', '.join(LANDMARK_NAMES)}); "
                "add it as a vertex index or an [x, y, z] point"
            )
        points: dict[str, np.ndarray] = {}
        indices: dict[str, int] = {}
        n = mesh.n_vertices
        for name in LANDMARK_NAMES:
            value = values[name]
            if isinstance(value, bool):
                raise LipmotionError(f"{source}: landmark {name!r} must be a vertex index or [x, y, z]")
            if isinstance(value, (int, np.integer)):
                idx = int(value)
                if not 0 <= idx < n:
                    raise LipmotionError(
                        f"{source}: landmark {name!r} is vertex {idx}, but the mesh has "
                        f"{n} vertices (0..{n - 1}); fix the index"
                    )
                indices[name] = idx
                points[name] = mesh.vertices[idx].copy()
            else:
                try:
                    p = np.asarray(value, dtype=np.float64)
                except (TypeError, ValueError):
                    p = np.zeros(0)
                if p.shape != (3,) or not np.all(np.isfinite(p)):
                    raise LipmotionError(
                        f"{source}: landmark {name!r} must be a vertex index or a finite [x, y, z]"
                    )
                lo, hi = mesh.vertices.min(axis=0), mesh.vertices.max(axis=0)
                reach = float(np.linalg.norm(hi - lo))  # a point may lie off the mesh, not off its size
                if np.any(p < lo - reach) or np.any(p > hi + reach):
                    raise LipmotionError(
                        f"{source}: landmark {name!r} at {p.tolist()} lies far outside the mesh "
                        f"(within {lo.round(4).tolist()} .. {hi.round(4).tolist()}); fix the point"
                    )
                points[name] = p
                indices[name] = int(np.argmin(np.sum((mesh.vertices - p) ** 2, axis=1)))
        frame = []
        for label, vec in (("up", up), ("forward", forward), ("subject_left", subject_left)):
            try:
                v = np.asarray(vec, dtype=np.float64)
            except (TypeError, ValueError):
                v = np.zeros(0)
            if v.shape != (3,) or not np.all(np.isfinite(v)) or np.linalg.norm(v) == 0:
                raise LipmotionError(f"{source}: {label!r} must be a non-zero [x, y, z] vector")
            frame.append(v / np.linalg.norm(v))
        return cls(points, indices, *frame)

    @property
    def frame(self) -> np.ndarray:
        """The face frame, shape (3, 3): rows are the subject's left, up and forward.

        Orthonormal; see :func:`face_frame`. Local face coordinates of a point p
        are ``frame @ (p - origin)``.
        """
        return face_frame(self.up, self.forward, self.subject_left)

    @property
    def mouth_width(self) -> float:
        """Distance between the mouth corners, mesh units (the rig's face scale)."""
        return float(
            np.linalg.norm(self.points["mouth_corner_left"] - self.points["mouth_corner_right"])
        )

    def to_json_dict(self) -> dict:
        return {
            "up": self.up.tolist(),
            "forward": self.forward.tolist(),
            "subject_left": self.subject_left.tolist(),
            "landmarks": {n: int(self.indices[n]) for n in LANDMARK_NAMES},
        }


def load_landmarks(path: str | os.PathLike, mesh: Mesh) -> Landmarks:
    """Read a landmark JSON file (format in the module docstring) for ``mesh``."""
    from .schema import LandmarksSchema

    p = Path(path)
    if not p.is_file():
        raise LipmotionError(f"{p}: no such landmark file; check the path")
    data = read_json(p, LandmarksSchema, "landmark file").model_dump(exclude_unset=True)
    return Landmarks.from_values(
        mesh,
        data["landmarks"],
        data.get("up", (0.0, 1.0, 0.0)),
        data.get("forward", (0.0, 0.0, 1.0)),
        data.get("subject_left", (1.0, 0.0, 0.0)),
        source=str(p),
    )


def save_landmarks(landmarks: Landmarks, path: str | os.PathLike, as_points: bool = False) -> None:
    """Write landmarks as JSON, atomically: vertex indices, or 3-D points with ``as_points``.

    Points suit a mesh format that does not keep the vertex order (STL merges its
    corner copies): they are snapped to the nearest vertex when read back.
    """

    data = landmarks.to_json_dict()
    if as_points:
        data["landmarks"] = {n: [float(x) for x in landmarks.points[n]] for n in data["landmarks"]}
    with atomic_output(path) as tmp:
        tmp.write_text(json.dumps(data, indent=2) + "\n", encoding="utf-8")


def face_frame(up, forward, subject_left=None) -> np.ndarray:
    """Orthonormal face frame from the declared directions.

    Parameters
    ----------
    up, forward : array-like (3,)
        The face's up and forward (looking) directions in mesh coordinates.
    subject_left : array-like (3,), optional
        The subject's left; only its sign relative to ``up x forward`` is used
        (a mirrored mesh declares the opposite side).

    Returns
    -------
    ndarray, shape (3, 3)
        Rows ``(left, up, forward)``: forward is normalised, up is made
        orthogonal to it, left is ``+-(up x forward)``.
    """
    f = np.asarray(forward, dtype=np.float64)
    u = np.asarray(up, dtype=np.float64)
    f = f / np.linalg.norm(f)
    u = u - (u @ f) * f
    if np.linalg.norm(u) < 1e-9:
        raise LipmotionError("the landmarks' 'up' and 'forward' are parallel; fix them in the file")
    u = u / np.linalg.norm(u)
    left = np.cross(u, f)
    if subject_left is not None and float(np.dot(subject_left, left)) < 0:
        left = -left
    return np.stack([left, u, f])


# --- automatic landmarks -----------------------------------------------------------


def _boundary_loops(faces: np.ndarray, n_vertices: int) -> list[np.ndarray]:
    """Ordered vertex loops along the mesh's open boundary (edges used by one face)."""
    import scipy.sparse as sp
    from scipy.sparse.csgraph import connected_components

    edges = np.sort(np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]]), axis=1)
    uniq, counts = np.unique(edges, axis=0, return_counts=True)
    boundary = uniq[counts == 1]
    if boundary.size == 0:
        return []
    g = sp.coo_matrix(
        (np.ones(len(boundary)), (boundary[:, 0], boundary[:, 1])), shape=(n_vertices,) * 2
    ).tocsr()
    g = (g + g.T).tocsr()
    _, label = connected_components(g, directed=False)
    bverts = np.unique(boundary)
    loops = []
    for lab in np.unique(label[bverts]):
        members = bverts[label[bverts] == lab]
        start = int(members[0])
        order, prev, cur = [start], -1, start
        while len(order) <= members.size:
            nbrs = g.indices[g.indptr[cur]:g.indptr[cur + 1]]
            nxt = [int(x) for x in nbrs if x != prev]
            if not nxt or nxt[0] == start:
                break
            prev, cur = cur, nxt[0]
            order.append(cur)
        if len(order) >= 3:
            loops.append(np.asarray(order))
    return loops


def _front_profile(local: np.ndarray, column: np.ndarray, window: float) -> np.ndarray:
    """The visible vertices of ``column`` seen from the front, sorted by height (up).

    A vertex is hidden when another column vertex within ``window`` in height is
    more than ``window`` in front of it (the inside of the mouth or the nose,
    the back of the head).
    """
    column = column[np.argsort(local[column, 1], kind="stable")]
    y, z = local[column, 1], local[column, 2]
    lo = np.searchsorted(y, y - window, side="left")
    hi = np.searchsorted(y, y + window, side="right")
    front = np.array([z[a:b].max() for a, b in zip(lo, hi, strict=True)])
    return column[z >= front - window]


def _first_peak(values: np.ndarray, drop: float) -> int:
    """Index of the first local maximum of ``values`` followed by a fall of ``drop``."""
    best = 0
    for i in range(1, values.size):
        if values[i] > values[best]:
            best = i
        elif values[best] - values[i] >= drop:
            return best
    return best


def find_landmarks(
    mesh: Mesh, up=(0.0, 1.0, 0.0), forward=(0.0, 0.0, 1.0), subject_left=(1.0, 0.0, 0.0)
) -> Landmarks:
    """Find the rig's landmarks on a face mesh with an open mouth slit.

    The mesh must face ``forward`` (+Z) with ``up`` (+Y) up and have the mouth
    open in its topology: the lips are separate surfaces whose edges form a
    boundary loop (a hole, or lips that touch but are not joined).

    1. The mouth loop: among the mesh's boundary loops, those that face
       forward (their vector area points along ``forward``), are wider than tall,
       centred on the face's midline and smaller than the face (not the outer
       rim of a face mask); the front-most of them.
    2. Mouth corners: the loop's extreme points along the subject's left/right.
    3. Inner lip midpoints: split the loop at the corners into the upper and
       lower lip edge; from each edge's vertex nearest the midline, the lip
       vertices within 0.3 mouth widths along the surface and on the midline;
       the lowest of the upper lip (highest of the lower lip), the front-most
       among equals (the line where touching lips meet).
    4. Outer lip midpoints: on the front profile of the midline (the front-most
       vertex per height), the first bulge of the lip above (below) the inner
       point.
    5. Chin: going down the front profile from the lower lip, the first peak of
       ``forward - up`` (the most anterior-inferior point, gnathion).
    6. Nose tip: the front-most vertex of the front profile up to 1.5 mouth
       widths above the upper lip.

    Parameters
    ----------
    mesh : Mesh
        The face; units free.
    up, forward, subject_left : array-like (3,)
        The face's frame in mesh coordinates (defaults: +Y, +Z, +X).

    Returns
    -------
    Landmarks
        Indices of the found vertices.

    Raises
    ------
    LipmotionError
        Naming the landmark that could not be found and how to pass a landmark
        file (``--landmarks FILE``, format in this module's docstring).
    """
    import scipy.sparse as sp
    from scipy.sparse.csgraph import dijkstra

    hint = (
        "give a landmark file (JSON: {\"landmarks\": {\"mouth_corner_right\": vertex index, ...}}, "
        "see the lipmotion.face.landmarks docs)"
    )
    src = mesh.name
    frame = face_frame(up, forward, subject_left)
    vertices = mesh.vertices
    local = vertices @ frame.T
    lo, hi = local.min(axis=0), local.max(axis=0)
    mid_x = 0.5 * (lo[0] + hi[0])
    extent = hi - lo

    # 1. the mouth loop
    candidates = []
    for loop in _boundary_loops(mesh.faces, mesh.n_vertices):
        p = local[loop]
        ext = np.ptp(p, axis=0)
        area = 0.5 * np.sum(np.cross(p - p.mean(0), np.roll(p, -1, axis=0) - p.mean(0)), axis=0)
        if np.linalg.norm(area) == 0:
            continue
        faces_forward = abs(area[2]) >= 0.5 * np.linalg.norm(area)
        small = ext[0] < 0.6 * extent[0] and ext[1] < 0.6 * extent[1]
        centred = abs(p[:, 0].mean() - mid_x) <= 0.2 * ext[0]
        if faces_forward and small and centred and ext[0] > ext[1]:
            candidates.append(loop)
    if not candidates:
        raise LipmotionError(
            f"{src}: could not find the mouth (landmarks 'mouth_corner_left'/'mouth_corner_right'): "
            f"no open mouth slit facing forward near the midline; {hint}", parameter="landmarks"
        )
    loop = max(candidates, key=lambda lp: local[lp, 2].mean())

    # 2. corners
    i_right, i_left = int(np.argmin(local[loop, 0])), int(np.argmax(local[loop, 0]))
    corner_r, corner_l = int(loop[i_right]), int(loop[i_left])
    width = float(np.linalg.norm(vertices[corner_l] - vertices[corner_r]))
    if width <= 0:
        raise LipmotionError(f"{src}: the mouth slit has no width ('mouth_corner_left'); {hint}", parameter="landmarks")
    centre_x = 0.5 * (local[corner_l, 0] + local[corner_r, 0])

    # 3. inner lip midpoints
    a, b = sorted((i_right, i_left))
    arc1, arc2 = loop[a:b + 1], np.concatenate([loop[b:], loop[:a + 1]])
    if local[arc1, 1].mean() >= local[arc2, 1].mean():
        upper_arc, lower_arc = arc1, arc2
    else:
        upper_arc, lower_arc = arc2, arc1
    f = mesh.faces
    e = np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]])
    lengths = np.linalg.norm(vertices[e[:, 0]] - vertices[e[:, 1]], axis=1)
    graph = sp.coo_matrix((lengths, (e[:, 0], e[:, 1])), shape=(mesh.n_vertices,) * 2).tocsr()
    graph = graph.maximum(graph.T)

    def inner_point(arc: np.ndarray, sign: float, name: str) -> int:
        start = int(arc[np.argmin(np.abs(local[arc, 0] - centre_x))])
        dist = dijkstra(graph, indices=start, limit=0.3 * width)
        near = np.flatnonzero(np.isfinite(dist))
        dx = np.abs(local[near, 0] - centre_x)
        near = near[dx <= dx.min() + 0.02 * width]
        h = sign * local[near, 1]  # height into the lip
        edge = near[h <= h.min() + 0.005 * width]
        if edge.size == 0:  # pragma: no cover - near always holds start
            raise LipmotionError(f"{src}: could not find landmark {name!r}; {hint}", parameter="landmarks")
        return int(edge[np.argmax(local[edge, 2])])

    upper_inner = inner_point(upper_arc, +1.0, "upper_lip_inner")
    lower_inner = inner_point(lower_arc, -1.0, "lower_lip_inner")

    # 4.-6. along the front profile of the midline
    column = np.flatnonzero(np.abs(local[:, 0] - centre_x) <= 0.03 * width)
    profile = _front_profile(local, column, 0.03 * width)
    y_prof = local[profile, 1]

    def walk(from_y: float, direction: float, score: np.ndarray, drop: float, name: str,
             limit: float) -> int:
        sel = (direction * (y_prof - from_y) > 0) & (direction * (y_prof - from_y) <= limit)
        idx = np.flatnonzero(sel)
        if idx.size == 0:
            raise LipmotionError(
                f"{src}: could not find landmark {name!r} (no surface on the midline "
                f"{'above' if direction > 0 else 'below'} the mouth); {hint}", parameter="landmarks"
            )
        idx = idx[np.argsort(direction * (y_prof[idx] - from_y))]
        return int(profile[idx[_first_peak(score[profile[idx]], drop)]])

    z = local[:, 2]
    upper_outer = walk(local[upper_inner, 1], +1, z, 0.005 * width, "upper_lip_outer", 0.5 * width)
    lower_outer = walk(local[lower_inner, 1], -1, z, 0.005 * width, "lower_lip_outer", 0.5 * width)
    chin = walk(local[lower_outer, 1], -1, z - local[:, 1], 0.1 * width, "chin", 2.0 * width)
    nose = walk(local[upper_outer, 1], +1, z, np.inf, "nose_tip", 1.5 * width)
    if local[nose, 2] <= local[upper_outer, 2]:
        raise LipmotionError(
            f"{src}: could not find landmark 'nose_tip' (nothing in front of the upper lip "
            f"above the mouth); {hint}", parameter="landmarks"
        )
    indices = {
        "mouth_corner_right": corner_r,
        "mouth_corner_left": corner_l,
        "upper_lip_outer": upper_outer,
        "lower_lip_outer": lower_outer,
        "upper_lip_inner": upper_inner,
        "lower_lip_inner": lower_inner,
        "chin": chin,
        "nose_tip": nose,
    }
    return Landmarks.from_indices(mesh, indices, up, forward, subject_left, source=src)
