"""ARKit blendshape weights from the muscles and jaw; arkit-json and the Live Link Face CSV."""

from __future__ import annotations

import csv
import json
import re

import numpy as np
import pytest

from lipmotion.controls import MUSCLE_NAMES, N_MUSCLES, ControlTrack
from lipmotion.errors import LipmotionError
from lipmotion.export import (
    ARKIT_NAMES,
    LIVE_LINK_FACE_HEADER,
    LipSyncResult,
    arkit_weights,
    export,
)
from lipmotion.export.arkit import PRESS_WEIGHT, format_timecode
from lipmotion.face.measures import MouthTrack

FACE = 50.0

# The header row of a Live Link Face recording (Epic's iOS app), column for column.
LLF_HEADER = (
    "Timecode,BlendShapeCount,EyeBlinkLeft,EyeLookDownLeft,EyeLookInLeft,EyeLookOutLeft,"
    "EyeLookUpLeft,EyeSquintLeft,EyeWideLeft,EyeBlinkRight,EyeLookDownRight,EyeLookInRight,"
    "EyeLookOutRight,EyeLookUpRight,EyeSquintRight,EyeWideRight,JawForward,JawRight,JawLeft,"
    "JawOpen,MouthClose,MouthFunnel,MouthPucker,MouthRight,MouthLeft,MouthSmileLeft,"
    "MouthSmileRight,MouthFrownLeft,MouthFrownRight,MouthDimpleLeft,MouthDimpleRight,"
    "MouthStretchLeft,MouthStretchRight,MouthRollLower,MouthRollUpper,MouthShrugLower,"
    "MouthShrugUpper,MouthPressLeft,MouthPressRight,MouthLowerDownLeft,MouthLowerDownRight,"
    "MouthUpperUpLeft,MouthUpperUpRight,BrowDownLeft,BrowDownRight,BrowInnerUp,BrowOuterUpLeft,"
    "BrowOuterUpRight,CheekPuff,CheekSquintLeft,CheekSquintRight,NoseSneerLeft,NoseSneerRight,"
    "TongueOut,HeadYaw,HeadPitch,HeadRoll,LeftEyeYaw,LeftEyePitch,LeftEyeRoll,RightEyeYaw,"
    "RightEyePitch,RightEyeRoll"
)

MAPPED = {
    "jawOpen", "mouthClose", "mouthFunnel", "mouthPucker", "mouthSmileLeft", "mouthSmileRight",
    "mouthFrownLeft", "mouthFrownRight", "mouthStretchLeft", "mouthStretchRight",
    "mouthUpperUpLeft", "mouthUpperUpRight", "mouthLowerDownLeft", "mouthLowerDownRight",
    "mouthPressLeft", "mouthPressRight", "mouthRollLower",
}


def one_frame_track(jaw=0.0, **muscles):
    c = np.zeros((1, N_MUSCLES))
    for name, v in muscles.items():
        c[0, MUSCLE_NAMES.index(name)] = v
    return ControlTrack(np.zeros(1), c, np.array([jaw]), 0.0)


def weight(track, name, mouth=None):
    names, w = arkit_weights(track, mouth)
    return w[0, names.index(name)]


def random_result(seconds=2.0, seed=1):
    rng = np.random.default_rng(seed)
    n = int(seconds * 100) + 1
    t = np.arange(n) / 100
    track = ControlTrack(t, rng.uniform(-0.2, 1.3, (n, N_MUSCLES)), rng.uniform(-2, 40, n), seconds)
    mouth = MouthTrack(t, rng.uniform(0, 0.4, n) * FACE, np.full(n, FACE), np.zeros(n), FACE, 0.5, FACE)
    return LipSyncResult(track, mouth, "speech.wav")


def test_names_are_the_52_arkit_shapes_in_live_link_face_order():
    assert len(ARKIT_NAMES) == 52 == len(set(ARKIT_NAMES))
    assert ",".join(LIVE_LINK_FACE_HEADER) == LLF_HEADER
    assert [n[0].upper() + n[1:] for n in ARKIT_NAMES] == LLF_HEADER.split(",")[2:54]
    assert MAPPED <= set(ARKIT_NAMES)


def test_jaw_open_from_the_jaw_angle():
    assert weight(one_frame_track(jaw=12.5), "jawOpen") == pytest.approx(0.5)
    assert weight(one_frame_track(jaw=40.0), "jawOpen") == 1.0
    assert weight(one_frame_track(jaw=-3.0), "jawOpen") == 0.0


@pytest.mark.parametrize(
    "muscle, shape",
    [("zygomaticus_major_left", "mouthSmileLeft"), ("zygomaticus_major_right", "mouthSmileRight"),
     ("depressor_anguli_oris_left", "mouthFrownLeft"),
     ("depressor_anguli_oris_right", "mouthFrownRight"),
     ("risorius_left", "mouthStretchLeft"), ("risorius_right", "mouthStretchRight"),
     ("levator_labii_superioris_left", "mouthUpperUpLeft"),
     ("levator_labii_superioris_right", "mouthUpperUpRight"),
     ("depressor_labii_inferioris_left", "mouthLowerDownLeft"),
     ("depressor_labii_inferioris_right", "mouthLowerDownRight")],
)
def test_each_muscle_drives_its_shape_on_the_same_side(muscle, shape):
    names, w = arkit_weights(one_frame_track(**{muscle: 0.7}))
    assert w[0, names.index(shape)] == pytest.approx(0.7)
    # an upper lip raised off a shut mouth is also the f/v lip (the lower lip to the teeth)
    also = {"mouthRollLower"} if muscle.startswith("levator") else set()
    others = [n for n in names if n != shape and n not in also]
    assert all(w[0, names.index(n)] == 0 for n in others)


def _mouth(gap_norm, n=1, rest_gap_norm=0.0):
    t = np.arange(n) / 100
    return MouthTrack(t, np.full(n, gap_norm * FACE), np.full(n, FACE), np.zeros(n), FACE,
                      rest_gap_norm * FACE, FACE)


def test_closures_press_the_lips_and_fv_rolls_the_lower_lip_in():
    """The ARKit table of the lip shapes: p/b/m -> mouthPress (+ mouthClose with the jaw open),
    f/v -> mouthRollLower, rounded -> mouthFunnel/mouthPucker, spread -> mouthStretch/mouthSmile."""
    # a closure inside speech: the lips meet, every muscle relaxed for 6 cs between two vowels
    n = 40
    t = np.arange(n) / 100
    c = np.zeros((n, N_MUSCLES))
    c[:, MUSCLE_NAMES.index("depressor_labii_inferioris_left")] = 0.3
    c[:, MUSCLE_NAMES.index("depressor_labii_inferioris_right")] = 0.3
    jaw = np.full(n, 8.0)
    c[17:23], jaw[17:23] = 0.0, 0.0
    gap = np.full(n, 0.3)
    gap[17:23] = 0.0
    mouth = MouthTrack(t, gap * FACE, np.full(n, FACE), np.zeros(n), FACE, 0.0, FACE)
    names, w = arkit_weights(ControlTrack(t, c, jaw, 0.4), mouth)
    press = w[:, names.index("mouthPressLeft")]
    assert press[20] == pytest.approx(PRESS_WEIGHT) and press[5] == 0.0
    assert np.array_equal(press, w[:, names.index("mouthPressRight")])
    # rest at the start of a recording presses nothing
    idle = arkit_weights(one_frame_track(), _mouth(0.0))[1]
    assert idle[0, names.index("mouthPressLeft")] == 0.0
    fv = one_frame_track(jaw=2.0, levator_labii_superioris_left=0.4,
                         levator_labii_superioris_right=0.4)
    assert weight(fv, "mouthRollLower") == 1.0
    vowel = one_frame_track(jaw=10.0, levator_labii_superioris_left=0.15,
                            levator_labii_superioris_right=0.15,
                            depressor_labii_inferioris_left=0.27,
                            depressor_labii_inferioris_right=0.27)
    assert weight(vowel, "mouthRollLower") == 0.0  # an open vowel raises both lips: no f/v
    rounded = one_frame_track(jaw=4.0, orbicularis_oris=0.8)
    assert weight(rounded, "mouthPucker") + weight(rounded, "mouthFunnel") == pytest.approx(0.8)
    spread = one_frame_track(jaw=3.0, risorius_left=0.5, risorius_right=0.5,
                             zygomaticus_major_left=0.15, zygomaticus_major_right=0.15)
    assert weight(spread, "mouthStretchLeft") == 0.5 and weight(spread, "mouthSmileRight") == 0.15


def test_orbicularis_is_a_pucker_when_closed_and_a_funnel_when_open():
    closed = one_frame_track(jaw=0.0, orbicularis_oris=0.8)
    assert weight(closed, "mouthPucker") == pytest.approx(0.8)
    assert weight(closed, "mouthFunnel") == 0.0
    wide = one_frame_track(jaw=20.0, orbicularis_oris=0.8)
    assert weight(wide, "mouthFunnel") == pytest.approx(0.8)
    assert weight(wide, "mouthPucker") == 0.0


def test_mouth_close_needs_lips_together_with_an_open_jaw():
    track = one_frame_track(jaw=10.0, orbicularis_oris=0.5)
    lips_together = MouthTrack(np.zeros(1), np.zeros(1), np.full(1, FACE), np.zeros(1), FACE, 0.5, FACE)
    lips_apart = MouthTrack(np.zeros(1), np.full(1, 0.2 * FACE), np.full(1, FACE), np.zeros(1), FACE, 0.5, FACE)
    assert weight(track, "mouthClose", lips_together) == pytest.approx(0.4)  # = jawOpen
    assert weight(track, "mouthClose", lips_apart) == 0.0
    assert weight(track, "mouthClose") == 0.0  # no mouth measures


def test_weights_in_unit_range_and_unmapped_shapes_zero():
    result = random_result()
    names, w = arkit_weights(result.track, result.mouth)
    assert w.shape == (result.track.n_frames, 52)
    assert np.all(w >= 0) and np.all(w <= 1)
    unmapped = [i for i, n in enumerate(names) if n not in MAPPED]
    assert np.all(w[:, unmapped] == 0)
    assert w[:, [names.index(n) for n in MAPPED]].max() > 0.9


TIMECODE = re.compile(r"^(\d\d):(\d\d):(\d\d):(\d\d)\.(\d{3})$")


def parse_timecode(text, fps):
    h, m, s, ff, sub = (int(g) for g in TIMECODE.match(text).groups())
    return h * 3600 + m * 60 + s + (ff + sub / 1000) / fps, ff


@pytest.mark.parametrize("fps", [60, 30])
def test_live_link_face_csv(tmp_path, fps):
    result = random_result(seconds=2.0)
    path = export(result, tmp_path / "take.arkit.csv", fps=fps)
    text = path.read_text()
    assert "\r" not in text
    rows = list(csv.reader(text.splitlines()))
    assert ",".join(rows[0]) == LLF_HEADER
    body = rows[1:]
    assert len(body) == 2 * fps + 1
    names, w = arkit_weights(result.track.at(np.arange(len(body)) / fps), result.mouth)
    for k, row in enumerate(body):
        assert len(row) == 63
        assert TIMECODE.match(row[0]), row[0]
        seconds, ff = parse_timecode(row[0], fps)
        assert seconds == pytest.approx(k / fps, abs=1e-9) and ff < fps
        assert row[1] == "61"
        values = [float(v) for v in row[2:]]
        assert all(0 <= v <= 1 for v in values[:52])
        assert values[52:] == [0.0] * 9
        np.testing.assert_allclose(values[:52], w[k], atol=5e-7)
    assert body[0][0] == "00:00:00:00.000"
    assert body[fps][0] == "00:00:01:00.000"


def test_csv_rate_must_be_a_live_link_face_rate(tmp_path):
    with pytest.raises(LipmotionError, match="60 or 30"):
        export(random_result(), tmp_path / "x.arkit.csv", fps=24)
    assert not (tmp_path / "x.arkit.csv").exists()


def test_timecode_format():
    assert format_timecode(0.0, 60) == "00:00:00:00.000"
    assert format_timecode(3723.5, 60) == "01:02:03:30.000"
    assert format_timecode(1.0 / 120, 60) == "00:00:00:00.500"
    assert format_timecode(59.999, 30) == "00:00:59:29.970"


def test_arkit_json(tmp_path):
    result = random_result(seconds=1.0)
    doc = json.loads(export(result, tmp_path / "w.arkit.json").read_text())
    assert doc["format"] == "lipmotion-arkit" and doc["version"] == 1
    assert doc["blendShapes"] == list(ARKIT_NAMES)
    assert doc["fps"] == 100.0
    assert len(doc["frames"]) == result.track.n_frames
    _, w = arkit_weights(result.track, result.mouth)
    for k, f in enumerate(doc["frames"]):
        assert f["time"] == pytest.approx(k / 100)
        np.testing.assert_allclose(f["weights"], w[k], atol=1e-6)
    doc60 = json.loads(export(result, tmp_path / "x.json", format="arkit-json", fps=60).read_text())
    assert doc60["fps"] == 60.0 and len(doc60["frames"]) == 61
