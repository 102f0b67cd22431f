"""The lip rig: the paper's 11 muscles and the jaw, fitted to any face mesh.

:meth:`Rig.fit` places the muscles and the jaw from a few landmarks
(:mod:`lipmotion.face.landmarks`), scaled by the mouth width W (about 50 mm on
an adult, ``shared/FACE.md``), in the face frame the landmarks declare
(left, up, forward). Placement, with s = +1 for the subject's left and -1 for
the right, offsets in units of W from the landmark named:

============================== ============================ =====================================
muscle                         insertion v2                 attachment v1 (on the face, 0.1 W deep)
============================== ============================ =====================================
risorius                       mouth corner                 corner + (0.49 s, -0.08): sideways
levator labii superioris       upper lip, x = 0.49 s        insertion + (0.07 s, +1.66): beside the nose
depressor labii inferioris     lower lip, x = 0.28 s        insertion + (0.06 s, -0.79): the jaw below
zygomaticus major              mouth corner                 corner + (0.82 s, +1.45): the cheekbone
depressor anguli oris          mouth corner                 corner + (0.00 s, -0.68): the jaw below
============================== ============================ =====================================

Each linear muscle: R_s = |v2 - v1| (the insertion moves most), R_f = R_s + 0.18-0.77 W
(the levator's zone ends shortest, the depressor anguli oris' reaches over the chin),
Omega 19-39 degrees, strength (k at full contraction) 0.17-0.33 W, fading out
0.12-0.35 W behind its line. The attachments, zones and strengths were fitted
once to ICT's artist shapes (docs/face-model.md), as were the sphincter's and
the jaw tissue's numbers below. Levator labii superioris acts on the upper lip only
and depressor labii inferioris on the lower lip only (:class:`~lipmotion.face.jaw.LipSplit`).
The orbicularis oris ellipse is centred on the mouth with l_x = 1.42 W (the corners
sit inside it, so it narrows the mouth) and l_y = 0.425 W; it also pushes the lips
forward and rolls their edges out (docs/face-model.md).
The jaw pivot is 1.9 W (about 95 mm) behind the lips and 0.75 W (about 37 mm)
above them (FACE.md: 90-100 mm behind, 30-45 mm above), its axis along the
subject's left; the tissue over the jaw follows it less with depth, sideways and
past the chin. The skin is one sheet (:mod:`~lipmotion.face.skin`): each muscle's
field spreads about 0.15 W beyond its zone. Every number lands in the rig JSON, where it can be edited.

Separate parts of the mesh that carry no landmark (teeth, tongue, eyes, ears as
their own surfaces) are not moved by the muscles and follow the jaw rigidly or
not at all (:meth:`~lipmotion.face.jaw.Jaw.part_weight`: below the lip line within
the jaw's reach). A mesh with named parts (``Mesh.part_names``, the ICT head) moves
them by name: lower teeth, gums and tongue ride the jaw, the mouth socket follows
the jaw's field, everything else stays.

Deformation: each muscle's displacement is linear in its contraction and the
blended jaw rotation is ``sin(theta) a + (1 - cos(theta)) b`` per vertex, so the
rig stores one basis of 14 fields (rest, 11 muscles, 2 jaw terms) and deforms T
frames with one float32 matrix product ``[T, 14] @ [14, 3 V]`` that writes the
output directly (one frame in float64 touches only the vertices that move).
"""

from __future__ import annotations

import dataclasses
import functools
import json
import math
import os
import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..controls import (
    MAX_JAW_ANGLE_DEG,
    MUSCLE_NAMES,
    N_MUSCLES,
    ControlTrack,
    ControlVector,
    muscle_index,
)
from ..errors import LipmotionError
from ..io import atomic_output, read_json
from . import derived
from .closure import OPEN_AT_REST_GAP, closing_field, rest_gap
from .ict import load_ict_head
from .jaw import Jaw, LipSplit, slit_side
from .landmarks import LANDMARK_NAMES, Landmarks, find_landmarks, load_landmarks
from .measures import MouthTrack, mouth_measures
from .mesh import Mesh, load_mesh, vertex_components
from .muscles import LinearMuscle, Sphincter
from .skin import couple

#: Rig file format tag and version.
RIG_FORMAT = "lipmotion-rig"
RIG_VERSION = 1

#: Number of basis fields: rest, the 11 muscles, sin and 1 - cos of the jaw angle.
N_BASIS = 1 + N_MUSCLES + 2

#: Fraction of moved vertices above which the basis covers the whole mesh.
_DENSE_FRACTION = 0.6

# Linear muscle placement, in units of the mouth width (see the module docstring):
# name stem -> (insertion anchor, insertion offset (x, y), attachment offset (x, y) from
# the insertion, zone angle (deg), strength (W), side, zone reach past the insertion R_f - R_s (W))
_LINEAR_LAYOUT: dict[str, tuple[str, tuple[float, float], tuple[float, float], float, float, str,
                                float]] = {
    "risorius": ("corner", (0.0, 0.0), (0.488, -0.079), 38.7, 0.282, "both", 0.381),
    "levator_labii_superioris": ("upper", (0.49, -0.15), (0.068, 1.655), 25.3, 0.216, "upper",
                                 0.178),
    "depressor_labii_inferioris": ("lower", (0.28, 0.085), (0.058, -0.785), 30.0, 0.168, "lower",
                                   0.278),
    "zygomaticus_major": ("corner", (0.0, 0.0), (0.818, 1.447), 18.9, 0.331, "both", 0.401),
    "depressor_anguli_oris": ("corner", (0.0, 0.0), (-0.004, -0.678), 23.5, 0.168, "both", 0.773),
}
# The orbicularis oris (docs/face-model.md): ellipse semi-axes, in-plane pull, core radius,
# forward push of the lips and the funnel's lip roll in W; push_inner/outer in ellipse radii.
# Fitted once to ICT's artist pucker and funnel on its neutral head (benchmarks/face_fidelity.py).
_SPHINCTER = {"semi_x": 1.42, "semi_y": 0.425, "pull": 0.345, "core": 0.664, "push": 0.297,
              "push_inner": 0.10, "push_outer": 1.334, "roll": 0.024, "roll_height": 0.666,
              "upper_push": 0.713}
# The jaw's soft tissue (docs/face-model.md): depth fade behind the stomion (W), reach past
# the chin (units of the chin's distance from the axis), lateral fall-off (W) to a floor, and
# the share of the motion above the lip line; fitted once to ICT's artist jawOpen.
_JAW = {"back_start": 0.10, "back_end": 1.82, "reach_start": 0.945, "reach_end": 1.166,
        "lateral_start": 0.21, "lateral_fade": 0.87, "lateral_floor": 0.49, "upper_share": 0.04,
        "upper_height": 0.5, "stretch": 0.75, "stretch_top": -0.6, "stretch_bottom": 0.4,
        "throat_start": 1.2, "throat_end": 2.0}
# The skin sheet's coupling length (face/skin.py), W: over how far a muscle's pull spreads
# beyond its zone; fitted once to ICT's artist shapes with the muscles above.
_SKIN_COUPLING = 0.15
_MAX_COUPLING = 2.0  # a rig file's coupling length, at most, W
_ATTACH_DEPTH = 0.1  # attachments lie this far under the skin, W
_DEPTH_START, _DEPTH_END = 0.12, 0.35  # depth limit of every zone, W
_MAX_STRENGTH_OF_RS = 0.5  # strength <= 0.5 R_s: no vertex is pulled past its attachment


def _unit(v) -> np.ndarray:
    v = np.asarray(v, dtype=np.float64)
    return v / np.linalg.norm(v)


def _components(mesh: Mesh) -> np.ndarray:
    """Connected-component label of every vertex (through the faces), shape (V,)."""

    return derived.cached("components", (mesh.faces, mesh.n_vertices),
                          lambda: vertex_components(mesh.faces, mesh.n_vertices))


#: Named mesh parts (``Mesh.part_names``) that follow the jaw rigidly.
JAW_PARTS = frozenset({"teeth_lower", "gums_lower", "tongue"})
#: Named parts whose vertices follow the jaw by the smooth jaw field (the mouth's lining).
BLENDED_PARTS = frozenset({"mouth_socket"})


def _skin_mask(mesh: Mesh, landmarks: Landmarks, label: np.ndarray) -> np.ndarray:
    """Vertices the muscles act on: the part named "skin", else the surfaces with landmarks."""
    if mesh.part_labels is not None and "skin" in mesh.part_names:
        return mesh.part_labels == mesh.part_names.index("skin")
    return np.isin(label, np.unique(label[list(landmarks.indices.values())]))


@dataclass(frozen=True)
class _FaceCoordinates:
    """The face's own frame at the stomion, for placing the rig: x to the subject's left, y up,
    z forward, in mesh units; ``width`` is the mouth width W."""

    stomion: np.ndarray
    frame: np.ndarray  # rows: left, up, forward
    width: float
    centre_x: float  # the mouth's centre between the corners
    curvature: float  # the face's curve across the mouth, from the corners' depth
    points: dict  # the landmarks in face coordinates
    skin: np.ndarray  # the visible skin's vertices in face coordinates

    @classmethod
    def of(cls, mesh: Mesh, lm: Landmarks) -> _FaceCoordinates:
        width = lm.mouth_width
        if not width > 0:
            raise LipmotionError(
                f"{mesh.name}: the mouth corners coincide (mouth width 0); fix the landmarks"
            )
        frame = lm.frame
        stomion = 0.5 * (lm.points["upper_lip_inner"] + lm.points["lower_lip_inner"])
        pts = {n: frame @ (np.asarray(p) - stomion) for n, p in lm.points.items()}
        centre_x = 0.5 * (pts["mouth_corner_left"][0] + pts["mouth_corner_right"][0])
        corner_depth = 0.5 * (pts["mouth_corner_left"][2] + pts["mouth_corner_right"][2])
        curvature = max(-corner_depth, 0.0) / (0.5 * width) ** 2
        skin = (mesh.vertices[_skin_mask(mesh, lm, _components(mesh))] - stomion) @ frame.T
        return cls(stomion, frame, width, centre_x, curvature, pts, skin)

    @property
    def left(self) -> np.ndarray:
        return self.frame[0]

    @property
    def up(self) -> np.ndarray:
        return self.frame[1]

    @property
    def forward(self) -> np.ndarray:
        return self.frame[2]

    def local(self, p) -> np.ndarray:
        return self.frame @ (np.asarray(p) - self.stomion)

    def world(self, q) -> np.ndarray:
        return self.stomion + self.frame.T @ np.asarray(q, dtype=np.float64)

    def on_face(self, x: float, y: float, depth: float) -> np.ndarray:
        """World point at face coordinates (x, y), ``depth`` under the skin there."""
        skin, width = self.skin, self.width
        d2 = (skin[:, 0] - x) ** 2 + (skin[:, 1] - y) ** 2
        for radius in (0.08, 0.16, 0.32):
            near = d2 <= (radius * width) ** 2
            if near.any():
                z = float(skin[near, 2].max())
                break
        else:  # beyond the mesh: continue the face's curve
            z = -self.curvature * (x - self.centre_x) ** 2
        return self.world((x, y, z - depth))


def _cut_at_slit(points: np.ndarray, faces: np.ndarray, lower: np.ndarray, split: LipSplit,
                 width: float) -> np.ndarray:
    """The triangles of the skin sheet: those that join the upper to the lower lip between
    the mouth corners (``width`` apart, about the split's origin) are left out, so a mesh
    modelled with its lips joined still has a slit."""
    rel = points - split.origin
    x, y = rel @ split.left, rel @ split.up
    half = 0.5 * width
    below = lower[faces] > 0.5
    across = below.any(axis=1) & ~below.all(axis=1)
    inside = np.all((np.abs(x[faces]) < half) & (np.abs(y[faces]) < 0.25 * half), axis=1)
    return faces[~(across & inside)]


def _fit_linear_muscles(face: _FaceCoordinates, lm: Landmarks) -> tuple[LinearMuscle, ...]:
    """The 10 linear muscles at :data:`_LINEAR_LAYOUT`'s places, scaled by W."""
    width, pts = face.width, face.points
    muscles = []
    for name in MUSCLE_NAMES[1:]:
        stem, side_name = name.rsplit("_", 1)
        s = 1.0 if side_name == "left" else -1.0
        anchor, ins_off, att_off, angle, strength, lip_side, beyond = _LINEAR_LAYOUT[stem]
        if anchor == "corner":
            insertion = lm.points[f"mouth_corner_{side_name}"].copy()
            base = face.local(insertion)
        else:
            lip = pts["upper_lip_outer" if anchor == "upper" else "lower_lip_outer"]
            bx = face.centre_x + s * ins_off[0] * width
            by = lip[1] + ins_off[1] * width
            insertion = face.on_face(bx, by, 0.0)
            base = face.local(insertion)
        attachment = face.on_face(
            base[0] + s * att_off[0] * width, base[1] + att_off[1] * width,
            _ATTACH_DEPTH * width,
        )
        r_s = float(np.linalg.norm(insertion - attachment))
        muscles.append(LinearMuscle(
            name=name, attachment=attachment, insertion=insertion, zone_angle=angle,
            start_radius=r_s, end_radius=r_s + beyond * width,
            strength=min(strength * width, _MAX_STRENGTH_OF_RS * r_s), side=lip_side,
            outward=face.forward, depth_start=_DEPTH_START * width, depth_end=_DEPTH_END * width,
        ))
    return tuple(muscles)


def _fit_sphincter(face: _FaceCoordinates) -> Sphincter:
    """The orbicularis oris: :data:`_SPHINCTER`'s ellipse on the mouth, scaled by W."""
    width = face.width
    return Sphincter(
        centre=face.world((face.centre_x, 0.0, 0.0)), axis_x=face.left, axis_y=face.up,
        forward=face.forward, semi_x=_SPHINCTER["semi_x"] * width,
        semi_y=_SPHINCTER["semi_y"] * width, strength=_SPHINCTER["pull"] * width, protrusion=0.0,
        core_radius=_SPHINCTER["core"] * width, curvature=face.curvature,
        depth_start=_DEPTH_START * width, depth_end=_DEPTH_END * width,
        push=_SPHINCTER["push"] * width, push_inner=_SPHINCTER["push_inner"],
        push_outer=_SPHINCTER["push_outer"], roll=_SPHINCTER["roll"] * width,
        roll_height=_SPHINCTER["roll_height"] * width, upper_push=_SPHINCTER["upper_push"],
    )


def _fit_lip_split(face: _FaceCoordinates) -> LipSplit:
    """The upper/lower lip field along the mouth slit."""
    width = face.width
    return LipSplit(
        origin=face.stomion, left=face.left, up=face.up, band=0.12 * width,
        slit_offset=0.14 * width, slit_half_width=0.0, slit_fade=0.5 * width,
        slit_height=0.2 * width, slit_scale=0.3 * width,
    )


def _fit_jaw(face: _FaceCoordinates, lm: Landmarks) -> Jaw:
    """The jaw: its pivot 1.9 W behind and 0.75 W above the lips, :data:`_JAW`'s tissue."""
    width, pts = face.width, face.points
    lips_front = max(pts["upper_lip_outer"][2], pts["lower_lip_outer"][2], 0.0)
    pivot = face.world((face.centre_x, 0.75 * width, lips_front - 1.9 * width))
    axis = np.cross(face.up, face.forward)
    probe = Jaw(pivot, axis, face.stomion, face.forward, 0.0, 1.0, 0.0, 1.0)
    r_chin = float(probe.distance_to_axis(lm.points["chin"])[0])
    return Jaw(
        pivot=pivot, axis=axis, origin=face.stomion, forward=face.forward,
        back_start=_JAW["back_start"] * width, back_end=_JAW["back_end"] * width,
        reach_start=_JAW["reach_start"] * r_chin, reach_end=_JAW["reach_end"] * r_chin,
        lateral_start=_JAW["lateral_start"] * width, lateral_fade=_JAW["lateral_fade"] * width,
        lateral_floor=_JAW["lateral_floor"], upper_share=_JAW["upper_share"],
        upper_height=_JAW["upper_height"] * width,
        chin_below=-float(pts["chin"][1]), chin_behind=-float(pts["chin"][2]),
        stretch=_JAW["stretch"], stretch_top=_JAW["stretch_top"] * width,
        stretch_bottom=_JAW["stretch_bottom"] * width, throat_start=_JAW["throat_start"] * width,
        throat_end=_JAW["throat_end"] * width,
    )


@dataclass(frozen=True, eq=False)
class Rig:
    """The paper's lip model fitted to one mesh: 10 linear muscles, the sphincter, the jaw.

    Build it with :meth:`fit` (from landmarks) or :meth:`load` (from a rig
    JSON); the constructor takes the parameters and precomputes the
    displacement basis.

    Attributes
    ----------
    mesh : Mesh
        The rest mesh.
    landmarks : Landmarks
        The landmarks the rig was fitted from; also the vertices the mouth
        measures are read from.
    face_size : float
        W, the rest mouth width (mesh units): the scale of everything.
    muscles : tuple of LinearMuscle
        The 10 linear muscles, in :data:`~lipmotion.controls.MUSCLE_NAMES` order.
    sphincter : Sphincter
        The orbicularis oris.
    split : LipSplit
        The lip-side field (upper/lower lip) used by the jaw and the lip muscles.
    jaw : Jaw
        The jaw axis and its weight field.
    rest_closure : float
        How far the rest pose closes a mouth that the mesh has open at rest,
        0 (the mesh's own rest) to 1 (the lips meet; :mod:`~lipmotion.face.closure`).
        :meth:`fit` sets 1 when the inner lip midpoints are more than
        :data:`~lipmotion.face.closure.OPEN_AT_REST_GAP` mouth widths apart.
    skin_coupling : float
        The skin sheet's coupling length (mesh units; :mod:`~lipmotion.face.skin`):
        over how far each muscle's displacement spreads to the skin around its
        zone. 0 = the plain formulas (rig files written before it).

    Computed from the mesh when the rig is built (not stored in the JSON):

    side : ndarray (V,)
        Which lip each vertex is on along the surface (:func:`~lipmotion.face.jaw.slit_side`).
    parts : ndarray (V,) bool
        Vertices of separate parts without landmarks (teeth, eyes, ...).
    lower : ndarray (V,)
        The lip-side field, 1 = below the mouth slit.
    jaw_weights : ndarray (V,)
        How much each vertex follows the jaw, in [0, 1].
    rest_offset : ndarray (V, 3)
        The rest pose's displacement from the mesh (the closing of a mouth open
        at rest; zero when ``rest_closure`` is 0), mesh units.
    moved : ndarray (M,) int
        Indices of the vertices any control moves.
    max_displacement : dict[str, float]
        Largest vertex displacement (mesh units) of each muscle at full
        contraction, and of the jaw at ``MAX_JAW_ANGLE_DEG`` (key ``"jaw_angle"``).
    """

    mesh: Mesh
    landmarks: Landmarks
    face_size: float
    muscles: tuple[LinearMuscle, ...]
    sphincter: Sphincter
    split: LipSplit
    jaw: Jaw
    rest_closure: float = 0.0
    skin_coupling: float = 0.0
    side: np.ndarray = field(init=False, repr=False)
    parts: np.ndarray = field(init=False, repr=False)
    lower: np.ndarray = field(init=False, repr=False)
    jaw_weights: np.ndarray = field(init=False, repr=False)
    rest_offset: np.ndarray = field(init=False, repr=False)
    moved: np.ndarray = field(init=False, repr=False)
    max_displacement: dict[str, float] = field(init=False)
    _basis64: np.ndarray = field(init=False, repr=False)
    _basis32: np.ndarray = field(init=False, repr=False)
    _landmark_basis: np.ndarray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        names = tuple(m.name for m in self.muscles)
        if names != MUSCLE_NAMES[1:]:
            raise ValueError(f"muscles must be {MUSCLE_NAMES[1:]}, got {names}")
        mesh = self.mesh
        points = mesh.vertices
        setv = functools.partial(object.__setattr__, self)
        setv("face_size", float(self.face_size))
        setv("rest_closure", float(self.rest_closure))
        setv("skin_coupling", float(self.skin_coupling))

        # which lip each vertex is on, along the surface (see LipSplit)
        side = slit_side(
            points, mesh.faces, self.landmarks.indices["upper_lip_inner"],
            self.landmarks.indices["lower_lip_inner"], self.split.slit_scale,
            reach=3.0 * self.face_size,
        )
        setv("side", side)

        # separate parts without landmarks (teeth, eyes, ...)
        label = _components(mesh)
        parts = ~_skin_mask(mesh, self.landmarks, label)
        setv("parts", parts)

        lower = self.split.lower_weight(points, side)
        setv("lower", lower)
        w = self.jaw.weights(points, lower)
        if mesh.part_labels is not None:
            # named parts move by their anatomy: lower teeth, gums and tongue ride the jaw,
            # the upper ones and the eyes stay, the mouth socket stretches with it
            w = w.copy()
            for name in mesh.part_names:
                idx = mesh.part(name)
                if name in JAW_PARTS:
                    w[idx] = 1.0
                elif name != "skin" and name not in BLENDED_PARTS:
                    w[idx] = 0.0
        elif parts.any():
            w = w.copy()
            for lab in np.unique(label[parts]):
                idx = np.flatnonzero(label == lab)
                w[idx] = self.jaw.part_weight(points[idx], lower[idx])
        setv("jaw_weights", w)

        skin = ~parts
        offset = np.zeros_like(points)
        if self.rest_closure > 0:  # a mouth open at rest: the rest pose closes it

            offset = closing_field(points, mesh.faces, self.landmarks, skin, self.rest_closure,
                                   side)
            points = points + offset  # the muscles and the jaw act on the closed rest
        setv("rest_offset", offset)

        # the 14 basis fields on all vertices, float64
        fields = np.zeros((N_BASIS, mesh.n_vertices, 3))
        fields[0] = points
        fields[1][skin] = self.sphincter.displacement(points[skin], 1.0, side[skin])
        for i, m in enumerate(self.muscles, start=2):
            fields[i][skin] = m.displacement(points[skin], 1.0, lower[skin])
        jaw_a, jaw_b = self.jaw.basis(points, w, soft=~parts)
        fields[N_BASIS - 2], fields[N_BASIS - 1] = jaw_a, jaw_b
        # the skin is one sheet, cut at the mouth slit: each muscle's field spreads to the
        # skin around its zone (face/skin.py)
        if self.skin_coupling > 0:
            sheet = _cut_at_slit(points, mesh.faces, lower, self.split, self.face_size)
            fields[1:N_BASIS - 2] = couple(fields[1:N_BASIS - 2], points, sheet, skin,
                                           self.skin_coupling, apart=lower > 0.5)

        norms = np.linalg.norm(fields[1:], axis=2)  # [13, V]
        t = math.radians(MAX_JAW_ANGLE_DEG)
        jaw_full = np.linalg.norm(math.sin(t) * jaw_a + (1 - math.cos(t)) * jaw_b, axis=1)
        maxd = {n: float(norms[i].max(initial=0.0)) for i, n in enumerate(MUSCLE_NAMES)}
        maxd["jaw_angle"] = float(jaw_full.max(initial=0.0))
        setv("max_displacement", maxd)

        moved = np.flatnonzero(np.any(norms > 0, axis=0) | np.any(offset != 0, axis=1))
        setv("moved", moved)
        # float64 fields of the moved vertices (one frame, exact); float32 fields of all
        # vertices with the rest row (many frames: one BLAS product writes the output;
        # measured faster than scattering the moved vertices into a copy of the rest)
        setv("_basis64", np.ascontiguousarray(fields[:, moved].reshape(N_BASIS, -1)))
        setv("_basis32", np.ascontiguousarray(fields.reshape(N_BASIS, -1), dtype=np.float32))
        lm = [self.landmarks.indices[n] for n in LANDMARK_NAMES]
        setv("_landmark_basis", np.ascontiguousarray(fields[:, lm].reshape(N_BASIS, -1)))

    # ------------------------------------------------------------------ fitting

    @classmethod
    def fit(cls, mesh: Mesh, landmarks: Landmarks | None = None) -> Rig:
        """Place the muscles and the jaw on ``mesh`` from its landmarks.

        Parameters
        ----------
        mesh : Mesh
            The rest mesh.
        landmarks : Landmarks, optional
            Default: :func:`~lipmotion.face.landmarks.find_landmarks` on the mesh.

        Returns
        -------
        Rig
            Scaled to the mouth width; see the module docstring for the layout.
        """

        lm = find_landmarks(mesh) if landmarks is None else landmarks
        face = _FaceCoordinates.of(mesh, lm)
        closure = 1.0 if rest_gap(lm) > OPEN_AT_REST_GAP else 0.0
        return cls(mesh, lm, face.width, _fit_linear_muscles(face, lm), _fit_sphincter(face),
                   _fit_lip_split(face), _fit_jaw(face, lm), closure,
                   _SKIN_COUPLING * face.width)

    # --------------------------------------------------------------- deforming

    @property
    def n_vertices(self) -> int:
        return self.mesh.n_vertices

    @property
    def rest_vertices(self) -> np.ndarray:
        """The pose at rest controls, (V, 3) float64: the mesh, with a mouth open at rest closed.

        ``mesh.vertices`` itself when ``rest_closure`` is 0 (the same array).
        """
        if self.rest_closure > 0:
            return self.mesh.vertices + self.rest_offset
        return self.mesh.vertices

    def jaw_fields(self) -> tuple[np.ndarray, np.ndarray]:
        """The jaw's two displacement fields on every vertex, of ``sin(theta)`` and of
        ``1 - cos(theta)`` (:meth:`Jaw.basis` on the rest pose), each (V, 3) float64."""
        out = np.zeros((2, self.n_vertices, 3))
        out[:, self.moved] = self._basis64[N_BASIS - 2:].reshape(2, -1, 3)
        return out[0], out[1]

    def field(self, name: str) -> np.ndarray:
        """Displacement of every vertex at full contraction of one muscle, (V, 3) float64."""

        out = np.zeros((self.n_vertices, 3))
        out[self.moved] = self._basis64[1 + muscle_index(name)].reshape(-1, 3)
        return out

    @staticmethod
    def _coefficients(contractions, jaw_angle, dtype) -> np.ndarray:
        c = np.asarray(contractions, dtype=np.float64)
        j = np.asarray(jaw_angle, dtype=np.float64)
        if c.ndim == 1:
            c = c[None, :]
        j = j.reshape(-1)
        if c.ndim != 2 or c.shape[1] != N_MUSCLES or j.shape[0] != c.shape[0]:
            raise LipmotionError(
                f"controls must be contractions [T, {N_MUSCLES}] and jaw angles [T]; "
                f"got {c.shape} and {np.shape(jaw_angle)}"
            )
        if not (np.all(np.isfinite(c)) and np.all(np.isfinite(j))):
            raise LipmotionError("the controls contain nan/inf; check the control track")
        t = np.radians(j)
        coef = np.empty((c.shape[0], N_BASIS), dtype=dtype)
        coef[:, 0] = 1.0
        coef[:, 1:1 + N_MUSCLES] = c
        coef[:, N_BASIS - 2] = np.sin(t)
        coef[:, N_BASIS - 1] = 1.0 - np.cos(t)
        return coef

    def deform_arrays(
        self, contractions: np.ndarray, jaw_angle: np.ndarray, out: np.ndarray | None = None
    ) -> np.ndarray:
        """Deformed vertices for T frames of controls, shape (T, V, 3), float32.

        Parameters
        ----------
        contractions : ndarray (T, 11)
            Muscle contractions in MUSCLE_NAMES order (0 = rest, 1 = full).
        jaw_angle : ndarray (T,)
            Jaw rotation, degrees (positive opens).
        out : ndarray (T, V, 3) float32, optional
            Where to write (saves an allocation in a loop).

        Returns
        -------
        ndarray (T, V, 3) float32
            V = 0 gives the rest vertices (as float32) exactly.
        """
        coef = self._coefficients(contractions, jaw_angle, np.float32)
        n_frames, n_v = coef.shape[0], self.n_vertices
        if out is None:
            out = np.empty((n_frames, n_v, 3), dtype=np.float32)
        elif out.shape != (n_frames, n_v, 3) or out.dtype != np.float32:
            raise ValueError(f"out must be float32 of shape {(n_frames, n_v, 3)}")
        np.matmul(coef, self._basis32, out=out.reshape(n_frames, n_v * 3))
        return out

    def deform(self, track: ControlTrack) -> np.ndarray:
        """Deformed vertices for every frame of a control track, (T, V, 3) float32."""
        return self.deform_arrays(track.contractions, track.jaw_angle)

    def deform_frame(self, v: ControlVector) -> np.ndarray:
        """Deformed vertices for one control vector, (V, 3) float64 (V = 0: the rest mesh)."""
        coef = self._coefficients(v.contractions, [v.jaw_angle], np.float64)[0]
        out = np.array(self.rest_vertices, dtype=np.float64)  # a copy
        out[self.moved] += (coef[1:] @ self._basis64[1:]).reshape(-1, 3)
        return out

    # ---------------------------------------------------------------- measures

    def landmark_positions(self, contractions: np.ndarray, jaw_angle: np.ndarray) -> np.ndarray:
        """Positions of the 8 landmark vertices per frame, (T, 8, 3) float64."""
        coef = self._coefficients(contractions, jaw_angle, np.float64)
        return (coef @ self._landmark_basis).reshape(coef.shape[0], len(LANDMARK_NAMES), 3)

    def _rest_landmarks(self) -> np.ndarray:
        return self._landmark_basis[0].reshape(len(LANDMARK_NAMES), 3)

    def mouth_track(self, track: ControlTrack) -> MouthTrack:
        """Mouth measures over a control track, from the landmark vertices only (fast)."""
        pos = self.landmark_positions(track.contractions, track.jaw_angle)
        return mouth_measures(pos, self._rest_landmarks(), self.landmarks.forward, track.times,
                              self.face_size)

    def measure_vertices(self, vertices: np.ndarray, times: np.ndarray) -> MouthTrack:
        """Mouth measures on deformed vertices (T, V, 3) (e.g. from :meth:`deform`)."""
        v = np.asarray(vertices)
        if v.ndim == 2:
            v = v[None]
        if v.ndim != 3 or v.shape[1:] != (self.n_vertices, 3):
            raise LipmotionError(
                f"vertices must have shape (T, {self.n_vertices}, 3), got {np.shape(vertices)}"
            )
        lm = [self.landmarks.indices[n] for n in LANDMARK_NAMES]
        return mouth_measures(v[:, lm].astype(np.float64), self._rest_landmarks(),
                              self.landmarks.forward, np.asarray(times, dtype=np.float64),
                              self.face_size)

    # -------------------------------------------------------------------- JSON

    def to_json_dict(self) -> dict:
        """All parameters, as plain JSON (lists and numbers); see :meth:`load`."""
        muscles = {m.name: {"kind": "linear", **_part_json(m)} for m in self.muscles}
        muscles[self.sphincter.name] = {"kind": "sphincter", **_part_json(self.sphincter)}
        return {
            "format": RIG_FORMAT,
            "version": RIG_VERSION,
            "mesh": {"name": self.mesh.name, "n_vertices": self.n_vertices},
            "units": "mesh units; angles in degrees; contraction 1 moves a muscle's insertion by its strength",
            "face_size": self.face_size,
            "landmarks": self.landmarks.to_json_dict(),
            "muscles": {n: muscles[n] for n in MUSCLE_NAMES},
            "lip_split": _part_json(self.split),
            "jaw": _part_json(self.jaw),
            "rest_closure": self.rest_closure,
            "skin_coupling": self.skin_coupling,
            "max_displacement": self.max_displacement,
        }

    def save(self, path: str | os.PathLike) -> Path:
        """Write the rig as JSON, atomically."""

        p = Path(path)
        text = json.dumps(self.to_json_dict(), indent=1)
        # one line per vector: [x, y, z]
        text = re.sub(r"\[\s+([^\[\]{}]*?)\s+\]", lambda m: "[" + " ".join(m.group(1).split()) + "]", text)
        with atomic_output(p) as tmp:
            tmp.write_text(text + "\n", encoding="utf-8")
        return p

    @classmethod
    def from_json_dict(cls, data: dict, mesh: Mesh, source: str = "rig") -> Rig:
        """Rebuild a rig from :meth:`to_json_dict` output (checked; one-line errors)."""
        r = _Reader(source)
        r.obj(data, "")
        if data.get("format") != RIG_FORMAT:
            raise LipmotionError(
                f"{source}: not a lipmotion rig file (\"format\" is not {RIG_FORMAT!r}); "
                "write one with `lipmotion rig`"
            )
        if data.get("version") != RIG_VERSION:
            raise LipmotionError(
                f"{source}: rig file version {data.get('version')!r}, this lipmotion reads "
                f"version {RIG_VERSION}; refit with `lipmotion rig`"
            )
        meta = r.obj(r.get(data, "mesh", ""), "mesh")
        n_v = r.get(meta, "n_vertices", "mesh")
        if isinstance(n_v, bool) or not isinstance(n_v, int):
            raise LipmotionError(f"{source}: \"mesh.n_vertices\" must be an integer")
        if n_v != mesh.n_vertices:
            raise LipmotionError(
                f"{source}: the rig was fitted to a mesh of {n_v} vertices, but {mesh.name} has "
                f"{mesh.n_vertices}; pass the mesh the rig was made for, or refit with `lipmotion rig`"
            )
        lmd = r.obj(r.get(data, "landmarks", ""), "landmarks")
        landmarks = Landmarks.from_values(
            mesh, r.obj(r.get(lmd, "landmarks", "landmarks"), "landmarks.landmarks"),
            lmd.get("up", (0.0, 1.0, 0.0)), lmd.get("forward", (0.0, 0.0, 1.0)),
            lmd.get("subject_left", (1.0, 0.0, 0.0)), source=f"{source} (landmarks)",
        )
        face_size = r.num(data, "face_size", "", positive=True)
        md = r.obj(r.get(data, "muscles", ""), "muscles")
        muscles = tuple(_check_linear(r.part(LinearMuscle, md, name, "muscles", name=name), source)
                        for name in MUSCLE_NAMES[1:])
        sphincter = r.part(Sphincter, md, MUSCLE_NAMES[0], "muscles")
        split, jaw = r.part(LipSplit, data, "lip_split", ""), r.part(Jaw, data, "jaw", "")
        closure = r.num(data, "rest_closure", "") if "rest_closure" in data else 0.0
        if not 0.0 <= closure <= 1.0:
            raise LipmotionError(f"{source}: \"rest_closure\" must be in [0, 1], got {closure:g}")
        coupling = r.num(data, "skin_coupling", "") if "skin_coupling" in data else 0.0
        if not 0.0 <= coupling <= _MAX_COUPLING * face_size:
            raise LipmotionError(
                f"{source}: \"skin_coupling\" must be in [0, {_MAX_COUPLING:g} face sizes "
                f"({_MAX_COUPLING * face_size:.4g})], got {coupling:g}; refit with `lipmotion rig`")
        return cls(mesh, landmarks, face_size, muscles, sphincter, split, jaw, closure, coupling)

    @classmethod
    def load(cls, path: str | os.PathLike, mesh: Mesh) -> Rig:
        """Read a rig JSON written by :meth:`save` (possibly edited) for ``mesh``.

        Raises
        ------
        LipmotionError
            Missing file, not JSON, missing keys, wrong types, non-finite
            values, or a rig made for a mesh with another vertex count.
        """
        from .schema import RigSchema

        p = Path(path)
        checked = read_json(p, RigSchema, "rig file", "fix it or refit with `lipmotion rig`")
        return cls.from_json_dict(checked.model_dump(exclude_unset=True), mesh, source=str(p))

    def summary(self) -> str:
        """One line: what was fitted, in the face's units."""
        j = self.jaw
        behind = float((self.split.origin - j.pivot) @ j.forward)
        above = float((j.pivot - self.split.origin) @ self.split.up)
        return (
            f"{self.mesh.name}: {self.n_vertices} vertices, mouth width {self.face_size:.4g}; "
            f"10 linear muscles + orbicularis oris ({self.sphincter.semi_x:.3g} x "
            f"{self.sphincter.semi_y:.3g}), jaw pivot {behind:.3g} behind and {above:.3g} above "
            f"the lips; skin sheet {self.skin_coupling / self.face_size:.3g} mouth widths; "
            f"{self.moved.size} vertices move"
        )


#: How a rig file names a part's field where it differs from the dataclass field.
_JSON_NAMES = {"zone_angle": "zone_angle_deg"}
#: Fields that must be non-zero directions, positive lengths, or may be Infinity (no limit).
_DIRECTIONS = {"outward", "axis_x", "axis_y", "forward", "left", "up", "axis"}
_POSITIVE = {"zone_angle", "start_radius", "end_radius", "semi_x", "semi_y", "band", "slit_fade",
             "slit_height", "slit_scale"}
_MAY_BE_INFINITE = {"depth_start", "depth_end"}
#: Fields added after the first rig files: an older file without them gets the default.
_ADDED_LATER = {"push", "push_inner", "push_outer", "roll", "roll_height", "upper_push", "lateral_start",
                "lateral_fade", "lateral_floor", "upper_share", "upper_height", "chin_below",
                "chin_behind", "stretch", "stretch_top", "stretch_bottom", "throat_start",
                "throat_end"}


def _part_json(part) -> dict:
    """A muscle's, the lip split's or the jaw's fields as JSON, in the dataclass's order."""
    return {_JSON_NAMES.get(f.name, f.name): ([float(x) for x in v] if isinstance(v, np.ndarray) else v)
            for f in dataclasses.fields(part) if f.name != "name"
            for v in (getattr(part, f.name),)}


def _check_linear(m: LinearMuscle, source: str) -> LinearMuscle:
    """What a linear muscle's numbers must satisfy together."""
    ctx = f"muscles.{m.name}"
    if np.allclose(m.attachment, m.insertion):
        raise LipmotionError(f"{source}: \"{ctx}\": attachment and insertion coincide")
    if m.zone_angle >= 180:
        raise LipmotionError(f"{source}: \"{ctx}.zone_angle_deg\" must be below 180")
    if m.end_radius <= m.start_radius:
        raise LipmotionError(f"{source}: \"{ctx}\": end_radius must exceed start_radius")
    return m


class _Reader:
    """Checked access to a rig JSON's entries, with one-line errors naming the key."""

    def __init__(self, source: str):
        self.source = source

    def _fail(self, key: str, what: str):
        raise LipmotionError(
            f"{self.source}: rig entry \"{key}\" {what}; fix it or refit with `lipmotion rig`"
        )

    def obj(self, value, ctx: str) -> dict:
        if not isinstance(value, dict):
            self._fail(ctx or "(top level)", "must be a JSON object")
        return value

    def get(self, d: dict, key: str, ctx: str):
        full = f"{ctx}.{key}" if ctx else key
        if key not in d:
            self._fail(full, "is missing")
        return d[key]

    def num(self, d: dict, key: str, ctx: str, positive: bool = False,
            allow_inf: bool = False) -> float:
        full = f"{ctx}.{key}" if ctx else key
        v = self.get(d, key, ctx)
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            self._fail(full, f"must be a number, got {type(v).__name__}")
        v = float(v)
        if math.isnan(v) or (math.isinf(v) and not (allow_inf and v > 0)):
            self._fail(full, "must be finite")
        if positive and not v > 0:
            self._fail(full, "must be positive")
        return v

    def vec(self, d: dict, key: str, ctx: str, unit: bool = False) -> np.ndarray:
        full = f"{ctx}.{key}" if ctx else key
        v = self.get(d, key, ctx)
        if (not isinstance(v, list) or len(v) != 3
                or any(isinstance(x, bool) or not isinstance(x, (int, float)) for x in v)):
            self._fail(full, "must be a list of 3 numbers [x, y, z]")
        a = np.asarray(v, dtype=np.float64)
        if not np.all(np.isfinite(a)):
            self._fail(full, "must be finite")
        if unit and np.linalg.norm(a) == 0:
            self._fail(full, "must be a non-zero direction")
        return a

    def part(self, cls, d: dict, key: str, ctx: str, **given):
        """The dataclass ``cls`` read from ``d[key]``, field by field from its declaration: a
        vector for an ndarray field, a number for a float, the string for a str."""
        full = f"{ctx}.{key}" if ctx else key
        entry = self.obj(self.get(d, key, ctx), full)
        values = dict(given)
        for f in dataclasses.fields(cls):
            name = _JSON_NAMES.get(f.name, f.name)
            if f.name in values or (f.name in _ADDED_LATER and name not in entry):
                continue
            if "ndarray" in str(f.type):
                values[f.name] = self.vec(entry, name, full, unit=f.name in _DIRECTIONS)
            elif str(f.type) == "float":
                values[f.name] = self.num(entry, name, full, positive=f.name in _POSITIVE,
                                          allow_inf=f.name in _MAY_BE_INFINITE)
            elif f.name != "name":
                values[f.name] = self.get(entry, name, full)
        try:
            return cls(**values)
        except ValueError as exc:  # what the part's own checks refuse (a muscle's side)
            self._fail(full, f"is not a valid {cls.__name__} ({exc})")


# ----------------------------------------------------------------------- faces


@dataclass(frozen=True, eq=False)
class Face:
    """A mesh with its landmarks and rig: what every command drives.

    Attributes
    ----------
    mesh : Mesh
    landmarks : Landmarks
    rig : Rig
    shapes : dict[str, tuple[ndarray, ndarray]]
        Extra artist-made shapes the face has, as (vertex indices, displacements
        at full weight): the ICT head's ``eyeBlink_L`` / ``eyeBlink_R``. Empty for
        other meshes (they do not blink).
    """

    mesh: Mesh
    landmarks: Landmarks
    rig: Rig
    shapes: dict = field(default_factory=dict)


#: Names ``--mesh`` accepts for the bundled faces (a file of that name wins).
BUILTIN_FACES = ("ict", "procedural")


def landmarks_beside(mesh_path: str | os.PathLike) -> Path:
    """The landmark file that goes with a mesh: ``<name>.landmarks.json`` beside it."""
    p = Path(mesh_path)
    return p.with_name(p.stem + ".landmarks.json")


def _builtin_head():
    try:
        from .head import build_head
    except ImportError as exc:  # the head module is optional at import time
        raise LipmotionError(
            f"the built-in head is not available ({exc}); give a face mesh", parameter="mesh"
        ) from None
    return build_head()


@functools.lru_cache(maxsize=2)
def builtin_face(name: str = "ict") -> Face:
    """A bundled face, rigged from its landmarks (cached per process).

    ``"ict"``: the ICT FaceKit head (the default; :mod:`lipmotion.face.ict`);
    ``"procedural"``: the stylised head this code generates (:mod:`lipmotion.face.head`).
    """
    if name == "ict":

        head = load_ict_head()
        return Face(head.mesh, head.landmarks, Rig.fit(head.mesh, head.landmarks), dict(head.shapes))
    if name == "procedural":
        head = _builtin_head()
        return Face(head.mesh, head.landmarks, Rig.fit(head.mesh, head.landmarks))
    raise LipmotionError(f"unknown built-in face {name!r}; use one of {', '.join(BUILTIN_FACES)}")


def _default_face() -> Face:
    return builtin_face("ict")


def load_face(
    mesh_path: str | os.PathLike | None = None,
    landmarks_path: str | os.PathLike | None = None,
    rig_path: str | os.PathLike | None = None,
) -> Face:
    """The face a command drives, from its --mesh / --landmarks / --rig options.

    Parameters
    ----------
    mesh_path : path-like, optional
        A face mesh (:func:`~lipmotion.face.mesh.load_mesh`); None or "ict" =
        the bundled ICT head, "procedural" = the generated head
        (:func:`builtin_face`, built once per process).
    landmarks_path : path-like, optional
        A landmark JSON; default: ``<mesh>.landmarks.json`` beside the mesh if it
        exists, else the landmarks found on the mesh
        (:func:`~lipmotion.face.landmarks.find_landmarks`); the built-in head
        knows its own.
    rig_path : path-like, optional
        A rig JSON (:meth:`Rig.load`), possibly edited; it carries its own
        landmarks. Default: fit a rig to the landmarks.

    Returns
    -------
    Face
    """
    builtin = None
    if mesh_path is None:
        builtin = "ict"
    elif str(mesh_path) in BUILTIN_FACES and not Path(mesh_path).exists():
        builtin = str(mesh_path)
    if builtin is not None and landmarks_path is None and rig_path is None:
        return builtin_face(builtin)
    if builtin is not None:
        head = builtin_face(builtin)
        mesh, landmarks = head.mesh, head.landmarks
    else:
        mesh = load_mesh(mesh_path)
        landmarks = None
        if landmarks_path is None and landmarks_beside(mesh_path).is_file():
            landmarks_path = landmarks_beside(mesh_path)
    shapes = dict(builtin_face(builtin).shapes) if builtin is not None else {}
    if rig_path is not None:
        rig = Rig.load(rig_path, mesh)
        return Face(mesh, rig.landmarks, rig, shapes)
    if landmarks_path is not None:
        landmarks = load_landmarks(landmarks_path, mesh)
    elif landmarks is None:
        landmarks = find_landmarks(mesh)
    return Face(mesh, landmarks, Rig.fit(mesh, landmarks), shapes)
