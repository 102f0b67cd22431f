"""``lipmotion analyze``: track CSV/JSON columns, frame rates, modes, profiles, bad input."""

from __future__ import annotations

import csv
import json

import espeak_corpus
import numpy as np
import pytest

from lipmotion.cli import main
from lipmotion.controls import MUSCLE_NAMES
from lipmotion.export.track import TRACK_COLUMNS

from .conftest import write_closed_mouth_model

COLUMNS = ["time", *MUSCLE_NAMES, "jaw_angle", "lip_gap", "mouth_width", "lip_protrusion"]


@pytest.fixture(scope="module")
def wav(tmp_path_factory):
    d = tmp_path_factory.mktemp("speech")
    s, rate, _ = espeak_corpus.synthesize_fresh("Papa made a map.", voice="en-us+m6")
    pad = np.zeros(int(0.3 * rate))
    path = d / "speech.wav"
    espeak_corpus.write_wav(path, np.concatenate([pad, s, pad]), rate)
    return path


def read_csv(path):
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    return rows[0], np.array(rows[1:], dtype=float)


def test_csv_columns_and_frames(tmp_path, wav, capsys):
    out = tmp_path / "track.csv"
    assert main(["analyze", str(wav), "-o", str(out)]) == 0
    header, data = read_csv(out)
    assert header == COLUMNS == list(TRACK_COLUMNS)
    import soundfile as sf

    duration = sf.info(str(wav)).duration
    assert data.shape[0] == int(np.floor(duration * 30 + 1e-9)) + 1
    np.testing.assert_allclose(data[:, 0], np.arange(data.shape[0]) / 30, atol=1e-6)
    jaw = data[:, header.index("jaw_angle")]
    gap = data[:, header.index("lip_gap")]
    assert jaw[0] == 0 and jaw.max() > 3
    assert np.corrcoef(jaw, gap)[0, 1] > 0.9  # the mouth measures follow the controls
    assert np.all(data[:, 1:12] >= 0)
    assert "wrote" in capsys.readouterr().out


def test_json_at_100_fps_causal(tmp_path, wav):
    out = tmp_path / "track.json"
    assert main(["analyze", str(wav), "-o", str(out), "--fps", "100", "--mode", "causal"]) == 0
    doc = json.loads(out.read_text())
    assert doc["format"] == "lipmotion-track" and doc["fps"] == 100
    assert doc["columns"] == COLUMNS
    frames = np.array(doc["frames"])
    assert frames.shape[1] == len(COLUMNS)
    np.testing.assert_allclose(np.diff(frames[:, 0]), 0.01, atol=1e-6)
    assert doc["face"]["face_size"] > 0


def test_profile_option(tmp_path, wav):
    prof = tmp_path / "p.json"
    prof.write_text('{"format": "lipmotion-profile", "version": 1, "gains": {"open": 0.5}}')
    a, b = tmp_path / "a.csv", tmp_path / "b.csv"
    assert main(["analyze", str(wav), "-o", str(a)]) == 0
    assert main(["analyze", str(wav), "-o", str(b), "--profile", str(prof)]) == 0
    ja = read_csv(a)[1][:, 12]
    jb = read_csv(b)[1][:, 12]
    assert jb.max() < 0.8 * ja.max()


def test_model_option_takes_a_model_file_or_a_folder(tmp_path, wav):
    folder = write_closed_mouth_model(tmp_path / "m", "offline")
    a, b, c = tmp_path / "a.csv", tmp_path / "b.csv", tmp_path / "c.csv"
    assert main(["analyze", str(wav), "-o", str(a)]) == 0
    assert main(["analyze", str(wav), "-o", str(b), "--model", str(folder)]) == 0
    assert main(["analyze", str(wav), "-o", str(c), "--model", str(folder / "offline_model.json")]) == 0
    ja, jb = read_csv(a)[1][:, 12], read_csv(b)[1][:, 12]
    assert ja.max() > 3.0 and jb.max() < 0.1 * ja.max()
    assert b.read_text() == c.read_text()


def test_other_formats_come_from_the_registry(tmp_path, wav):
    out = tmp_path / "cues.tsv"
    assert main(["analyze", str(wav), "-o", str(out), "-f", "rhubarb-tsv"]) == 0
    assert out.read_text().strip()


@pytest.mark.parametrize("make_args, message", [
    (lambda d, w: ["analyze", str(d / "missing.wav"), "-o", str(d / "t.csv")], "missing.wav"),
    (lambda d, w: ["analyze", str(d / "not_audio.wav"), "-o", str(d / "t.csv")], "not_audio.wav"),
    (lambda d, w: ["analyze", str(w), "-o", str(d / "t.csv"), "--fps", "0"], "--fps"),
    (lambda d, w: ["analyze", str(w), "-o", str(d / "no_dir" / "t.csv")], "no_dir"),
    (lambda d, w: ["analyze", str(w), "-o", str(d / "t.csv"), "--profile", str(d / "nope.json")],
     "nope.json"),
    (lambda d, w: ["analyze", str(w), "-o", str(d / "t.csv"), "--model", str(d / "none.json")],
     "none.json: no such model"),
    (lambda d, w: ["analyze", str(w), "-o", str(d / "t.csv"), "--model", str(d / "not_audio.wav")],
     "not valid JSON"),
    (lambda d, w: ["analyze", str(w), "-o", str(d / "t.csv"), "--model", str(d / "profile.json")],
     "not a valid lipmotion frame model"),
    (lambda d, w: ["analyze", str(w), "-o", str(d / "t.csv"), "--model", str(d)],
     "holds no offline_model.json"),
])
def test_bad_input_is_one_line_exit_1(tmp_path, wav, capsys, make_args, message):
    (tmp_path / "not_audio.wav").write_text("this is not audio\n")
    (tmp_path / "profile.json").write_text('{"format": "lipmotion-profile", "version": 1}')
    assert main(make_args(tmp_path, wav)) == 1
    err = capsys.readouterr().err.strip()
    assert message in err and "\n" not in err and "Traceback" not in err
    assert not (tmp_path / "t.csv").exists()
