"""Face landmarks: the few points the rig is fitted from.

The landmark file format is the one of ``shared/meshes/README.md``::

    {"up": [0,1,0], "forward": [0,0,1], "subject_left": [1,0,0],
     "landmarks": {"mouth_corner_right": i, "mouth_corner_left": i,
                   "upper_lip_outer": i, "lower_lip_outer": i,
                   "upper_lip_inner": i, "lower_lip_inner": i,
                   "chin": i, "nose_tip": i}}

Values are 0-based vertex indices; a 3-D point ``[x, y, z]`` is accepted too
(it is snapped to the nearest vertex for the measures, kept as given for the rig).
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import LipmotionError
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

    def to_json_dict(self) -> dict:
        return {
            "up": self.up.tolist(),
            "forward": self.forward.tolist(),
            "subject_left": self.subject_left.tolist(),
            "landmarks": {n: int(self.indices[n]) for n in LANDMARK_NAMES},
        }


def load_landmarks(path: str | os.PathLike, mesh: Mesh) -> Landmarks:
    """Read a landmark JSON file (format in the module docstring) for ``mesh``."""
    p = Path(path)
    if not p.is_file():
        raise LipmotionError(f"{p}: no such landmark file; check the path")
    try:
        data = json.loads(p.read_text(encoding="utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise LipmotionError(f"{p}: not valid JSON ({exc}); expected a landmark file") from None
    if not isinstance(data, dict) or not isinstance(data.get("landmarks"), dict):
        raise LipmotionError(f"{p}: expected a JSON object with a \"landmarks\" object")
    return Landmarks.from_values(
        mesh,
        data["landmarks"],
        data.get("up", (0.0, 1.0, 0.0)),
        data.get("forward", (0.0, 0.0, 1.0)),
        data.get("subject_left", (1.0, 0.0, 0.0)),
        source=str(p),
    )


def save_landmarks(landmarks: Landmarks, path: str | os.PathLike) -> None:
    """Write landmarks as JSON (vertex indices), atomically."""
    from ..io import atomic_output

    with atomic_output(path) as tmp:
        tmp.write_text(json.dumps(landmarks.to_json_dict(), indent=2) + "\n", encoding="utf-8")
