"""Schemas (pydantic) of the mapping's input files: the frame model and the speaker profile.

:func:`lipmotion.io.read_json` parses a file against one of them: types, shapes,
finite numbers and physical ranges are checked before anything is built, and
a problem is one line naming the file and the field. Imported only when such
a file is read (pydantic takes ~0.1 s to import).
"""

import dataclasses
from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field, create_model, model_validator

from ..controls import CONTROL_NAMES
from ..features import N_FORMANTS
from .model import MAX_CONTEXT_FRAMES, TARGET_NAMES, LevelParams

Finite = Annotated[float, Field(allow_inf_nan=False)]
Positive = Annotated[float, Field(gt=0, allow_inf_nan=False)]
Frames = Annotated[int, Field(ge=0, le=MAX_CONTEXT_FRAMES)]
STRICT = ConfigDict(strict=True, extra="forbid")

#: The loudness normaliser's settings: any of LevelParams' fields, finite numbers.
LevelSchema = create_model(
    "LevelSchema", __config__=STRICT,
    **{f.name: (Finite | None, None) for f in dataclasses.fields(LevelParams)},
)

_STEMS = {n.replace("_left", "").replace("_right", "") for n in CONTROL_NAMES}
LeadName = Literal[tuple(sorted(set(CONTROL_NAMES) | _STEMS))]


class DynamicsSchema(BaseModel):
    """A model's ``dynamics``: look-ahead, time scale of the muscles, loudness settings."""

    model_config = STRICT
    anticipation_frames: Frames = 0
    anticipation_frames_by_muscle: dict[LeadName, Frames] = {}
    time_scale: Annotated[float, Field(gt=0, le=100, allow_inf_nan=False)] = 1.0
    level: LevelSchema | None = None


class FrameModelSchema(BaseModel):
    """A frame model file (``lipmotion train``, ``tools/train_mapping.py``); other top-level keys
    are kept."""

    model_config = ConfigDict(strict=True, extra="allow")
    format: Literal["lipmotion-frame-model"]
    version: Literal[1] = 1
    past: Frames
    ahead: Frames
    order: Annotated[int, Field(ge=1, le=64)]
    frame_rate: Annotated[float, Field(ge=10, le=1000, allow_inf_nan=False)]
    targets: list[Literal[TARGET_NAMES]] = list(TARGET_NAMES)
    in_mean: list[Finite]
    in_std: list[Positive]
    w1: list[list[Finite]]
    b1: list[Finite]
    w2: list[list[Finite]]
    b2: list[Finite]
    lpcc_mean: list[Finite]
    vowel_prototypes: dict[Literal["a", "e", "i", "o", "u"], list[Finite]] = {}
    dynamics: DynamicsSchema = DynamicsSchema()
    meta: dict[str, Any] = {}
    level_inputs: Literal[2, 3] = 2
    formant_pre_emphasis_hz: Annotated[float, Field(ge=0, lt=1000, allow_inf_nan=False)] = 0.0

    @model_validator(mode="after")
    def _shapes(self):
        n_in = (self.past + self.ahead + 1) * (self.level_inputs + self.order + N_FORMANTS)
        hidden = len(self.b1)
        if hidden == 0:
            raise ValueError("b1 is empty: the network has no hidden units")
        # a model trained before the labiodental output has the first four outputs
        n_out = len(self.b2) if len(self.b2) == len(TARGET_NAMES) - 1 else len(TARGET_NAMES)
        want = {"in_mean": (len(self.in_mean), n_in), "in_std": (len(self.in_std), n_in),
                "w1": (len(self.w1), n_in), "w2": (len(self.w2), hidden),
                "b2": (len(self.b2), n_out), "lpcc_mean": (len(self.lpcc_mean), self.order)}
        for name, (got, n) in want.items():
            if got != n:
                raise ValueError(f"{name} has {got} values, the model's sizes need {n}")
        for name, rows, n in (("w1", self.w1, hidden), ("w2", self.w2, n_out)):
            bad = next((i for i, r in enumerate(rows) if len(r) != n), None)
            if bad is not None:
                raise ValueError(f"{name} row {bad} has {len(rows[bad])} values, not {n}")
        for v, proto in self.vowel_prototypes.items():
            if len(proto) != self.order:
                raise ValueError(f"vowel_prototypes.{v} has {len(proto)} values, not {self.order}")
        return self


class ProfileLevelSchema(BaseModel):
    model_config = ConfigDict(strict=True, extra="allow")
    speech_db: Finite | None = None
    noise_floor_db: Finite | None = None


class ProfileCepstrumSchema(BaseModel):
    model_config = ConfigDict(strict=True, extra="allow")
    mean: Annotated[list[Finite], Field(max_length=64)] | None = None
    scale: Annotated[list[Finite], Field(max_length=64)] | None = None


class ProfileSchema(BaseModel):
    """A speaker profile (``lipmotion calibrate``): types and finite numbers; the ranges and
    lengths are :meth:`~lipmotion.mapping.profile.Profile.from_dict`'s."""

    model_config = ConfigDict(strict=True, extra="allow")
    format: str
    version: int
    name: str = ""
    level: ProfileLevelSchema = ProfileLevelSchema()
    cepstrum: ProfileCepstrumSchema = ProfileCepstrumSchema()
    gains: dict[str, Finite] = {}
    jaw_max_deg: Finite | None = None
    vowels: dict[str, Any] = {}
