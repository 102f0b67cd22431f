"""glTF 2.0 binary (.glb) with the face, one morph target per muscle, and the animation.

The lip model is linear in each contraction (PAPER.md: the displacement is
computed from the rest mesh), so muscle ``i`` is exactly a morph target whose
weight is its contraction. The jaw's blended rotation about the pivot axis is
also exact as two morph targets: a vertex of jaw weight w at ``q = p - P``
moves by ``w [sin(theta) (a x q) + (1 - cos(theta)) (a x (a x q))]``, so the
targets ``jaw_rotation_sin`` and ``jaw_rotation_versin`` with weights
``sin(theta)`` and ``1 - cos(theta)`` reproduce the rig's jaw to float precision.
The glTF therefore plays back exactly what lipmotion renders, in any glTF
viewer or importer (Blender reads the targets as shape keys named from
``mesh.extras.targetNames``).

Layout: one scene, one node, one mesh with POSITION, NORMAL, COLOR_0 (when the
mesh has vertex colours) and 13 morph targets (POSITION displacements), one
animation with a LINEAR sampler over the whole clip driving the node's
``weights``.

:class:`GltfExporter` (format ``gltf``, ``.glb``) writes a :class:`~lipmotion.result.LipSyncResult`
that holds its face (:func:`lipmotion.pipeline.lipsync` keeps it), like every other format.
"""

from __future__ import annotations

import json
import os
import struct
from dataclasses import dataclass
from pathlib import Path
from typing import ClassVar

import numpy as np

from ..controls import MUSCLE_NAMES, ControlTrack, check_fps
from ..errors import LipmotionError
from ..face.life import LifeApplier, _rotation
from ..face.mesh import Mesh
from ..face.normals import vertex_normals
from ..io import atomic_output
from ..result import LipSyncResult
from .base import Exporter

#: Names of the two jaw morph targets (weights sin(theta), 1 - cos(theta)).
JAW_TARGET_NAMES: tuple[str, str] = ("jaw_rotation_sin", "jaw_rotation_versin")
#: All morph target names, in glTF order.
TARGET_NAMES: tuple[str, ...] = MUSCLE_NAMES + JAW_TARGET_NAMES

_FLOAT, _UINT = 5126, 5125
_ARRAY_BUFFER, _ELEMENT_ARRAY_BUFFER = 34962, 34963


@dataclass(frozen=True)
class MorphAnimation:
    """A mesh with morph targets and their weights over time.

    Attributes
    ----------
    mesh : Mesh
        The rest mesh.
    target_names : tuple[str, ...]
        One name per morph target.
    targets : ndarray, shape (K, V, 3), float32
        Displacement of every vertex for weight 1, mesh units.
    times : ndarray, shape (T,)
        Key times, seconds, strictly increasing.
    weights : ndarray, shape (T, K)
        Morph target weights at each key.
    rotations : ndarray, shape (T, 4), optional
        The head's rotation at each key as unit quaternions (x, y, z, w), about
        ``pivot``: written as a parent node "head" at the pivot whose rotation
        is animated (the mesh node under it is offset by -pivot).
    pivot : ndarray, shape (3,), optional
        The head's pivot, mesh units.
    """

    mesh: Mesh
    target_names: tuple[str, ...]
    targets: np.ndarray
    times: np.ndarray
    weights: np.ndarray
    rotations: np.ndarray | None = None
    pivot: np.ndarray | None = None


def track_weights(track: ControlTrack) -> np.ndarray:
    """Morph target weights (T, 13) of a track: contractions, sin(jaw), 1 - cos(jaw)."""
    theta = np.radians(track.jaw_angle)
    return np.column_stack([track.contractions, np.sin(theta), 1.0 - np.cos(theta)])


def unit_vertex_normals(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Area-weighted vertex normals (those the renderer draws with), +Z for vertices on no face.

    glTF requires every NORMAL to be unit length.
    """
    n = vertex_normals(vertices, faces)
    n[np.linalg.norm(n, axis=1) < 0.5] = (0.0, 0.0, 1.0)
    return n


class _Builder:
    """Accumulates buffer views and accessors into one binary buffer."""

    def __init__(self) -> None:
        self.chunks: list[bytes] = []
        self.offset = 0
        self.views: list[dict] = []
        self.accessors: list[dict] = []

    def add(self, array: np.ndarray, kind: str, target: int | None = None,
            minmax: bool = False) -> int:
        data = np.ascontiguousarray(array)
        raw = data.tobytes()
        view = {"buffer": 0, "byteOffset": self.offset, "byteLength": len(raw)}
        if target is not None:
            view["target"] = target
        self.views.append(view)
        pad = (-len(raw)) % 4
        self.chunks.append(raw + b"\x00" * pad)
        self.offset += len(raw) + pad
        count = data.shape[0]
        acc = {
            "bufferView": len(self.views) - 1,
            "componentType": _UINT if data.dtype == np.uint32 else _FLOAT,
            "count": int(count),
            "type": kind,
        }
        if minmax:
            flat = data.reshape(count, -1).astype(np.float64)
            acc["min"] = [float(v) for v in flat.min(axis=0)]
            acc["max"] = [float(v) for v in flat.max(axis=0)]
        self.accessors.append(acc)
        return len(self.accessors) - 1

    def blob(self) -> bytes:
        return b"".join(self.chunks)


def build_glb(anim: MorphAnimation, generator: str = "lipmotion") -> bytes:
    """Encode a :class:`MorphAnimation` as glTF 2.0 binary bytes."""
    mesh = anim.mesh
    v = mesh.vertices.astype(np.float32)
    b = _Builder()
    attributes = {
        "POSITION": b.add(v, "VEC3", _ARRAY_BUFFER, minmax=True),
        "NORMAL": b.add(unit_vertex_normals(mesh.vertices, mesh.faces), "VEC3", _ARRAY_BUFFER),
    }
    if mesh.vertex_colors is not None:
        attributes["COLOR_0"] = b.add(
            np.clip(mesh.vertex_colors, 0.0, 1.0).astype(np.float32), "VEC3", _ARRAY_BUFFER
        )
    indices = b.add(mesh.faces.astype(np.uint32).reshape(-1), "SCALAR", _ELEMENT_ARRAY_BUFFER)
    targets = [
        {"POSITION": b.add(t.astype(np.float32), "VEC3", _ARRAY_BUFFER, minmax=True)}
        for t in anim.targets
    ]
    times = b.add(anim.times.astype(np.float32), "SCALAR", minmax=True)
    weights = b.add(anim.weights.astype(np.float32).reshape(-1), "SCALAR")
    n_targets = len(anim.target_names)
    nodes: list[dict] = [{"mesh": 0, "name": "face"}]
    samplers = [{"input": times, "output": weights, "interpolation": "LINEAR"}]
    channels = [{"sampler": 0, "target": {"node": 0, "path": "weights"}}]
    if anim.rotations is not None:
        pivot = [float(x) for x in np.asarray(anim.pivot, dtype=np.float64)]
        nodes = [{"mesh": 0, "name": "face", "translation": [-x for x in pivot]},
                 {"name": "head", "translation": pivot, "children": [0]}]
        rotations = b.add(np.asarray(anim.rotations, np.float32).reshape(-1, 4), "VEC4")
        samplers.append({"input": times, "output": rotations, "interpolation": "LINEAR"})
        channels.append({"sampler": 1, "target": {"node": 1, "path": "rotation"}})
    gltf = {
        "asset": {"version": "2.0", "generator": generator},
        "scene": 0,
        "scenes": [{"nodes": [len(nodes) - 1]}],
        "nodes": nodes,
        "materials": [{
            "name": "skin",
            "pbrMetallicRoughness": {"baseColorFactor": [1.0, 1.0, 1.0, 1.0] if "COLOR_0" in
                                     attributes else [0.8, 0.6, 0.5, 1.0],
                                     "metallicFactor": 0.0, "roughnessFactor": 0.6},
        }],
        "meshes": [{
            "name": mesh.name,
            "primitives": [{"attributes": attributes, "indices": indices, "material": 0,
                            "mode": 4, "targets": targets}],
            "weights": [0.0] * n_targets,
            "extras": {"targetNames": list(anim.target_names)},
        }],
        "animations": [{"name": "speech", "samplers": samplers, "channels": channels}],
        "accessors": b.accessors,
        "bufferViews": b.views,
        "buffers": [{"byteLength": b.offset}],
    }
    js = json.dumps(gltf, separators=(",", ":")).encode("utf-8")
    js += b" " * ((-len(js)) % 4)
    binary = b.blob()
    total = 12 + 8 + len(js) + 8 + len(binary)
    return b"".join([
        struct.pack("<4sII", b"glTF", 2, total),
        struct.pack("<I4s", len(js), b"JSON"), js,
        struct.pack("<I4s", len(binary), b"BIN\x00"), binary,
    ])


def write_glb(anim: MorphAnimation, path: str | os.PathLike) -> None:
    """Write a :class:`MorphAnimation` as .glb, atomically."""
    data = build_glb(anim)
    with atomic_output(path) as tmp:
        tmp.write_bytes(data)


def rig_animation(rig, track: ControlTrack, face=None, life=None) -> MorphAnimation:
    """The morph-target animation of a fitted rig driven by a control track.

    Parameters
    ----------
    rig : lipmotion.face.rig.Rig
        The fitted lip model (its mesh, muscle fields and jaw).
    track : ControlTrack
        What to play; its frame times become the animation's key times.
    face : Face, optional
        With ``life``: its blink and gaze shapes become more targets (``eyeBlink_L``,
        ``eyeBlink_R``, ``eyesLookLeft/Right/Up/Down``) and its head pivot the head node's.
    life : LifeTrack, optional
        Blinks, gaze and head motion (:func:`lipmotion.face.life.life_track`).
    """
    if track.n_frames == 0:
        raise LipmotionError("the control track has no frames; nothing to animate")
    mesh = rig.mesh
    if getattr(rig, "rest_closure", 0.0) > 0:  # a mouth open at rest: the base is the closed rest
        import dataclasses

        mesh = dataclasses.replace(mesh, vertices=mesh.vertices + rig.rest_offset)
    jaw_sin, jaw_versin = rig.jaw_fields()
    fields = [rig.field(name) for name in MUSCLE_NAMES] + [jaw_sin, jaw_versin]
    names = TARGET_NAMES
    weights = track_weights(track)
    rotations = pivot = None
    if life is not None and face is not None:
        from scipy.spatial.transform import Rotation


        at = life.at(track.times)
        shaped = [(n, w) for n, w in at.shape_weights().items() if n in face.shapes]
        for name, w in shaped:
            idx, delta = face.shapes[name]
            t = np.zeros((rig.n_vertices, 3))
            t[idx] = delta
            fields.append(t)
            weights = np.column_stack([weights, w])
        names = names + tuple(n for n, _ in shaped)
        a = LifeApplier(face)
        rot = (_rotation(a.left, at.head_pitch) @ _rotation(a.up, at.head_yaw)
               @ _rotation(a.forward, at.head_roll))
        rotations = Rotation.from_matrix(rot).as_quat()  # x, y, z, w as glTF
        pivot = a.pivot
    return MorphAnimation(mesh, names, np.stack(fields).astype(np.float32),
                          track.times, weights, rotations, pivot)


def export_gltf(rig, track: ControlTrack, path: str | os.PathLike, face=None, life=None) -> None:
    """Write the rig's mesh, its morph targets and the track's animation as .glb.

    13 targets (the muscles and the jaw); with ``face`` and ``life`` also the
    blinks and the head's rotation (see :func:`rig_animation`).
    """
    write_glb(rig_animation(rig, track, face, life), path)


@dataclass(frozen=True)
class GltfExporter(Exporter):
    """glTF 2.0 binary: the result's face, 13 morph targets (the muscles and the jaw) and their
    animation; with the result's ``life``, the blinks and the head's rotation too.

    ``fps``: animation keys per second on :func:`lipmotion.controls.frame_times`' grid (None:
    the track's own frames).
    """

    fps: float | None = 30.0

    name: ClassVar[str] = "gltf"
    carries_life: ClassVar[bool] = True
    suffixes: ClassVar[tuple[str, ...]] = (".glb",)
    description: ClassVar[str] = "glTF 2.0 binary: the face, a morph target per muscle, the animation"

    def __post_init__(self) -> None:
        if self.fps is not None:
            object.__setattr__(self, "fps", check_fps(self.fps))

    def write(self, result: LipSyncResult, path: str | os.PathLike) -> Path:
        face = result.face
        if face is None:
            raise LipmotionError("the glTF export needs the face the track drove; build the "
                                 "result with lipmotion.lipsync(), or give LipSyncResult a face")
        track = result.track.resample(self.fps) if self.fps else result.track
        write_glb(rig_animation(face.rig, track, face, result.life), path)
        return Path(path)
