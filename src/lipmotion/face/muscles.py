"""The paper's muscles: Waters' linear muscle and the orbicularis oris sphincter.

Both follow ``shared/PAPER.md`` ("Linear (vector) muscle, after Waters 1987" and
"Sphincter muscle (orbicularis oris)") line by line; the comments in the code
quote the formulas. Every displacement is computed from the rest positions, so
it is linear in the contraction: the rig evaluates each muscle once per mesh
and stores the field (see :mod:`lipmotion.face.rig`).

Two things the paper leaves open are fixed here and documented on each class:

- the paper's ``k`` is a length (mesh units): a contraction ``m`` in [0, 1]
  gives ``k = m * strength`` with ``strength`` fitted to the face size;
- a zone is a 3-D region, so without a limit in depth a muscle on the upper lip
  would also pull whatever lies behind it (teeth, the inside of the mouth, the
  back of the head). Each muscle therefore fades out smoothly with depth behind
  the skin it lies in (``depth_start`` .. ``depth_end``; infinite = no limit,
  the plain formulas).

All functions are vectorised over points ``[N, 3]`` (numpy, float64).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: Which side of the mouth slit a linear muscle acts on.
MUSCLE_SIDES: tuple[str, ...] = ("both", "upper", "lower")


def smoothstep(t: np.ndarray) -> np.ndarray:
    """``3t^2 - 2t^3`` on ``t`` clipped to [0, 1]: 0 -> 0, 1 -> 1, flat at both ends."""
    t = np.clip(t, 0.0, 1.0)
    return t * t * (3.0 - 2.0 * t)


def depth_fade(depth: np.ndarray, start: float, end: float) -> np.ndarray:
    """1 up to ``start``, smoothly 0 at ``end`` and beyond (``start`` = inf: always 1)."""
    if not np.isfinite(start):
        return np.ones_like(depth)
    return 1.0 - smoothstep((depth - start) / max(end - start, 1e-12))


def _unit(v) -> np.ndarray:
    v = np.asarray(v, dtype=np.float64)
    return v / np.linalg.norm(v)


@dataclass(frozen=True)
class LinearMuscle:
    """A linear (vector) muscle after Waters 1987, as PAPER.md gives it.

    Attributes
    ----------
    name : str
        The muscle's name in :data:`lipmotion.controls.MUSCLE_NAMES`.
    attachment : ndarray (3,)
        v1, on the bone: fixed; the skin is pulled toward it. Mesh units.
    insertion : ndarray (3,)
        v2, in the skin. The zone is the sector around ``v2 - v1``.
    zone_angle : float
        Omega, degrees: the half-angle of the sector at v1 (0 < Omega < 180).
    start_radius, end_radius : float
        R_s and R_f, mesh units, ``0 < R_s < R_f``: the radial falloff rises
        from 0 at v1 to 1 at ``D = R_s`` and falls to 0 at ``D = R_f``.
    strength : float
        The paper's k at full contraction (contraction 1), mesh units: the
        largest displacement the muscle can cause.
    side : str
        ``"both"``, ``"upper"`` or ``"lower"``: the side of the mouth slit the
        muscle acts on (levator labii superioris lifts only the upper lip,
        depressor labii inferioris pulls only the lower lip). Applied through
        the ``lower`` argument of :meth:`displacement`.
    outward : ndarray (3,)
        Direction out of the face (usually the face's forward), for the depth
        limit.
    depth_start, depth_end : float
        The zone fades from 1 at ``depth_start`` to 0 at ``depth_end`` behind
        the muscle's line (mesh units; depth measured along ``outward`` made
        orthogonal to the muscle). ``inf`` disables the limit.
    """

    name: str
    attachment: np.ndarray
    insertion: np.ndarray
    zone_angle: float
    start_radius: float
    end_radius: float
    strength: float = 1.0
    side: str = "both"
    outward: np.ndarray = None  # type: ignore[assignment]
    depth_start: float = float("inf")
    depth_end: float = float("inf")

    def __post_init__(self) -> None:
        object.__setattr__(self, "attachment", np.asarray(self.attachment, dtype=np.float64))
        object.__setattr__(self, "insertion", np.asarray(self.insertion, dtype=np.float64))
        out = np.array([0.0, 0.0, 1.0]) if self.outward is None else self.outward
        object.__setattr__(self, "outward", _unit(out))
        for attr in ("zone_angle", "start_radius", "end_radius", "strength",
                     "depth_start", "depth_end"):
            object.__setattr__(self, attr, float(getattr(self, attr)))
        if self.side not in MUSCLE_SIDES:
            raise ValueError(f"side must be one of {MUSCLE_SIDES}, got {self.side!r}")

    @property
    def length(self) -> float:
        """|v2 - v1|, mesh units."""
        return float(np.linalg.norm(self.insertion - self.attachment))

    def falloff(self, points: np.ndarray) -> np.ndarray:
        """``A * R`` (times the depth fade) per point, shape (N,), in [0, 1]."""
        p = np.asarray(points, dtype=np.float64)
        v1, v2 = self.attachment, self.insertion
        omega = np.radians(self.zone_angle)
        r_s, r_f = self.start_radius, self.end_radius
        # D = |p - v1|
        rel = p - v1
        dist = np.linalg.norm(rel, axis=1)
        safe = np.where(dist > 0, dist, 1.0)
        # theta = angle between (v2 - v1) and (p - v1)
        axis = _unit(v2 - v1)
        theta = np.arccos(np.clip(rel @ axis / safe, -1.0, 1.0))
        # A = cos(theta / Omega * pi/2), 0 at the edge of the sector (and outside)
        a = np.where(theta < omega, np.cos(np.minimum(theta / omega, 1.0) * np.pi / 2), 0.0)
        # R = cos((1 - D/R_s) * pi/2)            for D <= R_s
        # R = cos((D - R_s)/(R_f - R_s) * pi/2)  for R_s < D <= R_f
        inner = np.cos((1.0 - dist / r_s) * np.pi / 2)
        outer = np.cos(np.clip((dist - r_s) / (r_f - r_s), 0.0, 1.0) * np.pi / 2)
        r = np.where(dist <= r_s, inner, np.where(dist <= r_f, outer, 0.0))
        # depth behind the muscle's line, along `outward` made orthogonal to the muscle
        out = self.outward - (self.outward @ axis) * axis
        norm = np.linalg.norm(out)
        if norm > 1e-9 and np.isfinite(self.depth_start):
            depth = -(rel @ (out / norm))
            fade = depth_fade(depth, self.depth_start, self.depth_end)
        else:
            fade = 1.0
        return np.where(dist > 0, a * r * fade, 0.0)

    def displacement(
        self, points: np.ndarray, contraction: float = 1.0, lower: np.ndarray | None = None
    ) -> np.ndarray:
        """Displacement of rest points at a contraction, shape (N, 3), mesh units.

        ``p' = p + k * A * R * (v1 - p) / D`` with ``k = contraction * strength``.

        Parameters
        ----------
        points : ndarray (N, 3)
            Rest positions.
        contraction : float
            m in [0, 1] (0 = rest, 1 = full); the result is linear in it.
        lower : ndarray (N,), optional
            Lip-side weight per point (1 = below the mouth slit, 0 = above; see
            :class:`lipmotion.face.jaw.LipSplit`); when given, an ``"upper"``
            muscle is multiplied by ``1 - lower`` and a ``"lower"`` one by ``lower``.
        """
        p = np.asarray(points, dtype=np.float64)
        k = contraction * self.strength
        to_v1 = self.attachment - p
        dist = np.linalg.norm(to_v1, axis=1)
        weight = self.falloff(p) / np.where(dist > 0, dist, 1.0)
        if lower is not None and self.side != "both":
            lower = np.asarray(lower, dtype=np.float64)
            weight = weight * (lower if self.side == "lower" else 1.0 - lower)
        return (k * weight)[:, None] * to_v1


@dataclass(frozen=True)
class Sphincter:
    """The orbicularis oris: an elliptic sphincter around the mouth (PAPER.md).

    Attributes
    ----------
    centre : ndarray (3,)
        c, the centre of the ellipse (the middle of the mouth). Mesh units.
    axis_x, axis_y : ndarray (3,)
        Unit vectors of the ellipse's plane (the face plane): horizontal
        (toward the subject's left) and vertical (up).
    forward : ndarray (3,)
        Unit vector out of the face: the direction of protrusion.
    semi_x, semi_y : float
        l_x and l_y, the semi-axes (mesh units).
    strength : float
        k at full contraction, mesh units: the pull toward the centre for
        ``R = 1``.
    protrusion : float
        Forward push per unit of pull: the forward displacement is
        ``protrusion * k * R`` (dimensionless).
    core_radius : float
        Inside this distance from the centre (in the ellipse's plane) the pull
        fades smoothly to 0, so nothing moves at the centre and no vertex is
        pulled across it (mesh units).
    curvature : float
        The face curves back from the centre: the depth limit is measured from
        the surface ``forward = -curvature * x^2`` through the centre (1/mesh
        units; 0 = a flat face plane).
    depth_start, depth_end : float
        The zone fades from 1 at ``depth_start`` to 0 at ``depth_end`` behind
        that surface (mesh units; ``inf`` = no limit).
    push : float
        Lip protrusion at full contraction, mesh units (an extension of the
        paper, docs/face-model.md): every point inside the normalised elliptic
        radius ``push_inner`` moves forward by ``push * m``, fading smoothly to 0
        at ``push_outer`` (the lips move forward as a whole, as in a pucker,
        rather than as a cone peaking at the centre). 0 = off.
    push_inner, push_outer : float
        Where that forward push starts and ends fading, in units of the
        ellipse's radius (``sqrt((p_x / l_x)^2 + (p_y / l_y)^2)``).
    roll : float
        The lip roll of a funnel, mesh units at full contraction: the lip edges
        along the slit turn outward (the upper lip up, the lower lip down) by
        ``roll * m``, fading out over ``roll_height`` from the slit and beyond
        the middle 0.6 of the mouth. Needs each point's lip side (``side``).
    roll_height : float
        Height over which the roll fades from the slit, mesh units.
    upper_push : float
        The upper lip's share of the push (1 = the lower lip's; needs ``side``): the lower
        lip, on the mobile jaw, goes further forward in a pucker or a funnel.
    name : str
        ``"orbicularis_oris"``.
    """

    centre: np.ndarray
    axis_x: np.ndarray
    axis_y: np.ndarray
    forward: np.ndarray
    semi_x: float
    semi_y: float
    strength: float = 1.0
    protrusion: float = 0.0
    core_radius: float = 0.0
    curvature: float = 0.0
    depth_start: float = float("inf")
    depth_end: float = float("inf")
    push: float = 0.0
    push_inner: float = 0.1
    push_outer: float = 1.45
    roll: float = 0.0
    roll_height: float = 1.0
    upper_push: float = 1.0
    name: str = "orbicularis_oris"

    def __post_init__(self) -> None:
        object.__setattr__(self, "centre", np.asarray(self.centre, dtype=np.float64))
        for attr in ("axis_x", "axis_y", "forward"):
            object.__setattr__(self, attr, _unit(getattr(self, attr)))
        for attr in ("semi_x", "semi_y", "strength", "protrusion", "core_radius",
                     "curvature", "depth_start", "depth_end", "push", "push_inner",
                     "push_outer", "roll", "roll_height", "upper_push"):
            object.__setattr__(self, attr, float(getattr(self, attr)))

    def falloff(self, points: np.ndarray) -> np.ndarray:
        """R per point (times the depth fade), shape (N,), in [0, 1]; 0 outside the ellipse."""
        p = np.asarray(points, dtype=np.float64)
        q = p - self.centre
        # (p_x, p_y) = p - c in the ellipse's plane
        px, py = q @ self.axis_x, q @ self.axis_y
        lx, ly = self.semi_x, self.semi_y
        # R = 1 - sqrt(l_y^2 p_x^2 + l_x^2 p_y^2) / (l_x l_y), 0 on and outside the ellipse
        r = np.maximum(0.0, 1.0 - np.sqrt(ly**2 * px**2 + lx**2 * py**2) / (lx * ly))
        # depth behind the face surface through the centre, forward = -curvature * p_x^2
        depth = -self.curvature * px**2 - q @ self.forward
        return r * depth_fade(depth, self.depth_start, self.depth_end)

    def displacement(self, points: np.ndarray, contraction: float = 1.0,
                     side: np.ndarray | None = None) -> np.ndarray:
        """Displacement of rest points at a contraction, shape (N, 3), mesh units.

        ``p' = p + k * R * (c - p) / D + protrusion * k * R * forward``, with
        ``k = contraction * strength``, ``D`` the distance from the centre in the
        ellipse's plane (the pull is parallel to the face: toward the ellipse's
        axis, not back into the head) and the pull faded to 0 inside
        ``core_radius`` (nothing moves at the centre); plus the lips' forward
        ``push`` and, given each point's lip ``side`` (+1 upper, -1 lower), the
        funnel's ``roll`` (see the attributes).
        """
        p = np.asarray(points, dtype=np.float64)
        k = contraction * self.strength
        q = p - self.centre
        px, py = q @ self.axis_x, q @ self.axis_y
        r = self.falloff(p)
        # D = |p - c| in the plane; (c - p) / D the unit pull toward the centre
        dist = np.hypot(px, py)
        safe = np.where(dist > 0, dist, 1.0)
        core = smoothstep(dist / self.core_radius) if self.core_radius > 0 else 1.0
        pull = np.where(dist > 0, k * r * core / safe, 0.0)
        toward = -(px[:, None] * self.axis_x + py[:, None] * self.axis_y)
        # forward protrusion proportional to k * R
        out = pull[:, None] * toward + (self.protrusion * k * r)[:, None] * self.forward
        if self.push or self.roll:
            depth = -self.curvature * px**2 - q @ self.forward
            fade = depth_fade(depth, self.depth_start, self.depth_end)
            rho = np.sqrt((px / self.semi_x) ** 2 + (py / self.semi_y) ** 2)
            span = max(self.push_outer - self.push_inner, 1e-9)
            lips = 1.0 - smoothstep((rho - self.push_inner) / span)
            if self.upper_push != 1.0 and side is not None:
                lips = lips * (1.0 - (1.0 - self.upper_push) * np.clip(side, 0.0, 1.0))
            out += (contraction * self.push * lips * fade)[:, None] * self.forward
            if self.roll and side is not None:
                along = 1.0 - smoothstep((np.abs(px) - 0.3 * self.semi_x) / (0.3 * self.semi_x))
                near = 1.0 - smoothstep(np.abs(py) / max(self.roll_height, 1e-9))
                lift = contraction * self.roll * np.asarray(side, np.float64) * near * along * fade
                out += lift[:, None] * self.axis_y
        return out
