"""The 15 MPEG-4 / Oculus visemes: weights per frame and the visemes-json file."""

from __future__ import annotations

import json

import numpy as np
import pytest

from lipmotion.controls import MUSCLE_NAMES, N_MUSCLES, ControlTrack
from lipmotion.errors import LipmotionError
from lipmotion.export import VISEME_NAMES, LipSyncResult, export, viseme_weights
from lipmotion.face.measures import MouthTrack

FACE = 50.0


def steady(states, seconds=0.3, fps=100):
    """Consecutive steady lip states, ``seconds`` each: (contractions, jaw, gap, width, protrusion)."""
    per = int(round(seconds * fps))
    n = per * len(states)
    t = np.arange(n) / fps
    c = np.zeros((n, N_MUSCLES))
    jaw, gap, width, prot = (np.zeros(n) for _ in range(4))
    for k, (mus, j, g, w, p) in enumerate(states):
        rows = slice(k * per, (k + 1) * per)
        for name, v in mus.items():
            c[rows, MUSCLE_NAMES.index(name)] = v
        jaw[rows], gap[rows], width[rows], prot[rows] = j, g, w, p
    track = ControlTrack(t, c, jaw, n / fps)
    mouth = MouthTrack(t, gap * FACE, width * FACE, prot * FACE, FACE, 0.5, FACE)
    return LipSyncResult(track, mouth, "speech.wav"), per


SILENCE = ({}, 0.0, 0.01, 1.0, 0.0)
CLOSED = ({"orbicularis_oris": 0.3}, 0.5, 0.0, 0.97, 0.01)
OPEN = ({"depressor_labii_inferioris_left": 0.4, "depressor_labii_inferioris_right": 0.4}, 15.0, 0.35, 1.02, 0.0)
ROUNDED = ({"orbicularis_oris": 0.8}, 4.0, 0.06, 0.80, 0.12)
OPEN_ROUND = ({"orbicularis_oris": 0.6}, 10.0, 0.18, 0.86, 0.08)
SPREAD = ({"risorius_left": 0.6, "risorius_right": 0.6}, 3.0, 0.09, 1.10, 0.0)
FV = ({"levator_labii_superioris_left": 0.8, "levator_labii_superioris_right": 0.8}, 2.0, 0.03, 1.02, 0.0)


def test_names_are_the_15_visemes_in_order():
    assert VISEME_NAMES == (
        "sil", "PP", "FF", "TH", "DD", "kk", "CH", "SS", "nn", "RR", "aa", "E", "ih", "oh", "ou",
    )


@pytest.mark.parametrize(
    "state, viseme",
    [(SILENCE, "sil"), (CLOSED, "PP"), (OPEN, "aa"), (ROUNDED, "ou"), (OPEN_ROUND, "oh"),
     (SPREAD, "ih"), (FV, "FF")],
)
def test_the_dominant_viseme_follows_the_lip_posture(state, viseme):
    result, per = steady([SILENCE, state, SILENCE])
    names, w = viseme_weights(result)
    middle = w[per + per // 2]
    assert names[int(np.argmax(middle))] == viseme
    assert middle.max() > 0.5


def test_a_closure_that_relaxes_every_muscle_between_vowels_is_pp_not_sil():
    """A p/b/m shuts the jaw and relaxes the muscles for a few centiseconds: PP, not silence."""
    relaxed_closed = ({}, 0.0, 0.01, 1.0, 0.0)
    result, per = steady([SILENCE, OPEN, relaxed_closed, OPEN, SILENCE], seconds=0.06)
    names, w = viseme_weights(result)
    assert names[int(np.argmax(w[2 * per + per // 2]))] == "PP"
    assert names[int(np.argmax(w[per // 2]))] == "sil"  # rest before the first vowel stays sil


def test_weights_are_a_partition_of_one():
    rng = np.random.default_rng(3)
    n = 300
    t = np.arange(n) / 100
    track = ControlTrack(t, rng.uniform(0, 1, (n, N_MUSCLES)) * (rng.uniform(size=(n, 1)) > 0.3),
                         rng.uniform(0, 20, n), 3.0)
    mouth = MouthTrack(t, rng.uniform(0, 0.5, n) * FACE, rng.uniform(0.7, 1.3, n) * FACE,
                       rng.uniform(-0.05, 0.2, n) * FACE, FACE, 0.5, FACE)
    names, w = viseme_weights(LipSyncResult(track, mouth, "x.wav"))
    assert w.shape == (n, 15)
    assert np.all(w >= 0) and np.all(w <= 1)
    np.testing.assert_allclose(w.sum(axis=1), 1.0, atol=1e-12)


def test_visemes_json_file(tmp_path):
    result, per = steady([SILENCE, CLOSED, OPEN, ROUNDED, SILENCE])
    path = export(result, tmp_path / "speech.visemes.json")
    doc = json.loads(path.read_text())
    assert doc["format"] == "lipmotion-visemes" and doc["version"] == 1
    assert doc["visemes"] == list(VISEME_NAMES)
    assert doc["fps"] == 100.0 and doc["duration"] == 1.5
    frames = doc["frames"]
    assert len(frames) == result.track.n_frames
    for k, f in enumerate(frames):
        assert set(f) == {"time", "weights"}
        assert f["time"] == pytest.approx(k / 100)
        assert len(f["weights"]) == 15
        assert sum(f["weights"]) == pytest.approx(1.0, abs=1e-4)
        assert all(0 <= x <= 1 for x in f["weights"])
    winners = [doc["visemes"][int(np.argmax(frames[i]["weights"]))] for i in (15, 45, 75, 105, 135)]
    assert winners == ["sil", "PP", "aa", "ou", "sil"]


def test_visemes_json_at_another_frame_rate(tmp_path):
    result, _ = steady([SILENCE, OPEN, SILENCE])
    path = export(result, tmp_path / "v.json", format="visemes-json", fps=25)
    doc = json.loads(path.read_text())
    assert doc["fps"] == 25.0
    assert len(doc["frames"]) == int(np.floor(0.9 * 25 + 1e-9)) + 1
    assert [f["time"] for f in doc["frames"][:3]] == [0.0, 0.04, 0.08]
    with pytest.raises(LipmotionError, match="frame rate"):
        export(result, tmp_path / "w.json", format="visemes-json", fps=-1)
    assert not (tmp_path / "w.json").exists()


def test_visemes_need_the_mouth_measures():
    result, _ = steady([OPEN])
    with pytest.raises(LipmotionError, match="mouth"):
        viseme_weights(LipSyncResult(result.track, None))
