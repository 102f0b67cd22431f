"""The built-in head: a stylised human head generated entirely by this code.

No asset is downloaded or shipped: the skin is a signed-distance model (smooth
unions of ellipsoids, a nose, lips, a jaw cut by planes, eye sockets, a neck)
sampled by a structured (azimuth x elevation) grid of rays from a point between
the ears, so every vertex and every landmark is known by construction.

Layout (centimetres; +Y up, the face looks toward +Z, the subject's left is +X;
the origin is between the ears at eye level), sized after ``shared/FACE.md``
(male averages): chin 11.5 cm below the eye line, lip line 4.9 cm above the
chin, mouth 5.1 cm wide, nose tip about 2 cm in front of the face.

Parts, all in one :class:`~lipmotion.face.mesh.Mesh` (see :attr:`Head.regions`):

- ``skin``: one grid from the crown (a pole) to the bottom of the neck (a pole),
  cut open along the mouth line: between the mouth corners the row of the lip
  line exists twice, once for the upper lip and once for the lower lip, so the
  lips are separate surfaces and the mouth can open.
- ``cavity``: a pouch sewn to that slit: the inner lips roll back from the slit
  into a dark mouth cavity closed at the throat, so the skin and the cavity form
  one surface with no hole to the background whatever the jaw does.
- ``teeth_upper`` (fixed to the skull) and ``teeth_lower`` (below the lip line,
  moves with the jaw), ``eyes`` (white, iris, pupil) and ``ears``: closed
  separate surfaces.

Colours are per-vertex linear RGB: skin, redder lips, a dark cavity, teeth,
eyes, hair and brows.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import LipmotionError
from .landmarks import Landmarks, save_landmarks
from .mesh import MESH_WRITE_SUFFIXES, Mesh, save_mesh

#: Accepted range of :func:`build_head`'s ``resolution`` (total vertex count).
MIN_RESOLUTION = 500
MAX_RESOLUTION = 400_000

# --- layout constants (cm) ---------------------------------------------------
_Y_LIP = -6.6  # lip line (stomion) height at the midline
_H0 = 10.75  # horizontal distance of the lip line from the vertical axis, midline
_U_CORNER = 0.259  # azimuth of the mouth corners (rad)
_LIP_GAP = 0.08  # gap between the lips at rest, midline
_A_SLIT = float(np.arctan2(_Y_LIP, _H0))  # front elevation of the lip-line row

# colours, linear RGB
_SKIN = np.array([0.70, 0.42, 0.29])
_LIP = np.array([0.50, 0.13, 0.12])
_HAIR = np.array([0.045, 0.025, 0.014])
_BROW = np.array([0.06, 0.035, 0.02])
_CAVITY = np.array([0.035, 0.006, 0.006])
_TONGUE = np.array([0.16, 0.035, 0.035])
_TEETH = np.array([0.60, 0.56, 0.45])
_SCLERA = np.array([0.80, 0.77, 0.72])
_IRIS = np.array([0.16, 0.08, 0.035])
_PUPIL = np.array([0.008, 0.006, 0.005])


@dataclass(frozen=True)
class Head:
    """The built-in head.

    Attributes
    ----------
    mesh : Mesh
        Triangles (counter-clockwise from outside) with per-vertex linear-RGB
        colours, in centimetres.
    landmarks : Landmarks
        The eight rig landmarks, as vertex indices of ``mesh`` on the skin.
    regions : dict[str, ndarray of int]
        Vertex indices of each part: ``skin`` (the grid, lips included),
        ``upper_lip``, ``lower_lip`` (their vermilion), ``cavity`` (the pouch's
        own vertices; its mouth is the slit), ``cavity_upper``,
        ``cavity_lower`` (its halves; the ring corners, on the lip line, are in
        both), ``teeth_upper`` (above the lip line), ``teeth_lower`` (below
        it), ``eyes``, ``ears``, and ``slit_upper``, ``slit_lower``: the lip
        edges at the slit from the right corner to the left corner (the two
        corners are in both).
    jaw_pivot : ndarray, shape (3,)
        Midpoint of the two jaw joints by construction (cm): 9.5 cm behind the
        lips and 3.5 cm above the lip line.
    """

    mesh: Mesh
    landmarks: Landmarks
    regions: dict[str, np.ndarray] = field(default_factory=dict)
    jaw_pivot: np.ndarray = field(default_factory=lambda: np.zeros(3))


# =============================================================================
# signed-distance primitives (approximate distances, cm)
# =============================================================================


def _ellipsoid(P, c, r):
    """Ellipsoid, centre c, semi-axes r; P = (x, y, z) arrays."""
    qx, qy, qz = (P[0] - c[0]) / r[0], (P[1] - c[1]) / r[1], (P[2] - c[2]) / r[2]
    k0 = np.sqrt(qx * qx + qy * qy + qz * qz)
    qx, qy, qz = qx / r[0], qy / r[1], qz / r[2]
    k1 = np.sqrt(qx * qx + qy * qy + qz * qz)
    return k0 * (k0 - 1.0) / np.maximum(k1, 1e-12)


def _sphere(P, c, r):
    dx, dy, dz = P[0] - c[0], P[1] - c[1], P[2] - c[2]
    return np.sqrt(dx * dx + dy * dy + dz * dz) - r


def _round_cone(P, a, b, ra, rb):
    """Distance to a cone between spheres (a, ra) and (b, rb), rounded ends."""
    a = np.asarray(a, float)
    ba = np.asarray(b, float) - a
    l2 = float(ba @ ba)
    rr = ra - rb
    a2 = l2 - rr * rr
    il2 = 1.0 / l2
    pa = (P[0] - a[0], P[1] - a[1], P[2] - a[2])
    y = pa[0] * ba[0] + pa[1] * ba[1] + pa[2] * ba[2]
    z = y - l2
    x2 = sum((pa[i] * l2 - y * ba[i]) ** 2 for i in range(3))
    y2 = y * y * l2
    z2 = z * z * l2
    k = np.sign(rr) * rr * rr * x2
    d_mid = (np.sqrt(x2 * a2 * il2) + y * rr) * il2 - ra
    d_b = np.sqrt(x2 + z2) * il2 - rb
    d_a = np.sqrt(x2 + y2) * il2 - ra
    return np.where(
        np.sign(z) * a2 * z2 > k, d_b, np.where(np.sign(y) * a2 * y2 < k, d_a, d_mid)
    )


def _smin(a, b, k):
    h = np.maximum(k - np.abs(a - b), 0.0) / k
    return np.minimum(a, b) - h * h * k * 0.25


def _smax(a, b, k):
    return -_smin(-a, -b, k)


def _arch(u):
    """Horizontal distance (cm) of the mouth's arch from the vertical axis at azimuth u."""
    return _H0 * (0.6 + 0.4 * np.exp(-((u / 0.55) ** 2)))


def _lip_frame(p):
    """Coordinates along the mouth: (arc s, height above the lip-line cone, depth).

    ``p`` is an (..., 3) array or an (x, y, z) tuple of arrays.
    """
    x, y, z = (p[..., 0], p[..., 1], p[..., 2]) if isinstance(p, np.ndarray) else p
    u = np.arctan2(x, z)
    h = np.hypot(x, z)
    ha = _arch(u)
    s = u * ha
    yl = y - _Y_LIP * h / ha  # zero on the cone of rays of the lip-line row
    return s, yl, h - ha


def _lip_heights(s):
    """Vermilion heights (cm) of the upper and lower lip along the arc s."""
    sc = _U_CORNER * _arch(_U_CORNER) * 1.0
    t = np.clip(np.abs(s) / sc, 0.0, 1.0)
    bow = 1.0 - 0.16 * np.exp(-((s / 0.30) ** 2)) + 0.05 * np.exp(-(((np.abs(s) - 0.55) / 0.3) ** 2))
    hu = 0.95 * (1.0 - t**2) ** 0.55 * bow
    hl = 1.0 * (1.0 - t**2.2) ** 0.6
    return hu, hl


#: Features of the face (nose, eyes, lips, cheeks, ...) lie in front of this plane
#: (z, cm) with their blending; behind it only the skull, jaw and neck count.
_FEATURES_Z = 2.0


def _skin_sdf(p):
    """Signed distance (approximate, cm) of the head's skin at points p (..., 3); < 0 inside."""
    p = np.asarray(p, dtype=np.float64)
    shape = p.shape[:-1]
    flat = p.reshape(-1, 3)
    P = (np.ascontiguousarray(flat[:, 0]), np.ascontiguousarray(flat[:, 1]),
         np.ascontiguousarray(flat[:, 2]))
    d = _base_sdf(P)
    front = np.flatnonzero(P[2] > _FEATURES_Z)
    if front.size:
        Pf = (P[0][front], P[1][front], P[2][front])
        d[front] = _feature_sdf(Pf, d[front])
    return d.reshape(shape)


_NECK_R = (5.1, 5.0)  # semi-axes of the neck (x, z), cm
_NECK_Z = -1.9  # z of the neck's axis, cm
_FLOOR_N = np.array([0.0, -0.932, -0.361])
_FLOOR_P = np.array([0.0, -11.6, 8.6])


def _floor(P):
    """The sloping floor under the jaw, from the chin up to the jaw angle (> 0 below it)."""
    return (P[1] - _FLOOR_P[1]) * _FLOOR_N[1] + (P[2] - _FLOOR_P[2]) * _FLOOR_N[2]


def _base_sdf(P):
    """Skull and forehead, lower face (its bottom the front-view outline of the jaw), neck."""
    x, y, z = P
    cranium = _ellipsoid(P, (0.0, 2.2, -0.1), (7.55, 9.4, 9.85))
    cranium = _smin(cranium, _ellipsoid(P, (0.0, 4.2, 4.8), (5.8, 5.0, 5.2)), 2.0)  # forehead
    face = _smax(_ellipsoid(P, (0.0, -4.5, 3.7), (5.85, 7.1, 6.8)), _floor(P), 2.0)
    d = _smin(cranium, face, 2.5)
    # neck, cut flat at the bottom
    neck = np.hypot(x / _NECK_R[0], (z - _NECK_Z) / _NECK_R[1]) * _NECK_R[1] - _NECK_R[1]
    neck = _smax(neck, y - (-4.0), 4.0)
    d = _smin(d, neck, 2.5)
    return _smax(d, -(y + 20.5), 0.6)


def _feature_sdf(P, d):
    """Add the face's features to the base distance d (points in front of _FEATURES_Z)."""
    Pm = (np.abs(P[0]), P[1], P[2])  # symmetric features are modelled on the left (+X) side
    # brow ridge, cheekbones, muzzle, jaw front, chin, cheeks
    d = _smin(d, _ellipsoid(Pm, (2.55, 1.75, 8.5), (2.2, 0.75, 1.3)), 1.6)
    d = _smin(d, _ellipsoid(Pm, (4.2, -1.0, 7.0), (1.9, 1.15, 2.0)), 1.8)
    d = _smin(d, _ellipsoid(P, (0.0, -6.9, 6.4), (3.9, 3.5, 4.0)), 1.6)
    mandible = _smax(_ellipsoid(P, (0.0, -9.3, 7.2), (3.6, 2.1, 2.5)), _floor(P), 1.0)
    d = _smin(d, mandible, 1.8)
    d = _smin(d, _ellipsoid(P, (0.0, -10.0, 8.95), (1.9, 1.25, 1.25)), 1.2)
    d = _smin(d, _ellipsoid(Pm, (3.4, -4.7, 7.0), (1.8, 1.8, 1.9)), 2.0)
    d = _smin(d, _ellipsoid(Pm, (3.9, -3.1, 6.4), (1.6, 1.8, 1.9)), 1.8)
    # eye sockets
    d = _smax(d, -_ellipsoid(Pm, (3.15, 0.15, 9.05), (1.75, 1.15, 1.35)), 1.2)
    # nose: bridge and dorsum, tip, septum, wings (alae)
    nose = _round_cone(P, (0.0, 1.0, 9.2), (0.0, -2.75, 11.7), 0.45, 0.72)
    nose = _smin(nose, _ellipsoid(P, (0.0, -2.9, 11.75), (0.78, 0.72, 0.8)), 0.5)
    nose = _smin(nose, _ellipsoid(P, (0.0, -2.6, 10.6), (0.55, 1.6, 1.2)), 0.6)
    nose = _smin(nose, _ellipsoid(Pm, (1.0, -3.4, 10.85), (0.58, 0.52, 0.62)), 0.7)
    d = _smin(d, nose, 0.6)
    # eyelids hug the eyeball, then the almond opening uncovers it
    d = _smin(d, _sphere(Pm, _EYE_CENTRE, _EYE_RADIUS + 0.14), 0.35)
    d = _smax(d, -_eye_opening(Pm), 0.2)
    # lips, in the frame that follows the mouth's arch
    Q = _lip_frame(P)
    sc = _U_CORNER * _arch(_U_CORNER)
    upper = _ellipsoid(Q, (0.0, 0.42, -0.25), (sc + 0.05, 0.55, 0.68))
    lower = _ellipsoid(Q, (0.0, -0.50, -0.40), (sc - 0.05, 0.62, 0.74))
    return _smin(d, np.minimum(upper, lower), 0.35)


_EYE_CENTRE = np.array([3.15, 0.05, 7.65])


def _eye_opening(Pm):
    """Region cut out of the lids to show the eyeball: an almond in angles about its centre."""
    qx, qy, qz = Pm[0] - _EYE_CENTRE[0], Pm[1] - _EYE_CENTRE[1], Pm[2] - _EYE_CENTRE[2]
    hxz = np.hypot(qx, qz)
    r = np.hypot(hxz, qy)
    phi = np.arctan2(qx, qz) + 0.02  # lateral angle, 0 a little outward
    theta = np.arctan2(qy, hxz) + 0.04 - 0.06 * phi
    e = np.hypot(phi / 0.92, theta / 0.41)
    ang = (e - 1.0) * 0.43 * r
    shell = np.maximum(r - (_EYE_RADIUS + 0.8), (_EYE_RADIUS - 0.4) - r)
    return np.maximum(ang, shell)


_EYE_RADIUS = 1.2


# =============================================================================
# grids
# =============================================================================


def _pinned_knots(lo, hi, n, density, pins):
    """n+1 increasing knots from lo to hi spaced by ``density``, hitting ``pins`` exactly."""
    xs = np.linspace(lo, hi, 4097)
    g = density(xs)
    cdf = np.concatenate([[0.0], np.cumsum(0.5 * (g[1:] + g[:-1]) * np.diff(xs))])
    cdf /= cdf[-1]
    anchors = [lo, *sorted(pins), hi]
    ta = np.interp(anchors, xs, cdf)
    ka = np.round(ta * n).astype(int)
    ka[0], ka[-1] = 0, n
    for j in range(1, len(ka)):
        ka[j] = max(ka[j], ka[j - 1] + 1)
    for j in range(len(ka) - 2, -1, -1):
        ka[j] = min(ka[j], ka[j + 1] - 1)
    out = np.empty(n + 1)
    for j in range(len(anchors) - 1):
        t = np.linspace(ta[j], ta[j + 1], ka[j + 1] - ka[j] + 1)
        out[ka[j] : ka[j + 1] + 1] = np.interp(t, cdf, xs)
        out[ka[j]], out[ka[j + 1]] = anchors[j], anchors[j + 1]
    return out, ka[1:-1]


def _col_density(u):
    u = np.abs(u)
    return (
        0.22
        + 1.9 * np.exp(-0.5 * (u / 0.62) ** 2)
        + 2.4 * np.exp(-0.5 * (u / 0.22) ** 2)
        + 1.0 * np.exp(-0.5 * ((u - 0.37) / 0.10) ** 2)
    )


def _row_density(a):
    """Rows per radian of front elevation: the face, most at the lips and eyes; the neck
    (which the rays from the centre of the head see within a narrow band) by its height."""
    return (
        0.20
        + 2.6 * np.exp(-0.5 * ((a + 0.15) / 0.40) ** 2)
        + 9.0 * np.exp(-0.5 * ((a - _A_SLIT) / 0.075) ** 2)
        + 1.6 * np.exp(-0.5 * ((a - 0.01) / 0.06) ** 2)
        + 0.6 * np.exp(-0.5 * ((a + 1.12) / 0.15) ** 2)
        + 5.0 * (_smoothstep(-1.44, -1.42, a) - _smoothstep(-1.31, -1.29, a))
    )


def _neck_distance(u):
    """Horizontal distance (cm) from the vertical axis to the neck's surface at azimuth u."""
    su, cu = np.sin(u), np.cos(u)
    qa = (su / _NECK_R[0]) ** 2 + (cu / _NECK_R[1]) ** 2
    qb = 2.0 * _NECK_Z * cu / _NECK_R[1] ** 2
    qc = (_NECK_Z / _NECK_R[1]) ** 2 - 1.0
    return (-qb + np.sqrt(qb * qb - 4.0 * qa * qc)) / (2.0 * qa)


def _ray_dirs(u, a):
    """Unit ray directions for azimuth u and front elevation a (broadcast).

    The elevation is scaled per azimuth so that a row keeps about the same height
    all around: along the mouth's arch in the face, along the neck below the chin.
    """
    w = _smoothstep(-0.95, -1.3, a)
    hu = (1.0 - w) * _arch(u) / _H0 + w * _neck_distance(u) / _neck_distance(0.0)
    elev = np.arctan2(np.sin(a), np.cos(a) * hu)
    ce = np.cos(elev)
    return np.stack([ce * np.sin(u), np.sin(elev), ce * np.cos(u)], axis=-1)


def _raycast(dirs, sdf, step=0.4, iters=16):
    """Distance along unit rays from the origin to the outermost crossing of ``sdf``.

    Each ray starts on an ellipsoid enclosing the head, steps inward by ``step``
    (cm) until it is inside, then bisects that step: the first surface met from
    outside is found even where a ray would cross the skin more than once.
    """
    c = np.array([0.0, -5.0, 0.0])
    rad = np.array([9.0, 20.0, 14.5])
    # ray o + t d with o = 0 against the ellipsoid |(x - c) / rad| = 1
    dd = dirs / rad
    oc = -c / rad
    qa = np.sum(dd * dd, axis=1)
    qb = 2.0 * np.sum(dd * oc, axis=1)
    qc = np.sum(oc * oc) - 1.0
    t_out = (-qb + np.sqrt(qb * qb - 4.0 * qa * qc)) / (2.0 * qa)
    hi = t_out.copy()
    todo = np.arange(dirs.shape[0])
    while todo.size:
        lo_try = hi[todo] - step
        inside = sdf(dirs[todo] * lo_try[:, None]) < 0.0
        hi[todo[~inside]] = lo_try[~inside]
        todo = todo[~inside & (lo_try > 2 * step)]
    lo = np.maximum(hi - step, 0.0)
    for _ in range(iters):
        mid = 0.5 * (lo + hi)
        inside = sdf(dirs * mid[:, None]) < 0.0
        lo = np.where(inside, mid, lo)
        hi = np.where(inside, hi, mid)
    return 0.5 * (lo + hi)


def _sizes(scale):
    """Part sizes for a size scale (1.0 ~ 5,000 vertices)."""
    n_u = max(20, 2 * int(round(48 * scale)))
    n_v = max(14, int(round(46 * scale)))
    n_ring = int(np.clip(round(9 * scale**0.5), 5, 18))
    eye = (max(5, int(round(10 * scale))), max(8, int(round(16 * scale))))
    teeth = (max(8, int(round(22 * scale))), max(4, int(round(8 * scale))))
    ear = (max(4, int(round(10 * scale))), max(6, int(round(14 * scale))))
    return n_u, n_v, n_ring, eye, teeth, ear


def _count(scale):
    n_u, n_v, n_ring, eye, teeth, ear = _sizes(scale)
    half, _ = _pinned_knots(0.0, np.pi, n_u // 2, _col_density, [_U_CORNER])
    i_c = int(np.argmin(np.abs(half - _U_CORNER)))
    loop = 4 * i_c
    skin = n_u * (n_v - 2) + 2 + (2 * i_c - 1)
    cavity = n_ring * loop + 1
    eyes = 2 * (eye[0] * eye[1] + 2)
    teeth_n = 2 * (teeth[0] * teeth[1] + 2)
    ears = 2 * (ear[0] * ear[1] + 2)
    return skin + cavity + eyes + teeth_n + ears


def _scale_for(resolution):
    lo, hi = 0.05, 20.0
    for _ in range(40):
        mid = np.sqrt(lo * hi)
        if _count(mid) < resolution:
            lo = mid
        else:
            hi = mid
    return lo if abs(_count(lo) - resolution) <= abs(_count(hi) - resolution) else hi


# =============================================================================
# parts
# =============================================================================


def _grid_faces(rows):
    """Quads of a (rows x columns) index array, periodic in the columns, as triangles."""
    a = rows[:-1, :]
    b = rows[1:, :]
    a2 = np.roll(a, -1, axis=1)
    b2 = np.roll(b, -1, axis=1)
    t1 = np.stack([a, b, b2], axis=-1).reshape(-1, 3)
    t2 = np.stack([a, b2, a2], axis=-1).reshape(-1, 3)
    return np.concatenate([t1, t2])


def _uv_sphere_grid(n_rings, n_around):
    """Index layout for a closed grid: pole 0, rings 1..n_rings, pole last."""
    idx = 1 + np.arange(n_rings * n_around).reshape(n_rings, n_around)
    last = n_rings * n_around + 1
    faces = [_grid_faces(idx)]
    top = idx[0]
    bot = idx[-1]
    faces.append(np.stack([np.zeros_like(top), top, np.roll(top, -1)], axis=-1))
    faces.append(np.stack([np.full_like(bot, last), np.roll(bot, -1), bot], axis=-1))
    return np.concatenate(faces), last + 1


def _orient_outward(vertices, faces):
    """Flip all faces of a closed part if its signed volume is negative (normals inward)."""
    v = vertices[faces]
    vol = np.einsum("ij,ij->i", v[:, 0], np.cross(v[:, 1], v[:, 2])).sum()
    return faces if vol > 0 else faces[:, ::-1].copy()


def _eyeball(n_rings, n_around, centre):
    """A UV sphere whose front pole looks along +Z, painted pupil, iris, white."""
    # polar angles from the front pole: dense at the pupil and iris edges
    base = np.linspace(0.0, np.pi, n_rings + 2)[1:-1]
    fixed = np.array([0.13, 0.17, 0.42, 0.47])
    polar = np.sort(np.concatenate([fixed, base[base > 0.62]]))[:n_rings]
    if polar.size < n_rings:
        polar = np.sort(np.concatenate([polar, np.linspace(0.7, 2.9, n_rings - polar.size)]))
    phi = np.linspace(0.0, 2 * np.pi, n_around, endpoint=False)
    st, ct = np.sin(polar)[:, None], np.cos(polar)[:, None]
    ring = np.stack(
        [st * np.cos(phi), st * np.sin(phi), np.broadcast_to(ct, (n_rings, n_around))], axis=-1
    ).reshape(-1, 3)
    unit = np.concatenate([[[0.0, 0.0, 1.0]], ring, [[0.0, 0.0, -1.0]]])
    faces, _ = _uv_sphere_grid(n_rings, n_around)
    verts = centre + _EYE_RADIUS * unit
    ang = np.arccos(np.clip(unit[:, 2], -1, 1))
    col = np.where(
        (ang < 0.15)[:, None],
        _PUPIL,
        np.where((ang < 0.445)[:, None], _IRIS * (0.8 + 0.6 * ang[:, None]), _SCLERA),
    )
    return verts, _orient_outward(verts, faces), col


def _teeth(n_arch, n_cs, upper, y_slit, z_slit):
    """A row of teeth: a rounded slab swept along the dental arch, capped."""
    w = 2.45 if upper else 2.2
    x = np.linspace(-w, w, n_arch)
    # cross-section: rounded rectangle in (height h, depth d), anticlockwise
    t = np.linspace(0.0, 2 * np.pi, n_cs, endpoint=False)
    ch, cd = np.cos(t), np.sin(t)
    pw = 0.35
    hh = np.sign(ch) * np.abs(ch) ** pw
    dd = np.sign(cd) * np.abs(cd) ** pw
    height = 0.65
    thick = 0.24 if upper else 0.2
    # where one tooth meets the next (incisors, laterals, canines, premolars)
    if upper:
        bounds = np.array([-2.45, -1.72, -0.9, 0.0, 0.9, 1.72, 2.45])
    else:
        bounds = np.array([-2.2, -1.55, -1.0, -0.5, 0.0, 0.5, 1.0, 1.55, 2.2])
    # distance to the nearest tooth boundary -> scallop and interdental darkening
    gap = np.min(np.abs(x[:, None] - bounds[None, :]), axis=1)
    scallop = 0.05 * np.exp(-((gap / 0.1) ** 2))
    kappa = 0.20 if upper else 0.22
    z_front = z_slit - 1.05 if upper else z_slit - 1.35
    zc = z_front - thick - kappa * x**2
    # tangent of the arch in the x-z plane and its normal
    tx = np.ones_like(x)
    tz = -2 * kappa * x
    tn = np.hypot(tx, tz)
    nx, nz = -tz / tn, tx / tn  # forward-pointing normal
    if upper:
        y_edge = y_slit + 0.03 + scallop
        yc = y_edge + height
    else:
        y_edge = y_slit - 0.16 - scallop
        yc = y_edge - height
    # point = centre + h * height * up + d * thick * forward-normal
    px = x[:, None] + dd[None, :] * thick * nx[:, None]
    pz = zc[:, None] + dd[None, :] * thick * nz[:, None]
    py = yc[:, None] + hh[None, :] * height
    ring = np.stack([px, py, pz], axis=-1).reshape(-1, 3)
    cap0 = np.array([x[0], yc[0], zc[0]])
    cap1 = np.array([x[-1], yc[-1], zc[-1]])
    verts = np.concatenate([[cap0], ring, [cap1]])
    faces, _ = _uv_sphere_grid(n_arch, n_cs)
    faces = _orient_outward(verts, faces)
    dark = np.exp(-((gap / 0.05) ** 2))
    shade = np.repeat(1.0 - 0.55 * dark, n_cs)
    col = np.concatenate([[_TEETH * 0.6], _TEETH[None, :] * shade[:, None], [_TEETH * 0.6]])
    return verts, faces, col


def _ear(n_rings, n_around):
    """The left ear: a flattened, cupped ellipsoid shell with a rim (x > 0 side)."""
    polar = np.linspace(0.0, np.pi, n_rings + 2)[1:-1]
    phi = np.linspace(0.0, 2 * np.pi, n_around, endpoint=False)
    st, ct = np.sin(polar)[:, None], np.cos(polar)[:, None]
    # local frame: a = thickness axis (outward), b = up, c = front-back
    a = np.broadcast_to(ct, (n_rings, n_around))
    b = st * np.sin(phi)
    c = st * np.cos(phi)
    unit = np.concatenate([[[1.0, 0.0, 0.0]], np.stack([a, b, c], -1).reshape(-1, 3), [[-1, 0, 0]]])
    # cup: the outer face (a > 0) is pushed in (the concha, low and to the front), rim kept
    rr = np.hypot(unit[:, 1] + 0.12, (unit[:, 2] - 0.15) * 1.1)
    cup = np.where(unit[:, 0] > 0, 1.3 * np.exp(-((rr / 0.55) ** 2)), 0.0)
    la = (unit[:, 0] - cup * unit[:, 0]) * 0.42
    lb = unit[:, 1] * 3.0
    # outline: round and wide at the top (helix), narrower toward the lobe
    lc = unit[:, 2] * 1.85 * (1.0 + 0.16 * unit[:, 1])
    local = np.stack([la, lb, lc], axis=-1)
    # place: flare out by 18 degrees (back edge away from the head), tilt back 12
    fl = np.radians(18.0)
    rot_y = np.array([[np.cos(fl), 0, -np.sin(fl)], [0, 1, 0], [np.sin(fl), 0, np.cos(fl)]])
    tl = np.radians(-12.0)
    rot_x = np.array([[1, 0, 0], [0, np.cos(tl), -np.sin(tl)], [0, np.sin(tl), np.cos(tl)]])
    verts = local @ (rot_x @ rot_y).T + np.array([7.85, -0.9, -1.0])
    faces, _ = _uv_sphere_grid(n_rings, n_around)
    faces = _orient_outward(verts, faces)
    shade = 1.0 - 0.5 * cup / 1.3
    col = (_SKIN * np.array([1.02, 0.92, 0.9]))[None, :] * shade[:, None]
    return verts, faces, col


# =============================================================================
# the head
# =============================================================================


def build_head(resolution: int = 5000) -> Head:
    """Generate the built-in head.

    Parameters
    ----------
    resolution : int
        Approximate total number of vertices (within a few percent), from
        ``MIN_RESOLUTION`` (500) to ``MAX_RESOLUTION`` (400,000). The grid lines
        concentrate around the mouth, so the lips stay smooth at low counts.

    Returns
    -------
    Head
        Mesh (cm, +Y up, facing +Z, subject's left +X), landmarks, part regions
        and the jaw pivot. The result depends only on ``resolution``.
    """
    n_u, n_v, n_ring, eye_n, teeth_n, ear_n = _sizes(_scale_for(_check_resolution(resolution)))
    skin = _skin_grid(n_u, n_v)
    _open_lips(skin)
    verts, faces, colors, regions = _skin_and_cavity(skin, n_ring)
    parts = _PartList(verts, faces, colors, regions)
    _add_teeth(parts, skin, teeth_n)
    _add_eyes_and_ears(parts, eye_n, ear_n)
    vertices = np.concatenate(parts.verts) + 0.0  # no negative zeros
    faces_all = np.concatenate(parts.faces).astype(np.int64)
    vcol = np.clip(np.concatenate(parts.colors), 0.0, 1.0).astype(np.float32)
    mesh = Mesh(vertices, faces_all, vcol, name="built-in head")
    lm, y_sto = _head_landmarks(skin, vertices)
    landmarks = Landmarks.from_indices(mesh, lm, source="built-in head")
    regions.update(_lip_regions(vertices, regions["skin"]))
    lip_front_z = float(vertices[lm["upper_lip_outer"], 2])
    jaw_pivot = np.array([0.0, y_sto + 3.5, lip_front_z - 9.5])
    return Head(mesh=mesh, landmarks=landmarks, regions=regions, jaw_pivot=jaw_pivot)


def _check_resolution(resolution) -> int:
    if isinstance(resolution, bool) or not isinstance(resolution, (int, np.integer)):
        raise LipmotionError(f"head resolution must be a whole number of vertices, got {resolution!r}")
    resolution = int(resolution)
    if not MIN_RESOLUTION <= resolution <= MAX_RESOLUTION:
        raise LipmotionError(
            f"head resolution {resolution} is out of range; use {MIN_RESOLUTION} to "
            f"{MAX_RESOLUTION} vertices"
        )
    return resolution


@dataclass
class _SkinGrid:
    """The skin while it is built: ray-cast grid vertices (the two poles first and last of the
    grid, then the lower lip's copies of the slit row) and the indices that name its parts."""

    vertices: np.ndarray  # (V, 3), cm
    n_u: int  # columns (azimuth)
    n_v: int  # rows (elevation), poles included
    cols: np.ndarray  # the columns' azimuths, radians
    mid_col: int  # the front column (x = 0)
    i_c: int  # columns from the front to a mouth corner
    j_s: int  # the lip-line row
    n_grid: int  # grid vertices, before the lower-lip copies
    slit_cols: np.ndarray  # the slit's interior columns, right to left
    upper_ids: np.ndarray  # the upper lip's slit vertices (grid row j_s)
    lower_ids: np.ndarray  # the lower lip's copies of them

    def gidx(self, j, i):
        """The vertex of grid row j (1..n_v-2), column i (0..n_u-1)."""
        return 1 + (j - 1) * self.n_u + i


def _skin_grid(n_u: int, n_v: int) -> _SkinGrid:
    """Ray-cast the skin on a grid denser at the mouth, with the lip-line row duplicated
    between the corners (the lower lip gets new vertices)."""
    half, (k_c,) = _pinned_knots(0.0, np.pi, n_u // 2, _col_density, [_U_CORNER])
    i_c = int(k_c)
    cols = np.concatenate([-half[::-1][:-1], half[:-1]])  # -pi .. pi (exclusive), 0 at n_u//2
    mid_col = n_u // 2
    rows, (j_s,) = _pinned_knots(-np.pi / 2, np.pi / 2, n_v - 1, _row_density, [_A_SLIT])
    rows = rows[::-1]  # top (+pi/2) to bottom
    j_s = n_v - 1 - int(j_s)
    uu, aa = np.meshgrid(cols, rows[1:-1])  # the rings; the first and last rows are the poles
    dirs = _ray_dirs(uu, aa)
    dirs[:, [0, mid_col], 0] = 0.0  # the back (u = -pi) and front (u = 0) columns: exactly x = 0
    dirs = np.concatenate([[[0.0, 1.0, 0.0]], dirs.reshape(-1, 3), [[0.0, -1.0, 0.0]]])
    radius = _raycast(dirs, _skin_sdf)
    skin_v = dirs * radius[:, None]
    n_grid = skin_v.shape[0]
    slit_cols = np.arange(mid_col - i_c + 1, mid_col + i_c)
    upper_ids = 1 + (j_s - 1) * n_u + slit_cols
    lower_ids = n_grid + np.arange(slit_cols.size)
    skin_v = np.concatenate([skin_v, skin_v[upper_ids]])
    return _SkinGrid(skin_v, n_u, n_v, cols, mid_col, i_c, j_s, n_grid, slit_cols, upper_ids,
                     lower_ids)


def _open_lips(skin: _SkinGrid) -> None:
    """Open the lips a little: the gap tapers to zero at the corners, and the rows near the slit
    follow the lip edges a little (fading out within 0.4 cm), so that no row is overtaken however
    close the rows are."""
    skin_v, upper_ids = skin.vertices, skin.upper_ids
    s_frac = skin.cols[skin.slit_cols] / _U_CORNER
    half_gap = 0.5 * _LIP_GAP * np.sqrt(np.clip(1.0 - s_frac**2, 0.0, 1.0))
    y_slit_row = skin_v[upper_ids, 1].copy()
    for j in range(1, skin.n_v - 1):
        ids = upper_ids if j == skin.j_s else skin.gidx(j, skin.slit_cols)
        fade = np.clip(1.0 - np.abs(skin_v[ids, 1] - y_slit_row) / 0.4, 0.0, 1.0)
        if j <= skin.j_s:
            skin_v[ids, 1] += half_gap * fade
        else:
            skin_v[ids, 1] -= half_gap * fade
    skin_v[skin.lower_ids, 1] -= half_gap


def _skin_faces(skin: _SkinGrid) -> np.ndarray:
    """The skin's triangles: rows above the slit use the upper copies, the band below the lower
    copies, and a fan closes each pole."""
    n_u, n_v, j_s = skin.n_u, skin.n_v, skin.j_s
    idx = np.zeros((n_v, n_u), dtype=np.int64)
    for j in range(1, n_v - 1):
        idx[j] = skin.gidx(j, np.arange(n_u))
    faces = [_grid_faces(idx[1 : j_s + 1])]
    lower_band = idx[j_s : n_v - 1].copy()
    lower_band[0, skin.slit_cols] = skin.lower_ids
    faces.append(_grid_faces(lower_band))
    top, bot = idx[1], idx[n_v - 2]
    faces.append(np.stack([np.zeros_like(top), top, np.roll(top, -1)], axis=-1))
    faces.append(np.stack([np.full_like(bot, skin.n_grid - 1), np.roll(bot, -1), bot], axis=-1))
    return np.concatenate(faces)


def _slit_edges(skin: _SkinGrid) -> tuple[np.ndarray, np.ndarray]:
    """The upper and lower lip edges at the slit, right corner to left corner."""
    corner_r = int(skin.gidx(skin.j_s, skin.mid_col - skin.i_c))
    corner_l = int(skin.gidx(skin.j_s, skin.mid_col + skin.i_c))
    return (np.concatenate([[corner_r], skin.upper_ids, [corner_l]]),
            np.concatenate([[corner_r], skin.lower_ids, [corner_l]]))


def _skin_and_cavity(skin: _SkinGrid, n_ring: int):
    """The skin and the mouth cavity sewn to its slit (rings back to the throat), oriented
    consistently and outward: (vertex arrays, face arrays, colour arrays, regions)."""
    skin_v = skin.vertices
    skin_f = _skin_faces(skin)
    slit_upper, slit_lower = _slit_edges(skin)
    cav_v, cav_f, cav_upper, cav_lower, cav_col = _cavity(
        skin_v, slit_upper, slit_lower, n_ring, base=skin_v.shape[0]
    )
    cav_f = _match_orientation(skin_f, cav_f, slit_upper)
    n_skin_f = skin_f.shape[0]
    both = _orient_outward(np.concatenate([skin_v, cav_v]), np.concatenate([skin_f, cav_f]))
    n0 = skin_v.shape[0] + cav_v.shape[0]
    regions: dict[str, np.ndarray] = {
        "skin": np.arange(skin_v.shape[0]),
        "cavity": np.arange(skin_v.shape[0], n0),
        "cavity_upper": cav_upper,
        "cavity_lower": cav_lower,
        "slit_upper": slit_upper,
        "slit_lower": slit_lower,
    }
    return ([skin_v, cav_v], [both[:n_skin_f], both[n_skin_f:]], [_skin_colors(skin_v), cav_col],
            regions)


@dataclass
class _PartList:
    """The head's parts as they are appended: vertex, face and colour arrays, and the regions."""

    verts: list
    faces: list
    colors: list
    regions: dict

    def add(self, part_v, part_f, part_c, name: str) -> None:
        """Append a part; its vertices join region ``name``."""
        n0 = sum(v.shape[0] for v in self.verts)
        self.verts.append(part_v)
        self.faces.append(part_f + n0)
        self.colors.append(part_c)
        ids = np.arange(n0, n0 + part_v.shape[0])
        self.regions[name] = np.concatenate([self.regions.get(name, np.zeros(0, np.int64)), ids])


def _add_teeth(parts: _PartList, skin: _SkinGrid, teeth_n) -> None:
    """Upper and lower teeth behind the slit's middle."""
    mid = skin.i_c - 1
    skin_v = skin.vertices
    for upper in (True, False):
        y_slit = 0.5 * (skin_v[skin.upper_ids[mid], 1] + skin_v[skin.lower_ids[mid], 1])
        z_slit = skin_v[skin.upper_ids[mid], 2]
        tv, tf, tc = _teeth(teeth_n[0], teeth_n[1], upper, y_slit, z_slit)
        parts.add(tv, tf, tc, "teeth_upper" if upper else "teeth_lower")


def _add_eyes_and_ears(parts: _PartList, eye_n, ear_n) -> None:
    """The left eye and ear, then the right ones as their mirror images."""
    flip = np.array([-1.0, 1.0, 1.0])
    eye = _eyeball(eye_n[0], eye_n[1], _EYE_CENTRE)
    ear = _ear(ear_n[0], ear_n[1])
    for side in (1.0, -1.0):
        for (pv, pf, pc), name in ((eye, "eyes"), (ear, "ears")):
            if side < 0:
                pv, pf = pv * flip, pf[:, ::-1].copy()
            parts.add(pv, pf, pc, name)


def _head_landmarks(skin: _SkinGrid, vertices: np.ndarray) -> tuple[dict[str, int], float]:
    """The eight rig landmarks (vertex indices) found on the midline and the slit, and the
    height of the lip line (stomion, cm)."""
    mid_col_ids = np.array([skin.gidx(j, skin.mid_col) for j in range(1, skin.n_v - 1)])
    mid_y = vertices[mid_col_ids, 1]
    # outer lip midpoints: on the red of the lip, at its border with the skin
    hu, hl = _lip_heights(np.zeros(1))
    _, mid_yl, mid_r = _lip_frame(vertices[mid_col_ids])
    near = np.where(mid_r > -1.0, 0.0, np.inf)
    j_uo = int(np.argmin(np.abs(mid_yl - (hu[0] - 0.03)) + near))
    j_lo = int(np.argmin(np.abs(mid_yl + (hl[0] - 0.03)) + near))
    # chin: the most forward-and-down point of the midline below the lips (gnathion)
    mid = skin.i_c - 1
    y_sto = 0.5 * (vertices[skin.upper_ids[mid], 1] + vertices[skin.lower_ids[mid], 1])
    mid_z = vertices[mid_col_ids, 2]
    chin_band = np.where((mid_y < y_sto - 2.5) & (mid_z > 4.0))[0]
    j_chin = int(chin_band[np.argmax(mid_z[chin_band] - mid_y[chin_band])])
    nose_band = np.where((mid_y > -5.0) & (mid_y < 0.0))[0]
    j_nose = int(nose_band[np.argmax(vertices[mid_col_ids[nose_band], 2])])
    corner_r = int(skin.gidx(skin.j_s, skin.mid_col - skin.i_c))
    corner_l = int(skin.gidx(skin.j_s, skin.mid_col + skin.i_c))
    lm = {
        "mouth_corner_right": corner_r,
        "mouth_corner_left": corner_l,
        "upper_lip_outer": int(mid_col_ids[j_uo]),
        "lower_lip_outer": int(mid_col_ids[j_lo]),
        "upper_lip_inner": int(skin.upper_ids[mid]),
        "lower_lip_inner": int(skin.lower_ids[mid]),
        "chin": int(mid_col_ids[j_chin]),
        "nose_tip": int(mid_col_ids[j_nose]),
    }
    return lm, float(y_sto)


def _lip_regions(vertices: np.ndarray, sk: np.ndarray) -> dict[str, np.ndarray]:
    """The vermilion of each lip: skin vertices in front, within the lip's height and 3 cm of
    the midline."""
    s, yl, r = _lip_frame(vertices[sk])
    hu, hl = _lip_heights(s)
    front = r > -1.2
    return {"upper_lip": sk[front & (yl >= 0) & (yl < hu) & (np.abs(s) < 3.0)],
            "lower_lip": sk[front & (yl < 0) & (-yl < hl) & (np.abs(s) < 3.0)]}


def _skin_colors(v):
    """Skin, lips, hair, brows, nostrils and a touch of blush."""
    x, y, z = v[:, 0], v[:, 1], v[:, 2]
    col = np.broadcast_to(_SKIN, v.shape).copy()
    # blush on the cheeks and a warmer nose
    blush = np.exp(-(((np.abs(x) - 4.0) / 1.6) ** 2 + ((y + 2.8) / 1.6) ** 2 + ((z - 8.0) / 2.5) ** 2))
    nose = np.exp(-((x / 1.0) ** 2 + ((y + 2.8) / 1.2) ** 2)) * (z > 10.5)
    warm = 0.10 * blush + 0.05 * nose
    col = col * (1.0 - warm[:, None]) + np.array([0.62, 0.22, 0.18]) * warm[:, None]
    # lips (vermilion), with a soft border
    s, yl, r = _lip_frame(v)
    hu, hl = _lip_heights(s)
    sc = _U_CORNER * _arch(_U_CORNER)
    inside = np.where(yl >= 0, hu - yl, hl + yl)
    lip = _smoothstep(-0.14, 0.14, inside) * (r > -1.5) * (np.abs(s) < sc)
    col = col * (1.0 - lip[:, None]) + _LIP * lip[:, None]
    # nostrils: dark openings on the underside of the nose
    nrm = _sdf_normals(v)
    nos = np.exp(-(((np.abs(x) - 0.58) / 0.30) ** 2 + ((y + 3.9) / 0.35) ** 2 + ((z - 11.1) / 0.45) ** 2))
    nos = nos * _smoothstep(-0.3, -0.75, nrm[:, 1])
    col = col * (1.0 - 0.85 * nos[:, None])
    # eyebrows: an arc above each eye
    ax = np.abs(x)
    brow_y = 1.80 + 0.40 * (1.0 - ((ax - 3.2) / 2.1) ** 2)
    tb = np.clip((ax - 1.05) / 3.6, 0.0, 1.0)
    thick = 0.30 * (1.0 - 0.55 * tb)
    ends = _smoothstep(1.0, 1.5, ax) * _smoothstep(4.9, 4.2, ax)
    brow = _smoothstep(0.2, -0.15, np.abs(y - brow_y) - thick) * ends * (z > 6.5)
    col = col * (1.0 - 0.6 * brow[:, None]) + _BROW * 0.6 * brow[:, None]
    # hair: above a hairline that falls from the forehead to the nape
    u = np.arctan2(x, z)
    au = np.abs(u)
    knots_u = np.array([0.0, 0.45, 0.85, 1.2, 1.45, 1.75, 2.2, np.pi])
    knots_y = np.array([7.2, 6.6, 4.6, 2.6, 2.0, 1.0, -4.0, -6.5])
    hairline = np.interp(au, knots_u, knots_y)
    hairline = hairline + 0.5 * np.cos(4.0 * u) * (au < 0.6) * 0.3
    hair = _smoothstep(-0.5, 0.5, y - hairline)
    col = col * (1.0 - hair[:, None]) + _HAIR * hair[:, None]
    return col


def _sdf_normals(v, eps=1e-3):
    """Unit outward normals of the skin's distance field at points v."""
    g = np.zeros_like(v)
    for k in range(3):
        dv = np.zeros(3)
        dv[k] = eps
        g[:, k] = _skin_sdf(v + dv) - _skin_sdf(v - dv)
    return g / np.maximum(np.linalg.norm(g, axis=1, keepdims=True), 1e-12)


def _smoothstep(e0, e1, x):
    t = np.clip((x - e0) / (e1 - e0), 0.0, 1.0)
    return t * t * (3.0 - 2.0 * t)


def _cavity(skin_v, slit_upper, slit_lower, n_ring, base):
    """Rings from the lip edges back into a closed pouch.

    Ring 0 is the slit itself (skin vertices); rings 1..n_ring are new. Each ring
    is the loop [corner R, upper (R to L), corner L, lower (L to R)].
    """
    up = skin_v[slit_upper]  # (m, 3) from the right corner to the left corner
    lo = skin_v[slit_lower]
    m = up.shape[0]
    xs = up[:, 0]
    xc = 0.5 * (abs(xs[0]) + abs(xs[-1]))
    sfr = xs / xc  # -1 .. 1
    lens = np.sqrt(np.clip(1.0 - sfr**2, 0.0, 1.0))
    z_mid = 0.5 * (up[:, 2] + lo[:, 2])
    y_mid = 0.5 * (up[:, 1] + lo[:, 1])
    # profile of the pouch along its depth t in (0, 1]: depth behind the slit,
    # half-heights above (upper) and below (lower), width scale, straightening of the arch
    depth = 5.8 * (np.arange(1, n_ring + 1) / n_ring) ** 1.6
    d_t = [0.0, 0.2, 0.45, 0.8, 1.2, 1.8, 2.6, 3.6, 4.6, 5.3, 5.8]
    # the inner lips touch just behind the slit (nothing shows through it at rest), then
    # the pouch opens up over the teeth
    h_up = np.interp(depth, d_t, [0.04, 0.012, 0.30, 0.75, 1.2, 1.5, 1.65, 1.6, 1.3, 0.85, 0.35])
    h_lo = np.interp(depth, d_t, [0.04, 0.012, 0.32, 0.8, 1.3, 1.55, 1.55, 1.45, 1.25, 0.85, 0.35])
    if depth[0] < 0.35:  # the first ring is where the inner lips meet
        h_up[0] = h_lo[0] = 0.003
    width = np.interp(depth, d_t, [1.0, 1.0, 1.02, 1.05, 1.08, 1.1, 1.08, 1.0, 0.85, 0.6, 0.3])
    straight = np.interp(depth, [0.0, 0.5, 1.5, 3.0, 4.0], [0.0, 0.05, 0.3, 0.7, 1.0])
    tongue = np.interp(depth, [0.0, 1.2, 2.0, 3.0, 4.5, 5.8], [0.0, 0.0, 0.35, 0.6, 0.5, 0.0])
    verts = []
    for k in range(n_ring):
        zk = (1.0 - straight[k]) * z_mid + straight[k] * z_mid.max() - depth[k]
        xk = xs * width[k]
        yu = y_mid + h_up[k] * lens
        # the tongue fills the floor a little
        yl = y_mid - h_lo[k] * lens + tongue[k] * 0.9 * lens**2
        upper = np.stack([xk, yu, zk], axis=-1)
        lower = np.stack([xk, yl, zk], axis=-1)
        verts.append(np.concatenate([upper, lower[1:-1][::-1]]))
    ring_len = 2 * m - 2
    verts = np.concatenate(verts)
    centre = verts[-ring_len:].mean(axis=0) - np.array([0.0, 0.0, 0.25])
    verts = np.concatenate([verts, [centre]])
    # index rings: ring 0 = slit loop (global skin ids), rings >= 1 local
    loop0 = np.concatenate([slit_upper, slit_lower[1:-1][::-1]])
    rings = [loop0] + [base + k * ring_len + np.arange(ring_len) for k in range(n_ring)]
    rows = np.stack(rings)
    faces = _grid_faces(rows)
    last = rows[-1]
    c_id = base + n_ring * ring_len
    faces = np.concatenate([faces, np.stack([np.full_like(last, c_id), np.roll(last, -1), last], -1)])
    # which new vertices belong to the upper / lower half
    ring_pos = np.arange(ring_len)
    is_up = ring_pos < m
    is_up_all = np.concatenate([np.tile(is_up, n_ring), [True]])
    ids = base + np.arange(verts.shape[0])
    on_lip_line = np.concatenate([np.tile((ring_pos == 0) | (ring_pos == m - 1), n_ring), [True]])
    cav_upper = ids[is_up_all]
    cav_lower = ids[~is_up_all | on_lip_line]
    # colours: wet lip red at the inner lips, then dark, tongue on the floor
    depth_all = np.concatenate([np.repeat(depth, ring_len), [depth[-1] + 0.3]])
    f = _smoothstep(0.15, 1.3, depth_all)
    col = _LIP[None, :] * 0.85 * (1.0 - f[:, None]) + _CAVITY[None, :] * f[:, None]
    tongue_w = np.concatenate([np.tile(~is_up, n_ring), [False]]) * _smoothstep(1.2, 2.2, depth_all)
    tongue_w = tongue_w * (1.0 - _smoothstep(4.2, 5.6, depth_all))
    col = col * (1.0 - tongue_w[:, None]) + _TONGUE * tongue_w[:, None]
    return verts, faces, cav_upper, cav_lower, col


def _match_orientation(skin_f, cav_f, slit_upper):
    """Flip the cavity's faces so shared slit edges run opposite to the skin's."""
    a, b = int(slit_upper[0]), int(slit_upper[1])

    def has_edge(f, p, q):
        e = np.stack([f, np.roll(f, -1, axis=1)], axis=-1).reshape(-1, 2)
        return bool(np.any((e[:, 0] == p) & (e[:, 1] == q)))

    skin_dir = has_edge(skin_f, a, b)
    cav_dir = has_edge(cav_f, a, b)
    if skin_dir == cav_dir:
        cav_f = cav_f[:, ::-1].copy()
    return cav_f


def landmarks_path_for(mesh_path: str | os.PathLike) -> Path:
    """Where the landmarks of a mesh file go: ``head.obj`` -> ``head.landmarks.json``."""
    p = Path(mesh_path)
    return p.with_name(p.stem + ".landmarks.json")


def write_head(path: str | os.PathLike, resolution: int = 5000) -> tuple[Path, Path, Mesh]:
    """Build the head and write it (.obj, .ply, .glb, .stl) with its landmark file beside it.

    Both files are written atomically; vertex colours are kept where the format
    has them (OBJ, PLY, GLB store sRGB bytes). The vertex order is the one of
    :func:`build_head`, so the landmark indices are valid for the written file; for
    STL, which keeps no vertex order, the landmarks are written as 3-D points.

    Returns
    -------
    (Path, Path, Mesh)
        The mesh file, the landmark file and the mesh written.
    """

    p = Path(path)
    if p.is_dir():
        raise LipmotionError(f"{p}: is a folder; give a file name such as {p / 'head.obj'}")
    if p.suffix.lower() not in MESH_WRITE_SUFFIXES:
        raise LipmotionError(
            f"{p}: cannot write mesh format {p.suffix or '(no suffix)'!r}; "
            f"use one of {', '.join(MESH_WRITE_SUFFIXES)}"
        )
    head = build_head(resolution)
    lm_path = landmarks_path_for(p)
    save_mesh(head.mesh, p)
    # STL keeps no vertex order (its reader merges corner copies): landmarks as points
    save_landmarks(head.landmarks, lm_path, as_points=p.suffix.lower() == ".stl")
    return p, lm_path, head.mesh
