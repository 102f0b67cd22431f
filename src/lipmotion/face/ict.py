"""The default face: the ICT FaceKit head (MIT, (c) 2020 USC ICT), bundled in ``data/``.

A scanned-quality neutral head with a mouth socket, gums and tongue, 32 teeth,
eyeballs and eyelashes, in centimetres (+Y up, facing +Z, the subject's left
+X). ``tools/make_ict_head.py`` trims the source to these parts and stores them
with the eight rig landmarks and the artists' blink shapes
(``data/ict_head.npz``, licence in ``data/LICENSE-ICT-FaceKit``).

The mesh carries its part labels (so the rig moves the lower teeth, lower gums
and tongue with the jaw and keeps the upper ones fixed) and is painted part by
part: skin, lips inside the artists' lip contour (Multi-PIE points 48-59) with
an edge a millimetre wide, eyebrows along Multi-PIE points 17-26 (the scan has no
hair), a dark mouth socket, gums, teeth, eyes with sclera, iris and pupil painted
by angle around each eye's axis, dark eyelashes; the per-vertex gloss makes eyes,
lips, teeth and tongue wet.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field
from importlib import resources

import numpy as np

from . import derived
from .landmarks import LANDMARK_NAMES, Landmarks
from .mesh import Mesh, vertex_components
from .normals import Cornea, VertexNormals

#: Name of the bundled head (``Mesh.name``).
ICT_NAME = "ICT FaceKit head"

# linear RGB albedo and gloss per part
_SKIN = np.array([0.62, 0.36, 0.25])
_LIP = np.array([0.42, 0.13, 0.11])
_SOCKET = np.array([0.09, 0.025, 0.022])
_GUMS = np.array([0.42, 0.11, 0.10])
_TONGUE = np.array([0.38, 0.10, 0.09])
_TEETH = np.array([0.72, 0.67, 0.55])
_EYE_SOCKET = np.array([0.40, 0.17, 0.14])
_SCLERA = np.array([0.78, 0.74, 0.68])
_IRIS = np.array([0.10, 0.055, 0.028])
_LIMBUS = np.array([0.03, 0.02, 0.012])
_PUPIL = np.array([0.004, 0.003, 0.003])
_LASH = np.array([0.015, 0.011, 0.009])
_BROW = np.array([0.03, 0.017, 0.011])
#: Eyebrow half-height over its body and at its tail, cm, and how far its centre line lies
#: below the Multi-PIE brow points (which follow the brow's upper edge), cm.
_BROW_HALF_CM = (0.34, 0.07)
_BROW_DROP_CM = 0.26
#: A short haircut painted on the scalp (the scan has no hair): the hairline's height above the
#: brows (cm) by azimuth around the head's vertical axis (degrees, 0 ahead): the forehead, the
#: temples, a sideburn in front of the ear, over the ear, behind it, the nape. Its edge is
#: soft over _HAIR_EDGE_CM, and the ears (farther than _EAR_X_CM from the midline) stay clear.
_HAIRLINE_DEG = (0, 25, 42, 55, 64, 72, 80, 100, 125, 150, 180)
_HAIRLINE_CM = (5.1, 4.9, 4.1, 2.7, 0.1, -2.1, -1.4, -0.4, -4.9, -7.4, -8.4)
_HAIR_EDGE_CM = 1.2
_EAR_X_CM = 7.95
_HAIR = np.array([0.040, 0.026, 0.018])
_HAIR_COVER = 0.88  # the scalp shows a little through a short cut
_GLOSS = {"skin": 0.12, "mouth_socket": 0.05, "eye_sockets": 0.4, "gums_upper": 0.5,
          "gums_lower": 0.5, "teeth_upper": 0.45, "teeth_lower": 0.45, "eyes": 1.0,
          "eyelashes": 0.0}
_LIP_GLOSS = 0.4

#: Angular radii (degrees from each eye's axis) of the pupil and the iris.
PUPIL_DEG, IRIS_DEG = 11.0, 31.0
#: The cornea's radius as a share of the eyeball's (an adult's 7.8 of 12 mm): the dome that
#: :func:`corneas` shades over each iris, meeting the eyeball at the limbus (IRIS_DEG).
CORNEA_RADIUS = 0.65


@dataclass(frozen=True)
class IctHead:
    """The bundled head: the mesh (painted, with parts), its landmarks and shapes.

    Attributes
    ----------
    mesh : Mesh
    landmarks : Landmarks
    shapes : dict[str, tuple[ndarray, ndarray]]
        Artist-made shapes as (vertex indices (N,), displacements (N, 3) cm):
        ``eyeBlink_L`` and ``eyeBlink_R`` at full weight.
    """

    mesh: Mesh
    landmarks: Landmarks
    shapes: dict[str, tuple[np.ndarray, np.ndarray]] = field(default_factory=dict)


def _bundle() -> dict[str, np.ndarray]:
    path = resources.files("lipmotion.face") / "data" / "ict_head.npz"
    with resources.as_file(path) as p, np.load(p) as data:
        return {k: data[k] for k in data.files}


def _inside_polygon(points: np.ndarray, polygon: np.ndarray) -> np.ndarray:
    """Even-odd test of 2-D points [N, 2] against a closed polygon [K, 2]."""
    from matplotlib.path import Path as MplPath

    return MplPath(polygon).contains_points(points)


def _distance_to_polygon(points: np.ndarray, polygon: np.ndarray) -> np.ndarray:
    """Distance of 2-D points [N, 2] to the polygon's edges, [N]."""
    a = polygon
    b = np.roll(polygon, -1, axis=0)
    ab = b - a
    t = np.clip(((points[:, None] - a[None]) * ab[None]).sum(-1) / (ab * ab).sum(-1)[None], 0, 1)
    nearest = a[None] + t[..., None] * ab[None]
    return np.linalg.norm(points[:, None] - nearest, axis=-1).min(axis=1)


def _catmull_rom(points: np.ndarray, per_segment: int = 8, closed: bool = True) -> np.ndarray:
    """A Catmull-Rom curve through ``points`` [K, D] in order: closed ([K * per_segment, D]),
    or open, each end its own outer neighbour ([(K - 1) * per_segment + 1, D])."""
    if closed:
        p, segments = np.vstack([points[-1:], points, points[:2]]), len(points)
    else:
        p, segments = np.vstack([points[:1], points, points[-1:]]), len(points) - 1
    out = []
    for i in range(1, segments + 1):
        p0, p1, p2, p3 = p[i - 1], p[i], p[i + 1], p[i + 2]
        for t in np.linspace(0, 1, per_segment, endpoint=False):
            t2, t3 = t * t, t * t * t
            out.append(0.5 * (2 * p1 + (p2 - p0) * t + (2 * p0 - 5 * p1 + 4 * p2 - p3) * t2
                              + (3 * p1 - p0 - 3 * p2 + p3) * t3))
    if not closed:
        out.append(points[-1])
    return np.asarray(out)


def _paint(v: np.ndarray, part: np.ndarray, names: tuple[str, ...], lip_outer: np.ndarray,
           landmarks: dict[str, int], brows: np.ndarray | None, faces: np.ndarray
           ) -> tuple[np.ndarray, np.ndarray]:
    """Per-vertex albedo (linear RGB) and gloss of the bundled head (``brows``: Multi-PIE
    points 17-26, right brow's outer end first; ``faces``: its triangles, which tell the
    eyelash strips apart)."""
    colors = np.zeros((len(v), 3))
    gloss = np.zeros(len(v))
    base = {"skin": _SKIN, "mouth_socket": _SOCKET, "eye_sockets": _EYE_SOCKET,
            "gums_upper": _GUMS, "gums_lower": _TONGUE, "teeth_upper": _TEETH,
            "teeth_lower": _TEETH, "eyes": _SCLERA, "eyelashes": _LASH}
    for i, name in enumerate(names):
        colors[part == i] = base[name]
        gloss[part == i] = _GLOSS[name]

    # lips: inside the artists' outer lip contour (smoothed), a 1 mm edge; deeper inside
    # the mouth the inner lip fades to the socket's colour
    skin = part == names.index("skin")
    contour = _catmull_rom(v[lip_outer, :2])
    xy = v[:, :2]
    corner_z = 0.5 * (v[landmarks["mouth_corner_left"], 2] + v[landmarks["mouth_corner_right"], 2])
    near = skin & (v[:, 2] > corner_z - 2.5)
    inside = np.zeros(len(v), bool)
    inside[near] = _inside_polygon(xy[near], contour)
    dist = np.zeros(len(v))
    dist[near] = _distance_to_polygon(xy[near], contour)
    edge = 0.06  # cm, half of the soft edge
    w = np.where(inside, 0.5 + 0.5 * np.clip(dist / edge, 0, 1), 0.5 - 0.5 * np.clip(dist / edge, 0, 1))
    w = np.where(near, w, 0.0)
    depth = np.clip((corner_z - 0.3 - v[:, 2]) / 1.2, 0.0, 1.0)  # behind the corners: the mouth
    lip = _LIP[None] * (1 - depth[:, None]) + _SOCKET[None] * depth[:, None]
    colors = colors * (1 - w[:, None]) + lip * w[:, None]
    gloss = gloss * (1 - w) + _LIP_GLOSS * w

    if brows is not None:  # hair is matte
        hair = _brow_density(v, skin, brows)
        colors = colors * (1 - hair[:, None]) + _BROW * hair[:, None]
        gloss = gloss * (1 - 0.8 * hair)
        hair = _hair_density(v, skin, brows)
        colors = colors * (1 - hair[:, None]) + _HAIR * hair[:, None]
        gloss = gloss * (1 - 0.7 * hair)

    # eyelashes: opaque cards here (the source shades them with a transparent texture, and the
    # bundle keeps the upper ones, a third of their length), so each strip is dark at the lid
    # and fades into the skin toward its tips
    lashes = np.flatnonzero(part == names.index("eyelashes"))
    eyes = np.flatnonzero(part == names.index("eyes"))
    balls = _eyeballs(v, eyes)
    centres = {float(np.sign(v[side[0], 0])): centre for side, centre, _, _ in balls}
    for strip in _strips(lashes, faces):
        centre = centres.get(float(np.sign(v[strip, 0].mean())))
        if centre is None:
            continue
        d = np.linalg.norm(v[strip] - v[lash_roots(v, strip, centre)], axis=1)
        t = d / max(float(d.max()), 1e-9)  # 0 at the lid, 1 at the tips
        fade = np.clip((t - 0.5) / 0.5, 0, 1)[:, None]  # dark over half the lash
        colors[strip] = _LASH * (1 - fade) + _SKIN * fade
    # eyes: sclera, iris, a dark limbal ring, pupil, by the angle from each eye's axis
    normals = VertexNormals(faces, len(v))(v)
    for side, centre, _, ang in balls:
        q = v[side] - centre
        c = np.where((ang < IRIS_DEG)[:, None], _IRIS, _SCLERA)
        ring = np.clip(1 - np.abs(ang - IRIS_DEG + 1.5) / 2.5, 0, 1)[:, None]
        c = c * (1 - ring) + _LIMBUS * ring
        # the pupil; and the eyeball's back, dark as the inside of the eye, which shows through
        # the hole at the pupil's centre (the back's inner layer faces forward)
        pupil = np.maximum(np.clip((PUPIL_DEG + 1.0 - ang) / 2.0, 0, 1),
                           np.clip((ang - 100.0) / 10.0, 0, 1))[:, None]
        # the ball's inner layer (normals toward its centre) is the inside of the eye too: seen
        # through that hole from the side it was sclera lit by the skin's red wrap light
        inner = (np.einsum("ij,ij->i", normals[side], q) < 0) & (ang > PUPIL_DEG + 1.0)
        pupil[inner] = 1.0
        colors[side] = c * (1 - pupil) + _PUPIL * pupil
    return colors.astype(np.float32), gloss.astype(np.float32)


def _hair_density(v: np.ndarray, skin: np.ndarray, brows: np.ndarray) -> np.ndarray:
    """How much of the painted haircut covers each skin vertex, 0.._HAIR_COVER: above the
    hairline (:data:`_HAIRLINE_CM` over the brows' mean height, by azimuth around the vertical
    axis through the middle of the head's depth), soft over :data:`_HAIR_EDGE_CM`."""
    p = v[skin]
    centre_z = 0.5 * (p[:, 2].min() + p[:, 2].max())
    azimuth = np.degrees(np.abs(np.arctan2(p[:, 0], p[:, 2] - centre_z)))
    brow_y = float(v[brows, 1].mean())
    line = brow_y + np.interp(azimuth, _HAIRLINE_DEG, _HAIRLINE_CM)
    cover = np.clip((p[:, 1] - line) / _HAIR_EDGE_CM + 0.5, 0.0, 1.0)
    cover[(np.abs(p[:, 0]) > _EAR_X_CM) & (p[:, 1] < brow_y + 1.0)] = 0.0  # the ears
    out = np.zeros(len(v))
    out[skin] = _HAIR_COVER * cover
    return out


def _brow_density(v: np.ndarray, skin: np.ndarray, brows: np.ndarray) -> np.ndarray:
    """How much eyebrow covers each skin vertex, 0..1: along a smooth curve through each brow's
    five points (dropped a little), full height over the body, tapering to the tail, sparser
    at the inner end, soft-edged."""
    density = np.zeros(len(v))
    for points in (v[brows[:5]], v[brows[5:]][::-1]):  # each brow from its outer end inwards
        curve = _catmull_rom(points - [0.0, _BROW_DROP_CM, 0.0], per_segment=12, closed=False)
        near = np.flatnonzero(skin & (np.linalg.norm(v - points.mean(axis=0), axis=1) < 5.0)
                              & (v[:, 2] > points[:, 2].min() - 1.5))
        if near.size == 0:
            continue
        d = np.linalg.norm(v[near, None, :] - curve[None], axis=2)
        k = d.argmin(axis=1)
        along = k / (len(curve) - 1)  # 0 at the tail, 1 at the inner end
        # full height from three quarters of the way in; the tail tapers to a point
        rise = np.sin(0.5 * np.pi * np.clip(along / 0.75, 0, 1)) ** 0.8
        half = _BROW_HALF_CM[1] + (_BROW_HALF_CM[0] - _BROW_HALF_CM[1]) * rise
        dist = d[np.arange(near.size), k]
        # the inner end fades over its last tenth, the edge over 40 % of the height
        ends = np.clip(along / 0.04, 0, 1) * np.sqrt(np.clip((1.0 - along) / 0.1, 0, 1))
        density[near] = np.maximum(density[near], 0.92 * ends * np.clip(
            (half - dist) / (0.4 * half) + 0.5, 0.0, 1.0))
    return density


def lash_roots(v: np.ndarray, strip: np.ndarray, eye_centre: np.ndarray,
               column_cm: float = 0.15) -> np.ndarray:
    """Where each vertex of an eyelash strip (indices ``strip``) grows from: the strip's vertex
    nearest the eyeball's centre among those within ``column_cm`` of it across the face (x)."""
    p = v[strip]
    r = np.linalg.norm(p - eye_centre, axis=1)
    near = np.abs(p[:, None, 0] - p[None, :, 0]) <= column_cm
    return strip[np.argmin(np.where(near, r[None, :], np.inf), axis=1)]


def _strips(vertices: np.ndarray, faces: np.ndarray) -> list[np.ndarray]:
    """``vertices`` (indices) grouped by the connected piece of the mesh each lies in."""
    if vertices.size == 0:
        return []
    label = vertex_components(faces, int(max(vertices.max(), faces.max())) + 1)[vertices]
    return [vertices[label == k] for k in np.unique(label)]


def _eye_axis(p: np.ndarray) -> np.ndarray:
    """The unit axis of an eyeball's points ``p`` at rest: the eyes look slightly outward."""
    axis = np.array([np.sign(p[0, 0]) * 0.12, 0.0, 1.0])
    return axis / np.linalg.norm(axis)


def _eyeballs(v: np.ndarray, eyes: np.ndarray) -> list[tuple[np.ndarray, np.ndarray, np.ndarray,
                                                               np.ndarray]]:
    """Each eyeball of the vertex indices ``eyes`` (one each side of x = 0, +X first): its
    indices, its centre, its axis at rest and each vertex's angle from that axis, degrees."""
    out = []
    for side in (eyes[v[eyes, 0] > 0], eyes[v[eyes, 0] < 0]):
        p = v[side]
        centre, axis = _sphere_centre(p), _eye_axis(p)
        q = p - centre
        ang = np.degrees(np.arccos(np.clip(q @ axis / np.linalg.norm(q, axis=1), -1, 1)))
        out.append((side, centre, axis, ang))
    return out


def corneas(v: np.ndarray, eyes: np.ndarray) -> tuple[Cornea, ...]:
    """Each eyeball's cornea (vertex indices ``eyes``, one ball each side of x = 0): its iris
    and pupil vertices shaded as a sphere of CORNEA_RADIUS times the ball's through the
    limbus, its centre tied to four of the ball's vertices (:class:`~lipmotion.face.normals.Cornea`)."""
    out = []
    for side, centre, axis, ang in _eyeballs(v, eyes):
        q = v[side] - centre
        radius = float(np.median(np.linalg.norm(q, axis=1)[ang > IRIS_DEG + 5]))
        rc, limbus = CORNEA_RADIUS * radius, np.radians(IRIS_DEG)
        dome = centre + axis * (radius * np.cos(limbus)
                                - np.sqrt(rc**2 - (radius * np.sin(limbus)) ** 2))
        # four spread, non-coplanar vertices of the ball: front, top, side, back
        anchors = side[[int(np.argmax(q @ axis)), int(np.argmax(q[:, 1])),
                        int(np.argmax(q[:, 0] * np.sign(axis[0]))), int(np.argmin(q @ axis))]]
        a = np.vstack([v[anchors].T, np.ones(4)])
        weights = np.linalg.solve(a, np.append(dome, 1.0))
        out.append(Cornea(side[ang < IRIS_DEG], anchors, weights))
    return tuple(out)


def _sphere_centre(points: np.ndarray) -> np.ndarray:
    """Least-squares sphere centre of points [N, 3]."""
    a = np.c_[2 * points, np.ones(len(points))]
    sol = np.linalg.lstsq(a, (points**2).sum(axis=1), rcond=None)[0]
    return sol[:3]


@functools.lru_cache(maxsize=1)
def load_ict_head() -> IctHead:
    """The bundled ICT head, painted, with its parts, landmarks, blink and gaze shapes (cached)."""
    data = _bundle()
    v = data["vertices"].astype(np.float64)
    names = tuple(str(n) for n in data["part_names"])
    part = data["part"].astype(np.int64)
    lm_index = {n: int(i) for n, i in zip(LANDMARK_NAMES, data["landmarks"], strict=True)}
    lip_outer = data["lip_outer"]
    brows = data["brows"] if "brows" in data else None
    faces = data["faces"].astype(np.int64)
    colors, gloss = derived.cached("paint", (v, part, names, lip_outer, tuple(lm_index.items()),
                                             brows, faces),
                                   lambda: _paint(v, part, names, lip_outer, lm_index, brows, faces))
    eyes = np.flatnonzero(part == names.index("eyes"))
    mesh = Mesh(v, faces, colors, name=ICT_NAME, vertex_gloss=gloss,
                part_labels=part, part_names=names, corneas=corneas(v, eyes))
    landmarks = Landmarks.from_indices(mesh, lm_index)
    shapes = {}
    for name in ("eyeBlink_L", "eyeBlink_R"):
        shapes[name] = (data[f"{name}_index"].astype(np.int64),
                        data[f"{name}_delta"].astype(np.float64))
    shapes.update(gaze_shapes(v, eyes))
    return IctHead(mesh, landmarks, shapes)


def gaze_shapes(v: np.ndarray, eyes: np.ndarray) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Both eyeballs (vertex indices ``eyes``, one ball each side of x = 0) turned about their
    centres by :data:`~lipmotion.face.life.GAZE_SHAPE_DEG` toward the subject's left (+X),
    right, up (+Y) and down: :data:`~lipmotion.face.life.GAZE_SHAPES` as (indices,
    displacements), for a head facing +Z."""
    from .life import GAZE_SHAPE_DEG, GAZE_SHAPES

    t = np.radians(GAZE_SHAPE_DEG)
    c, s = np.cos(t), np.sin(t)
    turns = {  # rotations taking the eye's axis (+Z) toward +X, -X, +Y, -Y
        GAZE_SHAPES[0]: np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]]),
        GAZE_SHAPES[1]: np.array([[c, 0, -s], [0, 1, 0], [s, 0, c]]),
        GAZE_SHAPES[2]: np.array([[1, 0, 0], [0, c, s], [0, -s, c]]),
        GAZE_SHAPES[3]: np.array([[1, 0, 0], [0, c, -s], [0, s, c]]),
    }
    balls = _eyeballs(v, eyes)
    idx = np.concatenate([side for side, _, _, _ in balls])
    rel = np.concatenate([v[side] - centre for side, centre, _, _ in balls])
    return {name: (idx, rel @ rot.T - rel) for name, rot in turns.items()}
