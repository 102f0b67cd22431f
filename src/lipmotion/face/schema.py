"""Schemas (pydantic) of the face's input files: landmarks and rigs.

:func:`lipmotion.io.read_json` parses a file against one of them, so types,
finite numbers, physical ranges, size and nesting are checked before the
readers in :mod:`~lipmotion.face.landmarks` and :mod:`~lipmotion.face.rig`
build anything (they still check what depends on the mesh: indices, vertex
counts). Keys not named here are kept, for the readers and for newer files.
"""

import math
from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field, field_validator, model_validator

#: Largest coordinate accepted in a face file, mesh units (a mesh in micrometres fits).
MAX_COORDINATE = 1e9

Coordinate = Annotated[float, Field(ge=-MAX_COORDINATE, le=MAX_COORDINATE, allow_inf_nan=False)]
Vec3 = Annotated[list[Coordinate], Field(min_length=3, max_length=3)]
Index = Annotated[int, Field(ge=0, le=2**31 - 1)]
Length = Annotated[float, Field(gt=0, le=MAX_COORDINATE, allow_inf_nan=False)]
# a depth limit may be Infinity (no limit)
Depth = Annotated[float, Field(ge=0, allow_inf_nan=True)]
LOOSE = ConfigDict(strict=True, extra="allow")


def _coordinate(x) -> bool:
    """A finite number within +-MAX_COORDINATE (an int too large for a float is not one)."""
    if isinstance(x, bool) or not isinstance(x, int | float):
        return False
    return abs(x) <= MAX_COORDINATE and (isinstance(x, int) or math.isfinite(x))


class LandmarksSchema(BaseModel):
    """A landmark file: each landmark a vertex index or an [x, y, z] point; the face's axes."""

    model_config = LOOSE
    landmarks: dict[str, Any]  # each checked by _points (a union would name its members in errors)
    up: Vec3 | None = None
    forward: Vec3 | None = None
    subject_left: Vec3 | None = None

    @field_validator("landmarks")
    @classmethod
    def _points(cls, values: dict) -> dict:
        for name, v in values.items():
            index = isinstance(v, int) and 0 <= v < 2**31
            point = isinstance(v, list) and len(v) == 3 and all(_coordinate(x) for x in v)
            if not (index or point):
                raise ValueError(f"landmark {name!r} must be a vertex index (0 or more) or an "
                                 f"[x, y, z] point of finite coordinates within +-{MAX_COORDINATE:g}")
        return values


#: A contraction of 1 moves the skin by about ``strength``; beyond this many face sizes it is no face.
MAX_STRENGTH_FACE_SIZES = 10.0
#: Largest sphincter protrusion (forward push per unit of inward pull; the fitted one is 0.45).
MAX_PROTRUSION = 10.0


class MuscleSchema(BaseModel):
    """One muscle of a rig: a linear muscle or the sphincter (fields as ``lipmotion rig`` writes)."""

    model_config = LOOSE
    kind: Literal["linear", "sphincter"] | None = None
    strength: Annotated[float, Field(ge=0, allow_inf_nan=False)] | None = None
    protrusion: Annotated[float, Field(ge=-MAX_PROTRUSION, le=MAX_PROTRUSION,
                                       allow_inf_nan=False)] | None = None
    attachment: Vec3 | None = None
    insertion: Vec3 | None = None
    centre: Vec3 | None = None
    axis_x: Vec3 | None = None
    axis_y: Vec3 | None = None
    forward: Vec3 | None = None
    outward: Vec3 | None = None
    zone_angle_deg: Annotated[float, Field(gt=0, le=180, allow_inf_nan=False)] | None = None
    start_radius: Length | None = None
    end_radius: Length | None = None
    semi_x: Length | None = None
    semi_y: Length | None = None
    core_radius: Length | None = None
    curvature: Annotated[float, Field(ge=-MAX_COORDINATE, le=MAX_COORDINATE,
                                      allow_inf_nan=False)] | None = None
    depth_start: Depth | None = None
    depth_end: Depth | None = None


class RigMeshSchema(BaseModel):
    model_config = LOOSE
    n_vertices: Index


class RigSchema(BaseModel):
    """A rig file (``lipmotion rig``, possibly edited)."""

    model_config = LOOSE
    format: str
    version: int
    mesh: RigMeshSchema
    face_size: Length
    landmarks: LandmarksSchema
    muscles: dict[str, MuscleSchema]

    @model_validator(mode="after")
    def _strengths(self):
        limit = MAX_STRENGTH_FACE_SIZES * self.face_size
        for name, m in self.muscles.items():
            if m.strength is not None and m.strength > limit:
                raise ValueError(f"muscles.{name}.strength {m.strength:g} is more than "
                                 f"{MAX_STRENGTH_FACE_SIZES:g} face sizes ({limit:.4g})")
        return self
