"""ARKit blendshape weights from the muscles and jaw, as JSON and as a Live Link Face CSV.

Apple's ARKit describes a face by 52 blendshape coefficients in [0, 1]
(``ARFaceAnchor.BlendShapeLocation``). Epic's Live Link Face app records them as
a CSV that Unreal's LiveLinkFaceImporter and Blender / Maya / MotionBuilder
tools import. lipmotion derives the mouth and jaw coefficients from its control
vector (the paper's 11 muscles and the jaw angle) and the mouth measures of
the driven face: closures press the lips (``mouthPress``), rounded vowels
funnel and pucker them, spread ones stretch and smile, f and v roll the lower
lip in; the eye, brow, cheek, nose and tongue shapes are 0.

Left and right
--------------
ARKit names sides relative to the face ("eyeBlinkRight refers to the face's
right eye", Apple's documentation), and so does lipmotion (``*_left`` is the
subject's left; the meshes' +X). So ``risorius_left`` drives
``mouthStretchLeft``, with no mirroring.

The mapping (contractions are clipped to [0, 1])
------------------------------------------------
=================================  ==============================================
jawOpen                            jaw angle / 25 degrees, clipped to [0, 1]
mouthClose                         jawOpen * lips closed (1 - lip gap / 0.04 face
                                   sizes, clipped), the lips held together while
                                   the jaw is open; 0 without mouth measures
mouthPressLeft / Right             the lips meeting in speech (p, b, m): 0.5 * (1 -
                                   lip opening beyond rest / 0.04 face sizes,
                                   clipped) on speaking frames (``LipState``'s
                                   ``speaking``: active, or a rest under 12 cs
                                   inside speech); 0 without mouth measures
mouthRollLower                     f / v, the lower lip to the upper teeth: the
                                   upper lip raised beyond what the opening raises
                                   it (levator - depressor * 0.25 / 0.45, over
                                   0.35: the articulation's labiodental recipe),
                                   jaw under 6 degrees
mouthPucker, mouthFunnel           orbicularis oris, split by the jaw: funnel =
                                   m * f, pucker = m * (1 - f), f = clip(jaw / 12 deg)
mouthSmileLeft / Right             zygomaticus major left / right
mouthFrownLeft / Right             depressor anguli oris left / right
mouthStretchLeft / Right           risorius left / right
mouthUpperUpLeft / Right           levator labii superioris left / right
mouthLowerDownLeft / Right         depressor labii inferioris left / right
=================================  ==============================================

Order and names
---------------
:data:`ARKIT_NAMES` lists the 52 shapes in the order Live Link Face writes its
CSV columns (Apple's documentation groups them the same way but lists jawLeft
before jawRight and mouthLeft before mouthRight; Live Link Face swaps those
pairs). The JSON uses ARKit's camelCase names, the CSV Live Link Face's
PascalCase ones (the first letter capitalised).

Files
-----
* ``arkit-csv``: exactly Live Link Face's layout: the header
  ``Timecode,BlendShapeCount,EyeBlinkLeft,...,TongueOut,HeadYaw,HeadPitch,
  HeadRoll,LeftEyeYaw,LeftEyePitch,LeftEyeRoll,RightEyeYaw,RightEyePitch,
  RightEyeRoll``, then one row per frame: the timecode ``HH:MM:SS:FF.fff``
  (FF the frame within the second at the recording rate, .fff its fraction),
  ``61``, and the 61 values (the 52 weights, ``EyeBlinkLeft/Right`` from the
  blinks and the ``EyeLook*`` ones from the gaze, then the head's yaw, pitch and roll and
  each eye's yaw, pitch and roll (0) in radians, from the life of
  :mod:`lipmotion.face.life` when the result carries it). Rows start at 00:00:00:00.000. The rate is 60 frames/s by default
  (Live Link Face's default) or 30; Unreal's importer infers which of the two
  from the frame numbers (a clip under half a second at 60 frames/s reads as
  30), so no other rate is offered.
* ``arkit-json``::

    {"format": "lipmotion-arkit", "version": 1, "soundFile": "...",
     "duration": 2.5, "fps": 60.0, "blendShapes": ["eyeBlinkLeft", ...],
     "frames": [{"time": 0.0, "weights": [0.0, ...]}, ...]}
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from ..controls import MUSCLE_NAMES, ControlTrack
from ..errors import LipmotionError
from ..face.measures import MouthTrack
from ..mapping.articulation import COEFFICIENTS, LABIODENTAL_LEVATOR
from ..result import LipSyncResult
from .base import Exporter, LipState, json_document, output_times

#: The 52 ARKit blendshapes (camelCase, as ARKit), in Live Link Face's column order.
ARKIT_NAMES: tuple[str, ...] = (
    "eyeBlinkLeft", "eyeLookDownLeft", "eyeLookInLeft", "eyeLookOutLeft", "eyeLookUpLeft",
    "eyeSquintLeft", "eyeWideLeft",
    "eyeBlinkRight", "eyeLookDownRight", "eyeLookInRight", "eyeLookOutRight", "eyeLookUpRight",
    "eyeSquintRight", "eyeWideRight",
    "jawForward", "jawRight", "jawLeft", "jawOpen",
    "mouthClose", "mouthFunnel", "mouthPucker", "mouthRight", "mouthLeft",
    "mouthSmileLeft", "mouthSmileRight", "mouthFrownLeft", "mouthFrownRight",
    "mouthDimpleLeft", "mouthDimpleRight", "mouthStretchLeft", "mouthStretchRight",
    "mouthRollLower", "mouthRollUpper", "mouthShrugLower", "mouthShrugUpper",
    "mouthPressLeft", "mouthPressRight", "mouthLowerDownLeft", "mouthLowerDownRight",
    "mouthUpperUpLeft", "mouthUpperUpRight",
    "browDownLeft", "browDownRight", "browInnerUp", "browOuterUpLeft", "browOuterUpRight",
    "cheekPuff", "cheekSquintLeft", "cheekSquintRight",
    "noseSneerLeft", "noseSneerRight",
    "tongueOut",
)
N_ARKIT: int = len(ARKIT_NAMES)

#: The eye turn (degrees) that ARKit's eyeLook* shapes call 1.
EYE_LOOK_FULL_DEG = 30.0

#: The head and eye rotation columns Live Link Face writes after the 52 shapes.
HEAD_EYE_NAMES: tuple[str, ...] = (
    "HeadYaw", "HeadPitch", "HeadRoll",
    "LeftEyeYaw", "LeftEyePitch", "LeftEyeRoll",
    "RightEyeYaw", "RightEyePitch", "RightEyeRoll",
)


def pascal_case(name: str) -> str:
    """ARKit's camelCase name as Live Link Face writes it (``jawOpen`` -> ``JawOpen``)."""
    return name[:1].upper() + name[1:]


#: Live Link Face's value columns: 52 shapes (PascalCase) and 9 angles.
LIVE_LINK_FACE_VALUE_NAMES: tuple[str, ...] = tuple(pascal_case(n) for n in ARKIT_NAMES) + HEAD_EYE_NAMES
#: Live Link Face's BlendShapeCount (61).
BLEND_SHAPE_COUNT: int = len(LIVE_LINK_FACE_VALUE_NAMES)
#: Live Link Face's CSV header, column by column.
LIVE_LINK_FACE_HEADER: tuple[str, ...] = ("Timecode", "BlendShapeCount") + LIVE_LINK_FACE_VALUE_NAMES
#: Recording rates Live Link Face uses (and Unreal's importer recognises).
LIVE_LINK_FACE_RATES: tuple[int, ...] = (60, 30)

#: Jaw angle (degrees) that counts as jawOpen = 1.
JAW_OPEN_FULL_DEG: float = 25.0
#: Jaw angle (degrees) from which orbicularis oris reads as a funnel, not a pucker.
FUNNEL_JAW_DEG: float = 12.0
#: Lip gap (over face size) under which the lips count as closed.
CLOSED_GAP: float = 0.04
#: mouthPress at fully closed lips in speech.
PRESS_WEIGHT: float = 0.5
#: Largest jaw angle (degrees) of an f/v (mouthRollLower).
ROLL_LOWER_MAX_JAW_DEG: float = 6.0

#: muscle -> ARKit shape, one to one.
MUSCLE_TO_ARKIT: dict[str, str] = {
    "zygomaticus_major_left": "mouthSmileLeft",
    "zygomaticus_major_right": "mouthSmileRight",
    "depressor_anguli_oris_left": "mouthFrownLeft",
    "depressor_anguli_oris_right": "mouthFrownRight",
    "risorius_left": "mouthStretchLeft",
    "risorius_right": "mouthStretchRight",
    "levator_labii_superioris_left": "mouthUpperUpLeft",
    "levator_labii_superioris_right": "mouthUpperUpRight",
    "depressor_labii_inferioris_left": "mouthLowerDownLeft",
    "depressor_labii_inferioris_right": "mouthLowerDownRight",
}


def arkit_weights(
    track: ControlTrack, mouth: MouthTrack | None = None
) -> tuple[tuple[str, ...], np.ndarray]:
    """ARKit blendshape weights at the track's frames.

    Parameters
    ----------
    track : ControlTrack
        Contractions and jaw angle (degrees).
    mouth : MouthTrack, optional
        Mouth measures of the driven face, for ``mouthClose`` (interpolated to
        the track's times); without them ``mouthClose`` is 0.

    Returns
    -------
    names : tuple of 52 str
        :data:`ARKIT_NAMES`.
    weights : ndarray, shape (T, 52)
        In [0, 1]; the shapes lipmotion has no control for are 0.
    """
    n = track.n_frames
    w = np.zeros((n, N_ARKIT))
    col = {name: i for i, name in enumerate(ARKIT_NAMES)}
    contractions = np.clip(track.contractions, 0.0, 1.0)
    for muscle, shape in MUSCLE_TO_ARKIT.items():
        w[:, col[shape]] = contractions[:, MUSCLE_NAMES.index(muscle)]
    jaw = np.asarray(track.jaw_angle, dtype=np.float64)
    jaw_open = np.clip(jaw / JAW_OPEN_FULL_DEG, 0.0, 1.0)
    w[:, col["jawOpen"]] = jaw_open
    orbicularis = contractions[:, MUSCLE_NAMES.index("orbicularis_oris")]
    funnel_share = np.clip(jaw / FUNNEL_JAW_DEG, 0.0, 1.0)
    w[:, col["mouthFunnel"]] = orbicularis * funnel_share
    w[:, col["mouthPucker"]] = orbicularis * (1.0 - funnel_share)
    c = COEFFICIENTS
    levator = 0.5 * (contractions[:, MUSCLE_NAMES.index("levator_labii_superioris_left")]
                     + contractions[:, MUSCLE_NAMES.index("levator_labii_superioris_right")])
    depressor = 0.5 * (contractions[:, MUSCLE_NAMES.index("depressor_labii_inferioris_left")]
                       + contractions[:, MUSCLE_NAMES.index("depressor_labii_inferioris_right")])
    raised = levator - depressor * c["levator_labii_superioris"] / c["depressor_labii_inferioris"]
    w[:, col["mouthRollLower"]] = (np.clip(raised / LABIODENTAL_LEVATOR, 0.0, 1.0)
                                   * (np.abs(jaw) < ROLL_LOWER_MAX_JAW_DEG))
    if mouth is not None and n and np.asarray(mouth.times).size:
        state = LipState.sample(track, mouth, track.times)
        closed = 1.0 - np.clip(state.opening / CLOSED_GAP, 0.0, 1.0)
        w[:, col["mouthClose"]] = jaw_open * closed
        press = PRESS_WEIGHT * closed * state.speaking
        w[:, col["mouthPressLeft"]] = press
        w[:, col["mouthPressRight"]] = press
    return ARKIT_NAMES, np.clip(w, 0.0, 1.0) + 0.0  # + 0.0: no negative zeros


def _frames(result: LipSyncResult, fps: float | None) -> tuple[np.ndarray, float | None, np.ndarray]:
    times, rate = output_times(result.track, result.duration, fps)
    _, weights = arkit_weights(result.track.at(times), result.mouth)
    shapes, _ = life_columns(result.life, times)
    for name, values in shapes.items():
        weights[:, ARKIT_NAMES.index(name)] = values
    return times, rate, weights


def life_columns(life, times: np.ndarray) -> tuple[dict[str, np.ndarray], np.ndarray]:
    """The blinks, gaze and head angles of a LifeTrack at ``times``, for ARKit's columns.

    Returns ``({"eyeBlinkLeft": w, "eyeBlinkRight": w, "eyeLookOutLeft": w, ...}, angles)``
    with angles [T, 9] in Live Link Face's order (HeadYaw, HeadPitch, HeadRoll, then each
    eye's yaw, pitch and roll, the eyes turning together, roll 0), in radians; without a
    LifeTrack, ``({}, zeros)``. Live Link
    Face's pitch is positive looking down and its roll positive tilting toward
    the subject's right, as :class:`~lipmotion.face.life.LifeTrack`'s.
    """
    t = np.asarray(times, dtype=np.float64)
    angles = np.zeros((t.size, len(HEAD_EYE_NAMES)))
    if life is None:
        return {}, angles
    at = life.at(t)
    angles[:, 0] = np.radians(at.head_yaw)
    angles[:, 1] = np.radians(at.head_pitch)
    angles[:, 2] = np.radians(at.head_roll)
    for eye in (3, 6):  # both eyes turn together
        angles[:, eye] = np.radians(at.gaze_yaw)
        angles[:, eye + 1] = np.radians(at.gaze_pitch)
    shapes = {"eyeBlinkLeft": np.clip(at.blink_left, 0, 1), "eyeBlinkRight": np.clip(at.blink_right, 0, 1)}
    # the gaze as ARKit's eye shapes: toward the subject's left the left eye looks out and
    # the right one in; 1 is a full turn of EYE_LOOK_FULL_DEG
    left = np.clip(at.gaze_yaw / EYE_LOOK_FULL_DEG, 0, 1)
    right = np.clip(-at.gaze_yaw / EYE_LOOK_FULL_DEG, 0, 1)
    up = np.clip(-at.gaze_pitch / EYE_LOOK_FULL_DEG, 0, 1)
    down = np.clip(at.gaze_pitch / EYE_LOOK_FULL_DEG, 0, 1)
    shapes |= {"eyeLookOutLeft": left, "eyeLookInRight": left, "eyeLookInLeft": right,
               "eyeLookOutRight": right, "eyeLookUpLeft": up, "eyeLookUpRight": up,
               "eyeLookDownLeft": down, "eyeLookDownRight": down}
    return shapes, angles


def format_timecode(seconds: float, fps: int) -> str:
    """Live Link Face's timecode ``HH:MM:SS:FF.fff`` for a time in seconds.

    FF is the frame within the second at ``fps`` frames/s and ``.fff`` the
    fraction of a frame (thousandths), as Unreal's importer reads it back:
    t = HH*3600 + MM*60 + SS + FF.fff / fps.
    """
    milliframes = int(round(float(seconds) * fps * 1000.0))
    frames, sub = divmod(milliframes, 1000)
    whole_seconds, ff = divmod(frames, fps)
    hh, rest = divmod(whole_seconds, 3600)
    mm, ss = divmod(rest, 60)
    return f"{hh:02d}:{mm:02d}:{ss:02d}:{ff:02d}.{sub:03d}"


def format_value(value: float) -> str:
    """A CSV value: fixed point, at most 6 decimals, no exponent (``0.0``, ``0.25``)."""
    text = f"{float(value):.6f}".rstrip("0")
    text = text + "0" if text.endswith(".") else text
    return "0.0" if text in ("-0.0", "0.0") else text


@dataclass(frozen=True)
class ArkitCsvExporter(Exporter):
    """ARKit weights as a Live Link Face CSV (see the module docstring).

    Option ``fps``: 60 (default) or 30 frames/s.
    """

    name: ClassVar[str] = "arkit-csv"
    carries_life: ClassVar[bool] = True
    suffixes: ClassVar[tuple[str, ...]] = (".arkit.csv", ".csv")
    description: ClassVar[str] = "ARKit blendshapes as a Live Link Face CSV"

    fps: float = 60

    def __post_init__(self) -> None:
        rate = float(self.fps)
        if not (math.isfinite(rate) and rate.is_integer() and int(rate) in LIVE_LINK_FACE_RATES):
            raise LipmotionError(
                f"a Live Link Face CSV is recorded at 60 or 30 frames/s, got {self.fps}; "
                "use fps=60 or fps=30"
            )

    def render(self, result: LipSyncResult) -> str:
        rate = int(self.fps)
        times, _, weights = _frames(result, rate)
        _, head = life_columns(result.life, times)
        lines = [",".join(LIVE_LINK_FACE_HEADER) + "\n"]
        for t, row, h in zip(times, weights, head, strict=True):
            values = ",".join(format_value(v) for v in row)
            angles = ",".join(format_value(v) for v in h)
            lines.append(f"{format_timecode(t, rate)},{BLEND_SHAPE_COUNT},{values},{angles}\n")
        return "".join(lines)


@dataclass(frozen=True)
class ArkitJsonExporter(Exporter):
    """ARKit weights per frame as JSON (see the module docstring).

    Option ``fps``: output frame rate (frames/s); None keeps the track's frames.
    """

    name: ClassVar[str] = "arkit-json"
    carries_life: ClassVar[bool] = True
    suffixes: ClassVar[tuple[str, ...]] = (".arkit.json",)
    description: ClassVar[str] = "ARKit blendshape weights per frame (JSON)"

    fps: float | None = None

    def render(self, result: LipSyncResult) -> str:
        times, rate, weights = _frames(result, self.fps)
        header = {
            "format": "lipmotion-arkit",
            "version": 1,
            "soundFile": result.absolute_sound_file(),
            "duration": round(result.duration, 6),
            "fps": None if rate is None else round(rate, 6),
            "blendShapes": list(ARKIT_NAMES),
        }
        frames = [
            {"time": round(float(t), 6), "weights": [round(float(v), 6) for v in row]}
            for t, row in zip(times, weights, strict=True)
        ]
        return json_document(header, "frames", frames)
