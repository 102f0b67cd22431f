"""The jaw: rotation about the axis through the two jaw joints, and its weight field.

PAPER.md ("Jaw"): P is the jaw pivot (the temporomandibular joints), C a lip
point at rest; rotating the jaw by theta moves the lower lip by

    tau = Dis(P, C) * tan(theta)

Here Dis(P, C) is the distance from C to the jaw axis (the line through both
joints; P is its point in the face's mid-plane) and tau is measured in the plane
of rotation along the tangent at C: it is the distance from C, along the line
through C perpendicular to PC, to the rotated radius P -> C'. A point that
follows the jaw fully (weight 1) rotates rigidly, so its tau is exactly
``Dis(P, C) * tan(theta)`` (:func:`tangent_travel` measures it on a deformed
mesh, :func:`lip_travel` gives the paper's value). The chord |C' - C| =
2 Dis sin(theta/2) agrees with tau within 1 % up to about 8 degrees.

How much a vertex follows the jaw is a smooth weight field w in [0, 1]
(:meth:`Jaw.weights`): the chin and the lower lip follow fully, the upper lip
and the upper face stay, the cheeks blend. A vertex with weight w moves by
``w * (R(theta) (p - P) + P - p)`` (linear blend of the rigid rotation), which
is exact for w = 1 and w = 0 and, being ``sin(theta) * a + (1 - cos(theta)) * b``
per vertex, lets the rig deform many frames with one matrix product.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import derived
from .muscles import smoothstep


def _unit(v) -> np.ndarray:
    v = np.asarray(v, dtype=np.float64)
    return v / np.linalg.norm(v)


@dataclass(frozen=True)
class LipSplit:
    """Which side of the mouth slit a vertex belongs to: a smooth field in [0, 1].

    ``lower = 1`` below the lip line (the lower lip, the chin), ``0`` above (the
    upper lip, the upper face), blending smoothly in a band around the lip line,
    so the mouth corners and the cheeks beside them are in between.

    Lips that touch at rest lie within a hair of the lip line on both sides, so
    a function of height alone cannot tell them apart; the mesh can, because
    the lips are separate surfaces: along the surface, a point of the upper lip
    is near the upper lip's inner midpoint and far from the lower lip's (the way
    round goes through a mouth corner). The rig measures this as ``side`` in
    [-1, 1] (:func:`slit_side`: +1 upper lip, -1 lower lip, 0 at the corners and
    far away) and the height is shifted by it near the slit:

        h      = (p - origin) . up                        height above the lip line
        h_eff  = h + slit_offset * side * g(x) * g(h)
        lower  = smoothstep((band - h_eff) / (2 * band))

    with ``g(x) = 1 - smoothstep((|x| - slit_half_width) / slit_fade)`` (x toward
    the subject's left, from the origin) and ``g(h) = 1 - smoothstep(|h| /
    slit_height)``, so the shift acts only along the slit, not beyond the
    corners or away from the mouth.

    Attributes
    ----------
    origin : ndarray (3,)
        A point on the lip line in the mid-plane: the stomion (midpoint of the
        inner lip midpoints).
    left, up : ndarray (3,)
        The face frame's subject-left and up unit vectors.
    band : float
        Half-width of the transition around the lip line, mesh units.
    slit_offset : float
        Height shift at the slit, mesh units (> band separates the lips fully).
    slit_half_width, slit_fade : float
        The shift acts fully for ``|x| <= slit_half_width`` and fades out over
        ``slit_fade`` beyond (mesh units).
    slit_height : float
        The shift fades out with height above or below the lip line over this
        distance (mesh units).
    slit_scale : float
        Surface distance over which ``side`` saturates (mesh units; see
        :func:`slit_side`).
    """

    origin: np.ndarray
    left: np.ndarray
    up: np.ndarray
    band: float
    slit_offset: float
    slit_half_width: float
    slit_fade: float
    slit_height: float
    slit_scale: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "origin", np.asarray(self.origin, dtype=np.float64))
        object.__setattr__(self, "left", _unit(self.left))
        object.__setattr__(self, "up", _unit(self.up))
        for attr in ("band", "slit_offset", "slit_half_width", "slit_fade", "slit_height",
                     "slit_scale"):
            object.__setattr__(self, attr, float(getattr(self, attr)))

    def lower_weight(self, points: np.ndarray, side: np.ndarray | None = None) -> np.ndarray:
        """The field at rest points, shape (N,): 1 = lower side, 0 = upper side.

        Parameters
        ----------
        points : ndarray (N, 3)
            Rest positions.
        side : ndarray (N,), optional
            The slit side of each point (:func:`slit_side`); without it, height
            alone decides.
        """
        q = np.asarray(points, dtype=np.float64) - self.origin
        h = q @ self.up
        if side is not None and self.slit_offset > 0:
            x = np.abs(q @ self.left)
            gx = 1.0 - smoothstep((x - self.slit_half_width) / max(self.slit_fade, 1e-12))
            gh = 1.0 - smoothstep(np.abs(h) / max(self.slit_height, 1e-12))
            h = h + self.slit_offset * np.asarray(side, dtype=np.float64) * gx * gh
        return smoothstep((self.band - h) / (2.0 * self.band))


def slit_side(
    vertices: np.ndarray, faces: np.ndarray, upper: int, lower: int, scale: float,
    reach: float,
) -> np.ndarray:
    """Which lip each vertex is on, measured along the surface, shape (V,), in [-1, 1].

    ``side = clip((d_lower - d_upper) / scale, -1, 1)`` with ``d_upper``,
    ``d_lower`` the shortest distances along mesh edges to the inner midpoints
    of the upper and lower lip. +1 on the upper lip, -1 on the lower lip, 0
    where both are equally far (the mouth corners); 0 where neither is within
    ``reach`` (mesh units), +-1 where only one is.

    Parameters
    ----------
    vertices : ndarray (V, 3)
    faces : ndarray (F, 3)
    upper, lower : int
        Vertex indices of the upper and lower inner lip midpoints.
    scale : float
        Distance difference at which the side saturates, mesh units.
    reach : float
        Search radius along the surface, mesh units.
    """
    inputs = (vertices, faces, int(upper), int(lower), float(scale), float(reach))
    return derived.cached("slit_side", inputs,
                          lambda: _slit_side(vertices, faces, upper, lower, scale, reach))


def _slit_side(vertices, faces, upper, lower, scale, reach) -> np.ndarray:
    import scipy.sparse as sp
    from scipy.sparse.csgraph import dijkstra

    e = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
    lengths = np.linalg.norm(vertices[e[:, 0]] - vertices[e[:, 1]], axis=1)
    n = vertices.shape[0]
    graph = sp.coo_matrix((lengths, (e[:, 0], e[:, 1])), shape=(n, n)).tocsr()
    graph = graph.maximum(graph.T)
    d = dijkstra(graph, indices=[upper, lower], limit=reach)
    du, dl = d[0], d[1]
    fu, fl = np.isfinite(du), np.isfinite(dl)
    side = np.zeros(n)
    both = fu & fl
    side[both] = np.clip((dl[both] - du[both]) / scale, -1.0, 1.0)
    side[fu & ~fl] = 1.0
    side[fl & ~fu] = -1.0
    return side


@dataclass(frozen=True)
class Jaw:
    """Jaw rotation about the axis through the two jaw joints.

    Attributes
    ----------
    pivot : ndarray (3,)
        P: the point of the jaw axis in the face's mid-plane (midway between
        the joints), mesh units.
    axis : ndarray (3,)
        Unit direction of the axis; a positive angle opens the mouth (the chin
        goes down). For a face with up u and forward f this is ``u x f``.
    origin : ndarray (3,)
        The stomion (the front of the mouth in the mid-plane), mesh units.
    forward : ndarray (3,)
        The face's forward unit vector.
    back_start, back_end : float
        The jaw region ends behind the mouth: the weight fades from full at
        ``back_start`` to 0 at ``back_end`` behind the stomion (mesh units),
        around the jaw joints, so the back of the head stays.
    reach_start, reach_end : float
        The weight fades with the distance from the axis from full at
        ``reach_start`` to 0 at ``reach_end`` (mesh units), just beyond the
        chin, so the neck under the chin blends and the throat stays.
    lateral_start, lateral_fade, lateral_floor : float
        Sideways from the mid-plane the soft tissue follows the mandible less
        (the cheeks stretch over it): the weight is full up to
        ``lateral_start`` and falls smoothly over ``lateral_fade`` (mesh units)
        to the share ``lateral_floor`` (1 = no lateral fall-off).
    upper_share : float
        Share of the jaw's motion the tissue above the lip line takes (the
        cheeks and the upper lip are pulled a little, 0 = none), fading to 0 at
        ``upper_height`` above the lip line (mesh units; the nose stays).
    chin_below, chin_behind : float
        Where the chin (the landmark) lies below and behind ``origin``, mesh units.
    stretch : float
        The soft tissue of the chin and under it stretches downward as the jaw opens,
        instead of only swinging back with the bone (:meth:`basis`): it adds ``stretch``
        times the chin's downward travel, fading in from ``stretch_top`` to
        ``stretch_bottom`` below the chin (mesh units; negative: above it) and out toward
        the throat, from ``throat_start`` to ``throat_end`` (the depth behind plus the
        height below the chin, mesh units). 0 = rotation only (rig files before it).
    """

    pivot: np.ndarray
    axis: np.ndarray
    origin: np.ndarray
    forward: np.ndarray
    back_start: float
    back_end: float
    reach_start: float
    reach_end: float
    lateral_start: float = 0.0
    lateral_fade: float = 1.0
    lateral_floor: float = 1.0
    upper_share: float = 0.0
    upper_height: float = 1.0
    chin_below: float = 0.0
    chin_behind: float = 0.0
    stretch: float = 0.0
    stretch_top: float = 0.0
    stretch_bottom: float = 1.0
    throat_start: float = 0.0
    throat_end: float = 1.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "pivot", np.asarray(self.pivot, dtype=np.float64))
        object.__setattr__(self, "origin", np.asarray(self.origin, dtype=np.float64))
        object.__setattr__(self, "axis", _unit(self.axis))
        object.__setattr__(self, "forward", _unit(self.forward))
        for attr in ("back_start", "back_end", "reach_start", "reach_end", "lateral_start",
                     "lateral_fade", "lateral_floor", "upper_share", "upper_height", "chin_below",
                     "chin_behind", "stretch", "stretch_top", "stretch_bottom", "throat_start",
                     "throat_end"):
            object.__setattr__(self, attr, float(getattr(self, attr)))

    @property
    def up(self) -> np.ndarray:
        """The face's up direction in the plane of rotation (``forward x axis``)."""
        return np.cross(self.forward, self.axis)

    def distance_to_axis(self, points: np.ndarray) -> np.ndarray:
        """Dis(P, C): distance of each point from the jaw axis, shape (N,)."""
        q = np.asarray(points, dtype=np.float64).reshape(-1, 3) - self.pivot
        return np.linalg.norm(q - (q @ self.axis)[:, None] * self.axis, axis=1)

    def weights(self, points: np.ndarray, lower: np.ndarray) -> np.ndarray:
        """How much each rest point follows the jaw, shape (N,), in [0, 1].

        ``w = lower * fade(distance behind the mouth) * fade(distance from the axis)``

        Parameters
        ----------
        points : ndarray (N, 3)
            Rest positions.
        lower : ndarray (N,)
            The lip-side field (:meth:`LipSplit.lower_weight`): the jaw moves
            what is below the lip line.
        """
        p = np.asarray(points, dtype=np.float64)
        behind = (self.origin - p) @ self.forward
        back = 1.0 - smoothstep((behind - self.back_start) / max(self.back_end - self.back_start, 1e-12))
        r = self.distance_to_axis(p)
        reach = 1.0 - smoothstep((r - self.reach_start) / max(self.reach_end - self.reach_start, 1e-12))
        x = np.abs((p - self.origin) @ self.axis)  # sideways from the mid-plane
        side = 1.0 - smoothstep((x - self.lateral_start) / max(self.lateral_fade, 1e-12))
        lateral = self.lateral_floor + (1.0 - self.lateral_floor) * side
        lower = np.asarray(lower)
        # the upper share fades above the upper lip: the nose and what is above stay
        height = (p - self.origin) @ self.up
        upper = self.upper_share * (1.0 - smoothstep(height / max(self.upper_height, 1e-12)))
        return (lower + (1.0 - lower) * upper) * back * reach * lateral

    def part_weight(self, points: np.ndarray, lower: np.ndarray) -> float:
        """Whether a separate rigid part (a set of teeth) rides the jaw: 1 or 0.

        It does when on average it lies below the lip line within the jaw's reach.
        """
        p = np.asarray(points, dtype=np.float64)
        r = self.distance_to_axis(p)
        reach = 1.0 - smoothstep((r - self.reach_start) / max(self.reach_end - self.reach_start, 1e-12))
        return float(np.round(np.mean(np.asarray(lower) * reach)))

    def rotation(self, angle_deg: float) -> np.ndarray:
        """The 3x3 rotation by ``angle_deg`` degrees about the axis (Rodrigues)."""
        t = np.radians(angle_deg)
        a = self.axis
        k = np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])
        return np.eye(3) + np.sin(t) * k + (1.0 - np.cos(t)) * (k @ k)

    def stretch_weights(self, points: np.ndarray) -> np.ndarray:
        """How much of the chin's downward travel each point adds (the stretch), shape (N,)."""
        p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        if self.stretch == 0.0:
            return np.zeros(p.shape[0])
        below = (self.origin - p) @ self.up - self.chin_below
        behind = (self.origin - p) @ self.forward - self.chin_behind
        fade_in = smoothstep((below - self.stretch_top) / max(self.stretch_bottom - self.stretch_top, 1e-12))
        throat = 1.0 - smoothstep((behind + below - self.throat_start)
                                  / max(self.throat_end - self.throat_start, 1e-12))
        return self.stretch * fade_in * throat

    def basis(self, points: np.ndarray, weights: np.ndarray,
              soft: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """The two displacement fields of the jaw, each (N, 3).

        With ``q = p - P`` and ``a`` the axis, the rotation moves p by
        ``sin(theta) (a x q) + (1 - cos(theta)) (a x (a x q))``; a vertex of
        weight w moves by w times that. The soft tissue (``soft``, a mask; None: every
        point) also stretches down by :meth:`stretch_weights` times the chin's downward
        travel, which has the same two terms. Returns the fields of ``sin(theta)`` and of
        ``1 - cos(theta)``.
        """
        p = np.asarray(points, dtype=np.float64)
        aq = np.cross(self.axis, p - self.pivot)
        aaq = np.cross(self.axis, aq)
        w = np.asarray(weights, dtype=np.float64)[:, None]
        a, b = w * aq, w * aaq
        if self.stretch != 0.0:
            up = self.up
            chin = self.origin - self.chin_below * up - self.chin_behind * self.forward
            ca = np.cross(self.axis, chin - self.pivot)
            cb = np.cross(self.axis, ca)
            s = self.stretch_weights(p)
            if soft is not None:
                s = np.where(soft, s, 0.0)
            a = a + (s * (ca @ up))[:, None] * up
            b = b + (s * (cb @ up))[:, None] * up
        return a, b

    def displacement(self, points: np.ndarray, weights: np.ndarray, angle_deg: float,
                     soft: np.ndarray | None = None) -> np.ndarray:
        """Displacement of rest points for one jaw angle (degrees), shape (N, 3); ``soft`` as
        for :meth:`basis`."""
        a, b = self.basis(points, weights, soft)
        t = np.radians(angle_deg)
        return np.sin(t) * a + (1.0 - np.cos(t)) * b


def lip_travel(jaw: Jaw, point: np.ndarray, angle_deg: float) -> float:
    """The paper's tau = Dis(P, C) * tan(theta) for a rest point C, mesh units."""
    return float(jaw.distance_to_axis(point)[0] * np.tan(np.radians(angle_deg)))


def tangent_travel(jaw: Jaw, rest: np.ndarray, moved: np.ndarray) -> float:
    """tau as measured: how far C moved along its tangent, mesh units.

    The distance from the rest point C, along the line through C perpendicular
    to PC in the plane of rotation, to where the ray from the axis through the
    moved point C' crosses that line (see the module docstring).
    """
    a = jaw.axis
    c = np.asarray(rest, dtype=np.float64) - jaw.pivot
    m = np.asarray(moved, dtype=np.float64) - jaw.pivot
    c = c - (c @ a) * a
    m = m - (m @ a) * a
    r = np.linalg.norm(c)
    radial = c / r
    along = m @ radial  # r' cos(phi)
    across = np.linalg.norm(m - along * radial)  # r' sin(phi)
    return float(r * across / along)
