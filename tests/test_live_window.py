"""The live window: real glfw + OpenGL on an X server (Xvfb when there is no display)."""

from __future__ import annotations

import os
import shutil
import subprocess

import numpy as np
import pytest
import soundfile as sf

from lipmotion.audio import sample_path


def _display_works(display: str) -> bool:
    if shutil.which("xdpyinfo"):
        env = {**os.environ, "DISPLAY": display}
        return subprocess.run(["xdpyinfo"], env=env, capture_output=True, timeout=10).returncode == 0
    return os.path.exists(f"/tmp/.X11-unix/X{display.lstrip(':').split('.')[0]}")


@pytest.fixture(scope="module")
def display():
    """DISPLAY of a running X server: the one set, else a private Xvfb."""
    saved = os.environ.get("DISPLAY")
    proc = None
    if not (saved and _display_works(saved)):
        if shutil.which("Xvfb") is None:
            pytest.skip("no display and Xvfb is not installed (apt-get install xvfb)")
        r, w = os.pipe()
        proc = subprocess.Popen(
            ["Xvfb", "-displayfd", str(w), "-screen", "0", "1280x1024x24", "+extension", "GLX",
             "-nolisten", "tcp"], pass_fds=(w,), stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL)
        os.close(w)
        with os.fdopen(r) as f:
            number = f.readline().strip()
        assert number, "Xvfb did not start"
        os.environ["DISPLAY"] = f":{number}"
    yield os.environ["DISPLAY"]
    if proc is not None:
        proc.terminate()
        proc.wait(10)
        if saved is None:
            os.environ.pop("DISPLAY", None)
        else:
            os.environ["DISPLAY"] = saved


def test_window_draws_the_face_and_the_overlay(display, face):
    from lipmotion.controls import ControlVector
    from lipmotion.live.window import LiveWindow

    with LiveWindow(face, size=(320, 240), visible=True, life=False) as win:
        assert win.draw(ControlVector.rest(), "", capture=True)
        rest = win.captured
        assert win.draw(ControlVector(np.zeros(11), 20.0), "", capture=True)
        open_jaw = win.captured
        assert win.draw(ControlVector.rest(), "60.0 fps\nlatency 38 ms", capture=True)
        with_text = win.captured
        for _ in range(5):
            assert win.draw(ControlVector.rest(), "x")
        assert win.frames_drawn == 8 and win.fps > 0
    assert rest.shape == (240, 320, 3)
    # the face covers the middle of the image (not the background colour)
    bg = rest[2, -3].astype(int)
    centre = rest[60:200, 110:210].astype(int)
    assert np.mean(np.abs(centre - bg).sum(axis=2) > 30) > 0.8
    # opening the jaw changes the lower half (the mouth), not the top of the head
    diff = np.abs(open_jaw.astype(int) - rest.astype(int)).sum(axis=2) > 30
    assert diff[120:220].mean() > 0.01 and diff[:60].mean() < 0.002
    # the overlay: light text on a dark box in the top-left corner
    corner = np.abs(with_text[:40, :110].astype(int) - rest[:40, :110].astype(int)).sum(axis=2)
    assert (corner > 100).sum() > 50
    assert np.array_equal(with_text[120:], rest[120:])


def test_live_run_with_window(display, face, tmp_path):
    from lipmotion.live.app import run_live
    from lipmotion.live.sources import FileSource

    x, rate = sf.read(sample_path(), dtype="float32")
    clip = tmp_path / "clip.wav"
    sf.write(clip, x[int(0.4 * rate):int(2.0 * rate)], rate)
    from lipmotion.face.rig import builtin_face

    # the display loop's pace on the light procedural head (the ICT head's 48k triangles
    # draw at 3-4 frames/s on a loaded 2-core llvmpipe host; speed is the benchmarks' job)
    summary = run_live(face=builtin_face("procedural"), source=FileSource(clip, realtime=True),
                       window=True, size=(320, 240), duration=3.0)
    assert summary.frames > 100
    assert summary.window_fps > 5
    assert summary.seconds < 3.0  # ended with the file


@pytest.mark.parametrize("command", [["live"], ["play", "speech.wav"]])
def test_live_and_play_take_seed_and_still(display, face, command):
    from lipmotion.cli import build_parser
    from lipmotion.cli.live import parse_outputs
    from lipmotion.live.app import _open_window

    argv = command + ["--still", "--seed", "3", "--no-window", "--view", "profile"]
    outputs = parse_outputs(build_parser(argv).parse_args(argv))
    assert outputs["life"] is False and outputs["seed"] == 3
    assert outputs["render_options"].view == "profile"
    with _open_window(face, (160, 120), None, "t", life=False) as still:
        assert still._life is None
    # the same seed, the same blink schedule; another seed, another
    schedules = []
    for seed in (3, 3, 4):
        with _open_window(face, (160, 120), None, "t", life=True, seed=seed) as win:
            schedules.append(win._life.next_blink)
    assert schedules[0] == schedules[1] != schedules[2]


def test_a_window_opens_after_an_offscreen_render_in_the_same_process(display):
    """libglvnd refuses a GLX context on a thread with a current EGL one, and the X error ends
    the process (exit 1): an offscreen renderer must leave its EGL context unbound."""
    import sys

    code = (
        "from lipmotion.face.rig import builtin_face\n"
        "from lipmotion.render import Renderer\n"
        "from lipmotion.live.window import LiveWindow\n"
        "from lipmotion.controls import ControlVector\n"
        "face = builtin_face('procedural')\n"
        "with Renderer(face.mesh, face.landmarks, size=(64, 48)) as r:\n"
        "    r.render()\n"
        "with LiveWindow(face, size=(160, 120), visible=True, life=False) as win:\n"
        "    assert win.draw(ControlVector.rest(), '', capture=True)\n"
        "with Renderer(face.mesh, face.landmarks, size=(64, 48)) as r:\n"  # and back again
        "    r.render()\n"
        "print('drawn')\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=300, env={**os.environ, "DISPLAY": display})
    assert out.returncode == 0 and out.stdout.strip() == "drawn", out.stderr[-2000:]
