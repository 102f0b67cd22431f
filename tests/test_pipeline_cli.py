"""The main jobs as a user runs them: animate (video), pose (still or mesh), plot."""

from __future__ import annotations

import json
import re
import subprocess
import sys
from pathlib import Path

import imageio_ffmpeg
import numpy as np
import pytest
import soundfile as sf
from PIL import Image

from lipmotion.audio import sample_path
from lipmotion.face.mesh import load_mesh

from .conftest import MESHES
from .test_cli import assert_one_line_error, assert_usage_error


def run(*args, cwd=None, timeout=600):
    return subprocess.run([sys.executable, "-m", "lipmotion", *map(str, args)],
                          capture_output=True, text=True, cwd=cwd, timeout=timeout)


def probe(path) -> str:
    """ffmpeg's description of a media file (stream codecs, durations)."""
    proc = subprocess.run([imageio_ffmpeg.get_ffmpeg_exe(), "-hide_banner", "-i", str(path)],
                          capture_output=True, text=True)
    return proc.stderr


@pytest.fixture(scope="module")
def short_speech(tmp_path_factory):
    """The first 2.5 s of the bundled sample, to keep the video tests quick."""
    x, rate = sf.read(sample_path())
    path = tmp_path_factory.mktemp("speech") / "short.wav"
    sf.write(path, x[: int(2.5 * rate)], rate)
    return path


def test_animate_with_no_input_makes_the_demo(tmp_path):
    proc = run("animate", "--quiet", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    out = tmp_path / "lipmotion-demo.mp4"
    assert out.exists() and out.stat().st_size > 10_000
    info = probe(out)
    assert "h264" in info and "aac" in info
    n_frames, seconds = imageio_ffmpeg.count_frames_and_secs(str(out))
    duration = sf.info(sample_path()).duration
    assert abs(n_frames / 30.0 - duration) <= 1 / 30 + 1e-6
    assert abs(seconds - duration) <= 1 / 30 + 1e-6


def test_animate_without_output_names_the_video_after_its_input(tmp_path, short_speech):
    """Not the demo's name (each take would overwrite the last) nor the take's own (its video
    beside its sound): <name>.lipmotion.mp4 in the current folder."""
    take = tmp_path / "take.wav"
    take.write_bytes(Path(short_speech).read_bytes())
    (tmp_path / "take.mp4").write_bytes(b"the take's own video")
    proc = run("animate", "take.wav", "--quiet", "--size", "160x120", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    out = tmp_path / "take.lipmotion.mp4"
    assert out.exists() and "h264" in probe(out)
    assert (tmp_path / "take.mp4").read_bytes() == b"the take's own video"
    assert not (tmp_path / "lipmotion-demo.mp4").exists()
    assert proc.stdout.startswith("take.lipmotion.mp4:")


def test_animate_options_and_mouth_motion(tmp_path, short_speech):
    out = tmp_path / "talk.mp4"
    proc = run("animate", short_speech, "-o", out, "--fps", "25", "--size", "320x240", "--quiet")
    assert proc.returncode == 0, proc.stderr
    reader = imageio_ffmpeg.read_frames(str(out))
    meta = next(reader)
    assert tuple(meta["size"]) == (320, 240) and meta["fps"] == 25
    frames = [np.frombuffer(f, np.uint8).reshape(240, 320, 3) for f in reader]
    assert abs(len(frames) - 2.5 * 25) <= 1
    # the mouth region changes over the clip (speech moves it); the background does not
    stack = np.stack(frames).astype(np.float32)
    mouth = stack[:, 130:200, 110:210].std(axis=0).mean()
    corner = stack[:, :20, :20].std(axis=0).mean()
    assert mouth > 3.0 and corner < 1.0


def test_animate_on_a_shared_mesh(tmp_path, short_speech):
    mesh = MESHES / "ict_face_head.obj"
    if not mesh.exists():
        pytest.skip("../shared/meshes is not present")
    out = tmp_path / "ict.mp4"
    proc = run("animate", short_speech, "--mesh", mesh, "-o", out, "--size", "320x240", "--quiet")
    assert proc.returncode == 0, proc.stderr
    assert "h264" in probe(out)


@pytest.mark.parametrize("kind", ["missing", "not-audio", "bad-size", "bad-suffix", "bad-mesh"])
def test_animate_bad_input(tmp_path, short_speech, kind):
    args = [short_speech, "-o", tmp_path / "out.mp4"]
    if kind == "missing":
        args[0] = tmp_path / "nope.wav"
    elif kind == "not-audio":
        args[0] = tmp_path / "text.wav"
        args[0].write_text("not audio")
    elif kind == "bad-size":
        args += ["--size", "big"]
    elif kind == "bad-suffix":
        args[2] = tmp_path / "out.avi.txt"
    elif kind == "bad-mesh":
        bad = tmp_path / "face.obj"
        bad.write_text("this is not a mesh\n")
        args += ["--mesh", bad]
    proc = run("animate", *args, "--quiet")
    assert_one_line_error(proc)
    assert not list(tmp_path.glob("*.mp4")) and not list(tmp_path.glob(".*mp4*"))


def test_pose_still_differs_from_rest(tmp_path):
    rest, open_ = tmp_path / "rest.png", tmp_path / "open.png"
    assert run("pose", "-o", rest).returncode == 0
    proc = run("pose", "--set", "jaw_angle=14", "--set", "risorius_left=0.5", "-o", open_)
    assert proc.returncode == 0, proc.stderr
    a = np.asarray(Image.open(rest), dtype=np.float32)
    b = np.asarray(Image.open(open_), dtype=np.float32)
    assert a.shape == (480, 640, 3)
    diff = np.abs(a - b).mean(axis=2)
    ys, xs = np.nonzero(diff > 20)
    assert ys.size > 500  # the mouth opened visibly
    assert ys.mean() > 240  # ... in the lower half of the frame, where the mouth is


def test_pose_writes_the_deformed_mesh_in_input_order(tmp_path):
    mesh = MESHES / "mediapipe_canonical_face_model_mouth_open.obj"
    if not mesh.exists():
        pytest.skip("../shared/meshes is not present")
    out = tmp_path / "posed.obj"
    proc = run("pose", "--mesh", mesh, "--set", "jaw_angle=10", "-o", out)
    assert proc.returncode == 0, proc.stderr
    rest, posed = load_mesh(mesh), load_mesh(out)
    assert posed.vertices.shape == rest.vertices.shape
    np.testing.assert_array_equal(posed.faces, rest.faces)
    moved = np.linalg.norm(posed.vertices - rest.vertices, axis=1)
    chin = json.loads(mesh.with_suffix(".landmarks.json").read_text())["landmarks"]["chin"]
    nose = json.loads(mesh.with_suffix(".landmarks.json").read_text())["landmarks"]["nose_tip"]
    assert moved[chin] > 0.3 and moved[nose] < 1e-6


def test_pose_a_muscle_without_its_side_sets_both(tmp_path):
    both, sides = tmp_path / "both.obj", tmp_path / "sides.obj"
    assert run("pose", "--set", "risorius=0.6", "--set", "jaw_angle=5", "-o", both).returncode == 0
    proc = run("pose", "--set", "risorius_left=0.6", "--set", "risorius_right=0.6",
               "--set", "jaw_angle=5", "-o", sides)
    assert proc.returncode == 0, proc.stderr
    np.testing.assert_array_equal(load_mesh(both).vertices, load_mesh(sides).vertices)
    rest = tmp_path / "rest.obj"
    assert run("pose", "--set", "jaw_angle=5", "-o", rest).returncode == 0
    assert not np.array_equal(load_mesh(both).vertices, load_mesh(rest).vertices)


@pytest.mark.parametrize("setting,needle", [
    ("jaw=12", "unknown control"), ("jaw_angle", "NAME=VALUE"), ("jaw_angle=wide", "not a number"),
])
def test_pose_bad_settings(tmp_path, setting, needle):
    proc = run("pose", "--set", setting, "-o", tmp_path / "p.png")
    assert_usage_error(proc, needle)
    assert not list(tmp_path.iterdir())


@pytest.mark.parametrize("setting,needle", [
    ("jaw_angle=200", "0 to 35 degrees"), ("risorius_left=5", "0 to 1"),
    ("orbicularis_oris=-0.5", "0 to 1"), ("jaw_angle=nan", "out of range"),
])
def test_pose_out_of_range_is_an_error(tmp_path, setting, needle):
    """Beyond its range a control tears the mesh: an error that gives the range, no file."""
    proc = run("pose", "--set", setting, "-o", tmp_path / "p.obj")
    assert_one_line_error(proc, needle)
    assert not list(tmp_path.iterdir())


def test_pose_bad_output_type(tmp_path):
    assert_one_line_error(run("pose", "-o", tmp_path / "p.gif"), "unknown output type")


def test_plot(tmp_path, short_speech):
    out = tmp_path / "plot.png"
    proc = run("plot", short_speech, "-o", out)
    assert proc.returncode == 0, proc.stderr
    image = np.asarray(Image.open(out).convert("L"), dtype=np.float32)
    assert image.shape[0] > 600 and image.shape[1] > 800
    assert image.std() > 20  # not blank
    assert re.search(r"2\.50 s", proc.stdout)


def test_plot_bad_output(tmp_path, short_speech):
    assert_one_line_error(run("plot", short_speech, "-o", tmp_path / "plot.bmp"), "unknown image type")


def test_top_level_calls(tmp_path):
    import lipmotion

    out = lipmotion.pose({"jaw_angle": 10}, tmp_path / "jaw.obj")
    assert out.exists()
    track = lipmotion.speech_to_track(sample_path(), fps=30)
    assert track.jaw_angle.max() > 3 and track.n_frames == int(track.duration * 30) + 1
    with pytest.raises(AttributeError):
        lipmotion.no_such_call  # noqa: B018


def test_speech_energy_reads_a_file_block_by_block_with_the_whole_files_result(tmp_path):
    """The blinks' and nods' energy streams the file (an hour in bounded memory) and gives
    what the whole file in memory gives, to the bit: resampled, DC removed, channels mixed."""
    from lipmotion.audio import iter_blocks, load
    from lipmotion.pipeline import speech_energy

    x, rate = sf.read(sample_path())
    x = np.tile(x, 9)[: int(70.3 * rate)]  # 70 s: more than one 30-s block
    stereo = np.column_stack([x, 0.5 * x]) + 0.2  # a DC offset, two channels
    path = tmp_path / "long.wav"
    sf.write(path, stereo, 16000)
    assert sum(1 for _ in iter_blocks(path)) > 2
    audio = load(path)
    t = np.arange(-0.05, audio.duration + 0.3, 0.01)
    s = np.asarray(audio.samples, dtype=np.float64)
    c = np.concatenate([[0.0], np.cumsum(s * s)])
    half = int(0.0125 * audio.rate)
    centre = np.clip((t * audio.rate).astype(int), 0, s.size)
    lo, hi = np.clip(centre - half, 0, s.size), np.clip(centre + half, 0, s.size)
    whole = np.sqrt((c[hi] - c[lo]) / np.maximum(hi - lo, 1))
    assert np.array_equal(speech_energy(path, t), whole)
    assert np.array_equal(speech_energy(audio, t), whole)
    assert whole.max() > 0.05  # speech (the DC offset is gone: pauses read ~0)
