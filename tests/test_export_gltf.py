"""glTF export: exact morph targets, the Khronos validator, and an import into Blender."""

from __future__ import annotations

import json
import os
import shutil
import struct
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from lipmotion.controls import MUSCLE_NAMES, ControlTrack
from lipmotion.export.gltf import TARGET_NAMES, export_gltf, rig_animation
from lipmotion.face.rig import load_face

from .conftest import MESHES

TOOLS = Path(__file__).resolve().parent / "tools"
CI = os.environ.get("CI") == "true"
#: Where .ci/run installs the validator (npm) and Blender's Python module (its own venv).
VALIDATOR_NODE_MODULES = Path(os.environ.get("LIPMOTION_GLTF_VALIDATOR",
                                             "/opt/lipmotion-ci/node/node_modules"))
BPY_PYTHON = Path(os.environ.get("LIPMOTION_BPY_PYTHON", "/opt/lipmotion-ci/bpy-venv/bin/python"))


def need(condition: bool, what: str) -> None:
    """Skip when a checker is missing on a developer machine; fail in CI, which installs it."""
    if not condition:
        if CI:
            pytest.fail(f"{what} is not installed; .ci/run should have installed it")
        pytest.skip(f"{what} is not installed (see .ci/run)")


def synthetic_track(seconds=2.0, fps=30.0) -> ControlTrack:
    t = np.arange(0, seconds, 1 / fps)
    phase = np.arange(1, len(MUSCLE_NAMES) + 1)
    c = np.clip(np.sin(np.outer(t, phase)), 0, 1) * 0.8
    return ControlTrack(t, c, 12 * np.abs(np.sin(3 * t)), seconds)


@pytest.fixture(scope="module")
def face():
    mesh = MESHES / "mediapipe_canonical_face_model_mouth_open.obj"
    if not mesh.exists():
        pytest.skip("../shared/meshes is not present")
    return load_face(mesh)


def parse_glb(data: bytes) -> tuple[dict, bytes]:
    magic, version, length = struct.unpack_from("<4sII", data, 0)
    assert magic == b"glTF" and version == 2 and length == len(data)
    n_json, kind = struct.unpack_from("<I4s", data, 12)
    assert kind == b"JSON"
    doc = json.loads(data[20 : 20 + n_json])
    n_bin, kind = struct.unpack_from("<I4s", data, 20 + n_json)
    assert kind == b"BIN\x00"
    return doc, data[28 + n_json : 28 + n_json + n_bin]


def accessor(doc, blob, index) -> np.ndarray:
    acc = doc["accessors"][index]
    view = doc["bufferViews"][acc["bufferView"]]
    dtype = {5126: np.float32, 5125: np.uint32}[acc["componentType"]]
    width = {"SCALAR": 1, "VEC3": 3}[acc["type"]]
    raw = np.frombuffer(blob, dtype, acc["count"] * width, view["byteOffset"])
    return raw.reshape(acc["count"], width) if width > 1 else raw


def test_morph_targets_reproduce_the_rig_exactly(face):
    track = synthetic_track()
    anim = rig_animation(face.rig, track)
    frames = face.rig.deform(track)
    for k in (0, 17, int(np.argmax(track.jaw_angle))):
        # the base is the rig's rest: this mesh's open mouth, closed (face.rig.rest_closure 1)
        blended = anim.mesh.vertices + np.tensordot(anim.weights[k], anim.targets, axes=1)
        np.testing.assert_allclose(anim.mesh.vertices, face.rig.rest_vertices)
        scale = face.rig.face_size
        assert np.max(np.abs(blended - frames[k])) < 1e-5 * scale


def test_glb_structure(tmp_path, face):
    track = synthetic_track()
    out = tmp_path / "anim.glb"
    export_gltf(face.rig, track, out)
    doc, blob = parse_glb(out.read_bytes())
    mesh = doc["meshes"][0]
    assert mesh["extras"]["targetNames"] == list(TARGET_NAMES)
    prim = mesh["primitives"][0]
    assert len(prim["targets"]) == len(TARGET_NAMES) == 13
    pos = accessor(doc, blob, prim["attributes"]["POSITION"])
    np.testing.assert_allclose(pos, face.rig.rest_vertices, atol=1e-5)
    sampler = doc["animations"][0]["samplers"][0]
    times = accessor(doc, blob, sampler["input"])
    weights = accessor(doc, blob, sampler["output"]).reshape(times.size, 13)
    np.testing.assert_allclose(times, track.times, atol=1e-6)
    np.testing.assert_allclose(weights[:, :11], track.contractions, atol=1e-6)
    np.testing.assert_allclose(weights[:, 11], np.sin(np.radians(track.jaw_angle)), atol=1e-6)


@pytest.mark.parametrize("which", ["built-in head", "mediapipe"])
def test_khronos_validator_reports_no_errors(tmp_path, face, which):
    need(shutil.which("node") is not None and (VALIDATOR_NODE_MODULES / "gltf-validator").is_dir(),
         "the Khronos glTF validator (npm gltf-validator)")
    if which == "built-in head":
        face = load_face()  # vertex colours, separate parts (teeth, eyes)
    out = tmp_path / "anim.glb"
    export_gltf(face.rig, synthetic_track(), out)
    proc = subprocess.run(
        ["node", str(TOOLS / "gltf_validate.mjs"), str(out)], capture_output=True, text=True,
        env={**os.environ, "NODE_PATH": str(VALIDATOR_NODE_MODULES)}, timeout=120,
    )
    assert proc.returncode == 0, proc.stderr
    report = json.loads(proc.stdout.strip().splitlines()[-1])
    assert report["errors"] == 0, report["messages"]
    assert report["warnings"] == 0, report["messages"]


def test_blender_imports_shape_keys_and_keyframes(tmp_path, face):
    need(BPY_PYTHON.exists(), "Blender as a Python module (bpy venv)")
    track = synthetic_track(seconds=3.0)
    out = tmp_path / "anim.glb"
    export_gltf(face.rig, track, out)
    proc = subprocess.run([str(BPY_PYTHON), str(TOOLS / "blender_import.py"), str(out)],
                          capture_output=True, text=True, timeout=300)
    lines = [ln for ln in proc.stdout.splitlines() if ln.startswith("RESULT ")]
    assert lines, proc.stdout[-2000:] + proc.stderr[-2000:]
    result = json.loads(lines[-1][len("RESULT "):])
    assert result["vertices"] == face.mesh.n_vertices
    assert result["shape_keys"][1:] == list(TARGET_NAMES)
    fps = result["fps"]
    for name in MUSCLE_NAMES:
        first, last, count = result["keyframes"][name]
        assert count == track.n_frames
        assert first == pytest.approx(0.0, abs=1e-3)
        assert last == pytest.approx(track.times[-1] * fps, abs=1e-2)


def test_cli_export(tmp_path):
    from lipmotion.audio import sample_path

    mesh = MESHES / "mediapipe_canonical_face_model_mouth_open.obj"
    if not mesh.exists():
        pytest.skip("../shared/meshes is not present")
    out = tmp_path / "speech.glb"
    proc = subprocess.run(
        [sys.executable, "-m", "lipmotion", "export", str(sample_path()), "--mesh", str(mesh),
         "-o", str(out)], capture_output=True, text=True, timeout=300,
    )
    assert proc.returncode == 0, proc.stderr
    doc, blob = parse_glb(out.read_bytes())
    times = accessor(doc, blob, doc["animations"][0]["samplers"][0]["input"])
    assert times[-1] > 5.0  # the whole sample, not a fragment
    weights = accessor(doc, blob, doc["animations"][0]["samplers"][0]["output"])
    assert weights.max() > 0.1  # speech moved the muscles


@pytest.mark.parametrize("args,needle", [
    (["-o", "{tmp}/x.gltf"], "name it .glb"),
    (["-o", "{tmp}/x.glb", "--fps", "0"], "--fps"),
])
def test_cli_export_bad_arguments(tmp_path, args, needle):
    from lipmotion.audio import sample_path

    args = [a.replace("{tmp}", str(tmp_path)) for a in args]
    proc = subprocess.run([sys.executable, "-m", "lipmotion", "export", str(sample_path()), *args],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 1 and needle in proc.stderr and "Traceback" not in proc.stderr
    assert not list(tmp_path.iterdir())


def test_gltf_is_an_exporter_and_analyze_writes_the_same_file_as_export(tmp_path):
    """`export -o a.glb` and `analyze -o b.glb` are one route (lipsync, then the gltf exporter)."""
    from lipmotion.audio import sample_path
    from lipmotion.export import export, format_for_path
    from lipmotion.pipeline import lipsync

    assert format_for_path("anim.glb") == "gltf"
    cli = [sys.executable, "-m", "lipmotion"]
    a, b, c = tmp_path / "a.glb", tmp_path / "b.glb", tmp_path / "c.glb"
    for command, out in (("export", a), ("analyze", b)):
        proc = subprocess.run(cli + [command, str(sample_path()), "-o", str(out)],
                              capture_output=True, text=True, timeout=300)
        assert proc.returncode == 0, proc.stderr
    export(lipsync(sample_path(), life=True, seed=0), c, fps=30)
    assert a.read_bytes() == b.read_bytes() == c.read_bytes()
    doc, _ = parse_glb(a.read_bytes())
    assert {ch["target"]["path"] for ch in doc["animations"][0]["channels"]} == {"weights", "rotation"}


def test_gltf_needs_the_face_in_the_result(tmp_path):
    from lipmotion.errors import LipmotionError
    from lipmotion.export import export
    from lipmotion.result import LipSyncResult

    with pytest.raises(LipmotionError, match="needs the face"):
        export(LipSyncResult(synthetic_track()), tmp_path / "x.glb")
    assert not list(tmp_path.iterdir())
