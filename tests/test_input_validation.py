"""Every JSON input (model, rig, profile, landmarks) is checked against its schema: a tampered,
deeply nested or huge file is one line naming the file and the field, never a traceback."""

from __future__ import annotations

import copy
import json
from importlib import resources

import pytest

from lipmotion.cli import main
from lipmotion.errors import LipmotionError
from lipmotion.face.head import write_head
from lipmotion.face.rig import load_face
from lipmotion.mapping import load_profile
from lipmotion.mapping.model import load_model


def shipped_model() -> dict:
    text = resources.files("lipmotion.mapping").joinpath("data", "offline_model.json").read_text()
    return json.loads(text)


def _set(d: dict, path: str, value):
    keys = path.split(".")
    for k in keys[:-1]:
        d = d[int(k)] if isinstance(d, list) else d[k]
    last = keys[-1]
    if value is _DELETE:
        del d[last]
    elif isinstance(d, list):
        d[int(last)] = value
    else:
        d[last] = value


_DELETE = object()

TAMPERED_MODELS = [
    ("w1", lambda d: d["w1"].pop(), "w1 has 233 values"),
    ("w1 row", lambda d: d["w1"][3].pop(), "w1 row 3 has 55 values"),  # 56 hidden units
    ("w2 shape", lambda d: d.__setitem__("w2", [r[:3] for r in d["w2"]]), "w2 row 0"),
    ("b2", lambda d: d["b2"].extend([0.0, 0.0]), "b2 has "),  # 6 or 7 values: no model has either
    ("in_std 0", lambda d: _set(d, "in_std.0", 0.0), "in_std.0: input should be greater than 0"),
    ("unknown dynamics key", lambda d: _set(d, "dynamics.attack", 1), "dynamics.attack"),
    ("unknown level key", lambda d: _set(d, "dynamics.level.gain", 1), "dynamics.level.gain"),
    ("frame_rate 0", lambda d: _set(d, "frame_rate", 0), "frame_rate"),
    ("frame_rate string", lambda d: _set(d, "frame_rate", "100"), "frame_rate"),
    ("anticipation 1e8", lambda d: _set(d, "dynamics.anticipation_frames", 10**8),
     "dynamics.anticipation_frames"),
    ("anticipation by muscle", lambda d: _set(d, "dynamics.anticipation_frames_by_muscle.jaw", 3),
     "anticipation_frames_by_muscle.jaw"),
    ("time_scale 0", lambda d: _set(d, "dynamics.time_scale", 0), "dynamics.time_scale"),
    ("time_scale < 0", lambda d: _set(d, "dynamics.time_scale", -1.0), "dynamics.time_scale"),
    ("Inf weight", lambda d: _set(d, "w2.0.0", float("inf")), "w2.0.0: input should be a finite"),
    ("NaN weight", lambda d: _set(d, "b1.0", float("nan")), "b1.0: input should be a finite"),
    ("past huge", lambda d: _set(d, "past", 10**6), "past"),
    ("order 0", lambda d: _set(d, "order", 0), "order"),
    ("level_inputs 4", lambda d: _set(d, "level_inputs", 4), "level_inputs"),
    ("bool past", lambda d: _set(d, "past", True), "past"),
    ("missing w1", lambda d: _set(d, "w1", _DELETE), "w1: field required"),
    ("vowel prototype", lambda d: d["vowel_prototypes"]["a"].pop(), "vowel_prototypes.a"),
    ("pre-emphasis", lambda d: _set(d, "formant_pre_emphasis_hz", 5000.0), "formant_pre_emphasis_hz"),
]


@pytest.mark.parametrize("name,tamper,needle", TAMPERED_MODELS, ids=[t[0] for t in TAMPERED_MODELS])
def test_tampered_models_are_one_line_naming_the_field(tmp_path, name, tamper, needle):
    d = copy.deepcopy(shipped_model())
    tamper(d)
    path = tmp_path / "m.json"
    path.write_text(json.dumps(d))
    with pytest.raises(LipmotionError) as info:
        load_model(path)
    message = str(info.value)
    assert str(path) in message and needle in message and "\n" not in message, message


def test_the_shipped_models_pass_their_schema():
    for name in ("offline_model.json", "default_model.json"):
        path = resources.files("lipmotion.mapping").joinpath("data", name)
        assert load_model(str(path)).frame_rate > 0


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    """A head with its landmarks, its rig and a profile, all valid."""
    d = tmp_path_factory.mktemp("files")
    mesh, lm, _ = write_head(d / "head.obj", resolution=800)
    face = load_face(mesh, lm)
    face.rig.save(d / "rig.json")
    (d / "profile.json").write_text(json.dumps({"format": "lipmotion-profile", "version": 1,
                                                "name": "me", "gains": {"open": 1.2}}))
    return {"mesh": mesh, "landmarks": lm, "rig": d / "rig.json", "profile": d / "profile.json"}


def _load(kind: str, path, files):
    if kind == "landmarks":
        return load_face(files["mesh"], path)
    if kind == "rig":
        return load_face(files["mesh"], files["landmarks"], path)
    if kind == "profile":
        return load_profile(path)
    return load_model(path)


KINDS = ["landmarks", "rig", "profile", "model"]


def _text(kind: str, files) -> str:
    return (json.dumps(shipped_model()) if kind == "model" else files[kind].read_text())


@pytest.mark.parametrize("kind", KINDS)
def test_deep_nesting_is_one_line(tmp_path, files, kind):
    text = _text(kind, files)
    deep = text.replace("{", '{"deep": ' + "[" * 100_000 + "]" * 100_000 + ", ", 1)
    path = tmp_path / f"{kind}.json"
    path.write_text(deep)
    with pytest.raises(LipmotionError, match="recursion limit") as info:
        _load(kind, path, files)
    assert str(path) in str(info.value)


@pytest.mark.parametrize("kind", KINDS)
def test_huge_integers_are_one_line(tmp_path, files, kind):
    """A 5,000-digit number where a number belongs (OverflowError / ValueError before)."""
    text = _text(kind, files)
    key = {"landmarks": '"chin": ', "rig": '"n_vertices": ', "profile": '"version": ',
           "model": '"past": '}[kind]
    start = text.index(key) + len(key)
    end = start + len(text[start:]) - len(text[start:].lstrip("0123456789 "))
    path = tmp_path / f"{kind}.json"
    path.write_text(text[:start] + "9" * 5000 + text[end:])
    with pytest.raises(LipmotionError, match="number out of range") as info:
        _load(kind, path, files)
    assert str(path) in str(info.value) and "\n" not in str(info.value)


@pytest.mark.parametrize("kind", KINDS)
def test_oversized_files_are_refused_before_reading(tmp_path, files, kind, monkeypatch):
    import lipmotion.io

    path = tmp_path / f"{kind}.json"
    path.write_text(_text(kind, files))
    monkeypatch.setattr(lipmotion.io.read_json, "__defaults__", ("", 40))  # (hint, max_bytes)
    with pytest.raises(LipmotionError, match="too large") as info:
        _load(kind, path, files)
    assert str(path) in str(info.value)


def test_a_landmark_far_off_the_mesh_is_refused(tmp_path, files):
    """A landmark at 1e308 used to write a rig with Infinity that --rig then refused."""
    d = json.loads(files["landmarks"].read_text())
    d["landmarks"]["chin"] = [1e308, 0.0, 0.0]
    path = tmp_path / "lm.json"
    path.write_text(json.dumps(d))
    with pytest.raises(LipmotionError, match="'chin' must be a vertex index"):
        load_face(files["mesh"], path)
    d["landmarks"]["chin"] = [1e7, 0.0, 0.0]
    path.write_text(json.dumps(d))
    with pytest.raises(LipmotionError, match="far outside the mesh"):
        load_face(files["mesh"], path)


def test_cli_with_a_tampered_model_is_exit_1_one_line(tmp_path, files, capsys):
    d = shipped_model()
    d["dynamics"]["time_scale"] = 0
    (tmp_path / "m.json").write_text(json.dumps(d))
    from lipmotion.audio import sample_path

    assert main(["analyze", str(sample_path()), "-o", str(tmp_path / "t.csv"), "--model",
                 str(tmp_path / "m.json")]) == 1
    err = capsys.readouterr().err.strip()
    assert "m.json" in err and "dynamics.time_scale" in err and "\n" not in err
    assert not (tmp_path / "t.csv").exists()


@pytest.mark.parametrize("flag,noun", [(None, "an audio file"), ("--mesh", "a mesh file"),
                                       ("--profile", "a profile JSON file")])
def test_a_folder_given_as_a_file_is_one_line(tmp_path, capsys, flag, noun):
    """A folder where a file belongs: exit 1, one line that says which kind of file it wants."""
    from lipmotion.audio import sample_path

    folder = tmp_path / "takes"
    folder.mkdir()
    args = [str(folder)] if flag is None else [str(sample_path()), flag, str(folder)]
    assert main(["analyze", *args, "-o", str(tmp_path / "t.csv")]) == 1
    err = capsys.readouterr().err.strip()
    assert err.endswith(f"is a folder, expected {noun}") and "\n" not in err
    assert not (tmp_path / "t.csv").exists()


@pytest.mark.parametrize("command", [["analyze", "IN"], ["analyze", "IN", "-f", "track-csv"],
                                     ["features", "IN"], ["export", "IN"], ["animate", "IN"],
                                     ["plot", "IN"], ["pose"], ["rig"]])
def test_a_folder_given_as_the_output_is_one_line(tmp_path, capsys, command):
    """An existing folder as -o: one line saying so, before its name is read for a format."""
    from lipmotion.audio import sample_path

    folder = tmp_path / "out"
    folder.mkdir()
    args = [str(sample_path()) if a == "IN" else a for a in command]
    assert main([*args, "-o", str(folder)]) == 1
    err = capsys.readouterr().err.strip()
    assert err.endswith(f"{folder}: is a folder; give a file name") and "\n" not in err
    assert list(folder.iterdir()) == []
