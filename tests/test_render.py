"""The OpenGL renderer and the MP4 writer, with real OpenGL (EGL / llvmpipe) and real ffmpeg."""

from __future__ import annotations

import math
import re
import subprocess
from dataclasses import replace

import imageio_ffmpeg
import numpy as np
import pytest
import soundfile

from lipmotion.controls import N_MUSCLES, ControlTrack, frame_times
from lipmotion.errors import LipmotionError
from lipmotion.face.landmarks import load_landmarks
from lipmotion.face.mesh import Mesh
from lipmotion.render.gl import CULL_TOLERANCE, Renderer, frame_face
from lipmotion.render.glsl import shader_source
from lipmotion.render.options import RenderOptions
from lipmotion.render.video import render_track, write_video

from .conftest import MESHES

SIZE = (320, 240)  # small frames keep the file fast; the code paths are the same


# --------------------------------------------------------------------------- fixtures


def jaw_track(angles_deg, times=None) -> ControlTrack:
    angles = np.asarray(angles_deg, float)
    t = np.arange(angles.size) / 30.0 if times is None else np.asarray(times, float)
    return ControlTrack(t, np.zeros((angles.size, N_MUSCLES)), angles, float(t[-1]) if t.size else 0.0)


@pytest.fixture(scope="module")
def poses(face):
    """Rest and jaw open by 12 degrees, [2, V, 3] float32."""
    return face.rig.deform(jaw_track([0.0, 12.0]))


@pytest.fixture(scope="module")
def renderer(face, poses):
    with Renderer(face.mesh, face.landmarks, size=SIZE, probe_vertices=poses[1:]) as r:
        yield r


def background_mask(img: np.ndarray, background) -> np.ndarray:
    bg = np.round(np.asarray(background) * 255).astype(int)
    return np.all(np.abs(img.astype(int) - bg) <= 2, axis=2)


def luminance(img: np.ndarray) -> np.ndarray:
    return img.astype(float) @ np.array([0.299, 0.587, 0.114])


def mouth_box(r: Renderer, landmarks, margin: float = 0.35) -> tuple[slice, slice]:
    """Rows and columns around the mouth in the image, from the projected landmarks."""
    names = ("mouth_corner_left", "mouth_corner_right", "upper_lip_outer", "lower_lip_outer")
    xy = r.project(np.array([landmarks.points[n] for n in names]))
    (x0, y0), (x1, y1) = xy.min(axis=0), xy.max(axis=0)
    mx, my = margin * (x1 - x0), margin * (x1 - x0)
    h, w = r.size[1], r.size[0]
    return (slice(max(int(y0 - my), 0), min(int(y1 + 2 * my), h)),
            slice(max(int(x0 - mx), 0), min(int(x1 + mx), w)))


# --------------------------------------------------------------------------- stills


def test_still_at_rest_shows_a_lit_face(renderer, poses):
    img = renderer.render(poses[0])
    w, h = SIZE
    assert img.shape == (h, w, 3) and img.dtype == np.uint8
    face_px = ~background_mask(img, renderer.background)
    share = face_px.mean()
    assert 0.25 < share < 0.95, f"the face covers {share:.0%} of the frame"
    lum = luminance(img)[face_px]
    assert 70 < np.median(lum) < 210, "the face is too dark or too bright"
    assert lum.std() > 12, "flat shading: no contrast on the face"
    assert np.mean(img[face_px] >= 254) < 0.01, "blown-out highlights"
    # the face is centred horizontally and the mouth is in the lower half
    cols = np.flatnonzero(face_px.any(axis=0))
    assert abs((cols[0] + cols[-1]) / 2 - w / 2) < 0.1 * w
    mouth = renderer.project(renderer.landmarks.points["upper_lip_outer"][None])[0]
    assert h / 2 < mouth[1] < 0.9 * h and abs(mouth[0] - w / 2) < 0.1 * w


def test_open_jaw_changes_the_mouth_region_only(renderer, poses, face):
    rest = renderer.render(poses[0]).astype(int)
    open_ = renderer.render(poses[1]).astype(int)
    rows, cols = mouth_box(renderer, face.landmarks)
    diff = np.abs(open_ - rest).max(axis=2)
    inside = diff[rows, cols].mean()
    nose_y = int(renderer.project(face.landmarks.points["nose_tip"][None])[0, 1])
    above = diff[: max(nose_y - 10, 1)].mean()  # forehead and eyes stay
    assert inside > 20, f"the mouth region barely changed ({inside:.1f} levels)"
    assert above < 0.5, f"the upper face changed ({above:.2f} levels)"
    # an open mouth shows the dark cavity: the mouth region gets darker
    assert luminance(open_[rows, cols].astype(np.uint8)).mean() < luminance(rest[rows, cols].astype(np.uint8)).mean() - 5


def test_normals_follow_the_deformation(renderer, poses, face):
    """Shading uses normals recomputed from the deformed positions, not the rest normals."""
    out = np.empty((SIZE[1], SIZE[0], 3), np.uint8)
    stale = renderer.render_into(poses[1], out, normals=renderer.normals(poses[0])).astype(int)
    fresh = renderer.render(poses[1]).astype(int)
    rows, cols = mouth_box(renderer, face.landmarks)
    assert np.abs(fresh - stale)[rows, cols].max(axis=2).mean() > 3
    assert np.array_equal(renderer.render(poses[1]), renderer.render_into(poses[1], out.copy()))


def test_render_many_equals_render(renderer, poses):
    chunked = list(renderer.render_many([poses]))
    single = list(renderer.render_many(iter(poses)))
    assert len(chunked) == len(single) == 2
    for a, b in zip(chunked, single, strict=True):
        assert np.array_equal(a, b)
    assert chunked[0] is not chunked[1]


@pytest.mark.parametrize("antialias", ["fxaa", "msaa", "none"])
def test_incremental_redraw_gives_the_full_redraw(face, antialias):
    """Redrawing only where the face left its rest pose is invisible: every frame, also a return
    to rest, a re-render of the same frame and a camera move, equals a full redraw bit for bit."""
    t = np.arange(7) / 30.0
    c = np.zeros((7, N_MUSCLES))
    c[2, 0] = 0.8  # one muscle alone
    c[3, :] = 0.4
    jaw = np.array([0.0, 12.0, 0.0, 5.0, 0.0, 0.0, 9.0])
    frames = face.rig.deform(ControlTrack(t, c, jaw, float(t[-1])))
    opts = RenderOptions(antialias=antialias)
    with Renderer(face.mesh, face.landmarks, SIZE, opts) as fast, \
            Renderer(face.mesh, face.landmarks, SIZE, replace(opts, incremental=False)) as full:
        for k, v in enumerate(frames):
            assert np.array_equal(fast.render(v), full.render(v)), f"frame {k}"
        assert np.array_equal(fast.render(None), full.render(None))
        moved = frame_face(face.mesh.vertices, face.landmarks, SIZE[0] / SIZE[1], "three_quarter")
        fast.camera = full.camera = moved
        assert np.array_equal(fast.render(frames[0]), full.render(frames[0]))
        assert np.array_equal(fast.render(frames[1]), full.render(frames[1]))


def test_auto_culling_never_changes_the_picture(face, poses):
    opts = RenderOptions(antialias="none")
    with Renderer(face.mesh, face.landmarks, SIZE, opts, probe_vertices=poses) as auto:
        with Renderer(face.mesh, face.landmarks, SIZE, replace(opts, cull_back_faces=False)) as full:
            for p in poses:
                if auto.cull_back_faces:
                    assert np.array_equal(auto.render(p), full.render(p))
                assert auto.back_face_share(p) <= CULL_TOLERANCE or not auto.cull_back_faces


@pytest.mark.parametrize("antialias", ["msaa", "fxaa", "none"])
def test_antialiasing_modes_agree_away_from_edges(face, poses, antialias):
    with Renderer(face.mesh, face.landmarks, SIZE, RenderOptions(antialias=antialias)) as r:
        img = r.render(poses[0])
        assert r.antialias == antialias
        assert (r.samples >= 2) == (antialias == "msaa")
    with Renderer(face.mesh, face.landmarks, SIZE, RenderOptions(antialias="none")) as plain:
        ref = plain.render(poses[0])
    diff = np.abs(img.astype(int) - ref).max(axis=2)
    assert np.median(diff) <= 1  # same picture; only edge pixels change
    if antialias != "none":
        assert diff.max() > 10  # ... and some edges are smoothed


def test_the_shaders_ship_as_package_data():
    """Every shader file is in pyproject's package data (else a wheel installs without it)."""
    import fnmatch
    import tomllib
    from pathlib import Path

    import lipmotion

    package = Path(lipmotion.__file__).parent
    pyproject = package.parents[1] / "pyproject.toml"
    if not pyproject.is_file():
        pytest.skip("lipmotion is installed, not run from its source tree")
    patterns = tomllib.loads(pyproject.read_text())["tool"]["setuptools"]["package-data"]["lipmotion"]
    shaders = sorted((package / "render" / "shaders").iterdir())
    assert len(shaders) >= 10
    for path in shaders:
        name = path.relative_to(package).as_posix()
        assert any(fnmatch.fnmatch(name, p) for p in patterns), name
    assert shader_source("face_pixel_lit.frag").count("vec3 shade(") == 1  # the include is filled in


def test_shared_meshes_are_framed(tmp_path):
    if not MESHES.is_dir():
        pytest.skip("../shared/meshes is not present")
    import trimesh

    for obj in sorted(MESHES.glob("*.obj")):
        tm = trimesh.load(obj, process=False)
        mesh = Mesh(np.asarray(tm.vertices), np.asarray(tm.faces), None, obj.name)
        lm = load_landmarks(obj.with_suffix(".landmarks.json"), mesh)
        for view in ("front", "three_quarter"):
            with Renderer(mesh, lm, SIZE, RenderOptions(view=view)) as r:
                img = r.render()
                share = (~background_mask(img, r.background)).mean()
                assert 0.2 < share < 0.95, f"{obj.name} {view}: the face covers {share:.0%}"
                xy = r.project(lm.points["upper_lip_outer"][None])[0]
                assert 0 < xy[0] < SIZE[0] and SIZE[1] / 2 < xy[1] < SIZE[1]
    # no landmarks: the mesh's bounding box is framed
    cam = frame_face(mesh.vertices, None, 4 / 3)
    assert cam.near > 0 and cam.far > cam.near


def test_renderer_errors_and_lifetime(face):
    with pytest.raises(LipmotionError, match="no faces"):
        Renderer(Mesh(np.zeros((3, 3)), np.zeros((0, 3), int)))
    with pytest.raises(LipmotionError, match="size"):
        Renderer(face.mesh, size=(0, 10))
    with pytest.raises(LipmotionError, match="anti-aliasing"):
        RenderOptions(antialias="ssaa")
    with pytest.raises(LipmotionError, match="shading"):
        RenderOptions(shading="flat")
    with pytest.raises(LipmotionError, match="view"):
        RenderOptions(view="top")
    with pytest.raises(LipmotionError, match="zoom"):
        RenderOptions(zoom=0)
    r = Renderer(face.mesh, face.landmarks, size=SIZE)
    with pytest.raises(ValueError, match="shape"):
        r.render(np.zeros((5, 3)))
    r.close()
    r.close()  # idempotent
    with pytest.raises(LipmotionError, match="closed"):
        r.render()


# --------------------------------------------------------------------------- video


def probe(path) -> str:
    """ffmpeg's description of a media file (stream codecs, durations)."""
    proc = subprocess.run([imageio_ffmpeg.get_ffmpeg_exe(), "-hide_banner", "-i", str(path)],
                          capture_output=True, text=True)
    return proc.stderr


def write_tone(path, seconds: float, rate: int = 22050) -> None:
    t = np.arange(int(round(seconds * rate))) / rate
    soundfile.write(path, (0.3 * np.sin(2 * np.pi * 220 * t)).astype(np.float32), rate)


def test_render_track_writes_h264_and_aac_of_the_audio_length(face, tmp_path):
    fps, seconds = 30, 1.55
    wav = tmp_path / "speech.wav"
    write_tone(wav, seconds)
    t = np.linspace(0, seconds, 40)
    track = ControlTrack(t, np.zeros((t.size, N_MUSCLES)), 10 * np.abs(np.sin(2 * np.pi * 2 * t)), seconds)
    out = tmp_path / "talk.mp4"
    info = render_track(face, track, out, fps=fps, size=SIZE, audio_path=wav, quiet=True)
    n_expected = math.ceil(seconds * fps)
    assert info.n_frames == n_expected == len(frame_times(seconds, fps, span=True))
    text = probe(out)
    assert re.search(r"Video: h264\b.*yuv420p.*320x240", text), text
    assert re.search(r"Audio: aac\b", text), text
    n_frames, video_secs = imageio_ffmpeg.count_frames_and_secs(str(out))
    assert n_frames == n_expected
    assert abs(video_secs - seconds) <= 1.0 / fps + 1e-6
    h, m, s = re.search(r"Duration: (\d+):(\d+):([\d.]+)", text).groups()
    assert abs(int(h) * 3600 + int(m) * 60 + float(s) - seconds) <= 1.0 / fps + 0.011
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]  # no temp left


def test_the_audio_decides_the_clip_length(face, tmp_path):
    wav = tmp_path / "long.wav"
    write_tone(wav, 1.3)
    track = jaw_track([0.0, 8.0, 0.0], times=[0.0, 0.5, 1.0])  # ends at 1.0 s
    info = render_track(face, track, tmp_path / "v.mp4", fps=30, size=SIZE, audio_path=wav, quiet=True)
    assert info.n_frames == 39 and abs(info.duration - 1.3) < 1 / 30


def test_frame_k_shows_time_k_over_fps(face, tmp_path):
    """A jaw that opens only during [0.5, 0.6) s changes exactly the frames whose time is in it."""
    fps = 20
    times = frame_times(1.0, fps, span=True)
    jaw = np.where((times >= 0.5) & (times < 0.6), 14.0, 0.0)
    track = ControlTrack(times, np.zeros((times.size, N_MUSCLES)), jaw, 1.0)
    out = tmp_path / "k.mp4"
    render_track(face, track, out, fps=fps, size=SIZE, quiet=True, crf=12)
    reader = imageio_ffmpeg.read_frames(str(out))
    meta = next(reader)
    assert tuple(meta["size"]) == SIZE
    frames = [np.frombuffer(b, np.uint8).reshape(SIZE[1], SIZE[0], 3).astype(int) for b in reader]
    assert len(frames) == 20
    change = [np.abs(f - frames[0]).mean() for f in frames]
    opened = [k for k, c in enumerate(change) if c > 1.0]
    assert opened == [10, 11]


def test_write_video_holds_the_last_frame_to_the_audio_end(tmp_path):
    wav = tmp_path / "a.wav"
    write_tone(wav, 1.0)
    frames = [np.full((SIZE[1], SIZE[0], 3), v, np.uint8) for v in (40, 200)]
    seen = []
    info = write_video(frames, tmp_path / "held.mp4", 25, SIZE, audio_path=wav, progress=seen.append)
    assert info.n_frames == 25 and seen[-1] == 25
    assert imageio_ffmpeg.count_frames_and_secs(str(tmp_path / "held.mp4"))[0] == 25


def test_failure_mid_write_leaves_no_file(tmp_path):
    out = tmp_path / "broken.mp4"

    def frames():
        for k in range(5):
            yield np.full((SIZE[1], SIZE[0], 3), 20 * k, np.uint8)
        raise RuntimeError("renderer crashed")

    with pytest.raises(RuntimeError, match="renderer crashed"):
        write_video(frames(), out, 30, SIZE)
    assert list(tmp_path.iterdir()) == []
    # a wrong frame is a clear error, and also leaves nothing
    bad = [np.zeros((SIZE[1], SIZE[0], 3), np.uint8), np.zeros((10, 10, 3), np.uint8)]
    with pytest.raises(LipmotionError, match="frame 1"):
        write_video(bad, out, 30, SIZE)
    assert list(tmp_path.iterdir()) == []
    # an existing output survives a failed rewrite
    out.write_bytes(b"old")
    with pytest.raises(RuntimeError):
        write_video(frames(), out, 30, SIZE)
    assert out.read_bytes() == b"old" and len(list(tmp_path.iterdir())) == 1


def test_write_video_input_errors(tmp_path):
    frame = [np.zeros((SIZE[1], SIZE[0], 3), np.uint8)]
    with pytest.raises(LipmotionError, match="even"):
        write_video(frame, tmp_path / "x.mp4", 30, (321, 240))
    with pytest.raises(LipmotionError, match="frame rate"):
        write_video(frame, tmp_path / "x.mp4", 0, SIZE)
    with pytest.raises(LipmotionError, match="no such audio"):
        write_video(frame, tmp_path / "x.mp4", 30, SIZE, audio_path=tmp_path / "missing.wav")
    (tmp_path / "noise.wav").write_bytes(b"not audio at all" * 10)
    with pytest.raises(LipmotionError, match="audio"):
        write_video(frame, tmp_path / "x.mp4", 30, SIZE, audio_path=tmp_path / "noise.wav")
    with pytest.raises(LipmotionError, match="no frames"):
        write_video([], tmp_path / "x.mp4", 30, SIZE)
    with pytest.raises(LipmotionError, match="folder"):
        write_video(frame, tmp_path / "nope" / "x.mp4", 30, SIZE)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["noise.wav"]


def test_video_colours_decode_as_rendered_at_hd_size(tmp_path):
    """Colours survive the encoder within 4 levels, and the stream says how they were encoded
    (BT.601, limited range): players read untagged HD video as BT.709, which shifts skin tones."""
    size = (1280, 720)
    patches = [(230, 180, 150), (200, 40, 40), (40, 160, 60), (50, 70, 200), (128, 128, 128)]
    frame = np.zeros((size[1], size[0], 3), np.uint8)
    width = size[0] // len(patches)
    for k, rgb in enumerate(patches):
        frame[:, k * width:(k + 1) * width] = rgb
    out = tmp_path / "hd.mp4"
    write_video([frame] * 3, out, 30, size, crf=10)
    assert re.search(r"yuv420p\(tv, smpte170m", probe(out))
    reader = imageio_ffmpeg.read_frames(str(out))
    next(reader)
    got = np.frombuffer(next(reader), np.uint8).reshape(size[1], size[0], 3).astype(int)
    for k, rgb in enumerate(patches):
        centre = got[size[1] // 2 - 20: size[1] // 2 + 20, k * width + 40:(k + 1) * width - 40]
        assert np.abs(centre.reshape(-1, 3).mean(axis=0) - rgb).max() <= 4.0, (rgb, centre.mean((0, 1)))


def test_render_many_raises_the_error_of_its_input_and_stops_early(renderer, poses):
    """The worker that deforms ahead hands its error to the caller, at the failed item, and a
    consumer that stops early stops it."""
    from lipmotion.errors import LipmotionError

    def failing():
        yield np.stack([poses[0], poses[1]])
        raise LipmotionError("deformation failed")

    frames = renderer.render_many(failing())
    assert next(frames).shape[2] == 3 and next(frames).shape[2] == 3
    with pytest.raises(LipmotionError, match="deformation failed"):
        next(frames)
    taken = []

    def endless():
        while True:
            taken.append(1)
            yield poses[0]

    import time

    frames = renderer.render_many(endless())
    next(frames)
    frames.close()
    n = len(taken)
    assert n <= 4  # the one drawn, one waiting, one in the worker's hands, the next pulled
    time.sleep(0.3)
    assert len(taken) <= n + 1  # then it stopped


def test_a_mesh_with_a_mouth_hole_gets_a_dark_socket():
    """MediaPipe's face is a mask with a hole for the mouth: open, it shows a dark red cavity,
    not the background; shut (the rig closes its rest), nothing of it; the incremental redraw
    still equals a full one; ICT's head has a socket of its own and gets none."""
    from lipmotion.face.rig import load_face

    path = MESHES / "mediapipe_canonical_face_model_mouth_open.obj"
    if not path.exists():
        pytest.skip("../shared/meshes is not present")
    f = load_face(path)
    t = np.arange(3) / 30.0
    poses = f.rig.deform(ControlTrack(t, np.zeros((3, N_MUSCLES)), np.array([0.0, 12.0, 0.0]), 0.1))
    opts = RenderOptions(zoom=2.0, antialias="none")
    images = {}
    for socket in (True, False):
        with Renderer(f.mesh, f.landmarks, SIZE, replace(opts, mouth_socket=socket)) as r:
            assert (r.socket is not None) == socket
            images[socket] = [r.render(v) for v in poses]
            mouth = r.project(poses[1][f.rig.landmarks.indices["upper_lip_inner"]][None])[0]
            bg = np.round(np.array(r.background) * 255)
    with Renderer(f.mesh, f.landmarks, SIZE, replace(opts, incremental=False)) as full:
        for k, v in enumerate(poses):
            assert np.array_equal(full.render(v), images[True][k]), k
    # a few pixels below the upper lip's inner midpoint: inside the open mouth
    x, y = int(round(mouth[0])), int(round(mouth[1])) + 6
    inside = images[True][1][y, x].astype(int)
    assert np.abs(images[False][1][y, x].astype(int) - bg).max() <= 2  # without: the background
    assert inside[0] > inside[2] + 8 and inside.max() < 120  # with: dark and red
    # shut: only the seam where the lips meet (a pixel wide) shows it
    shut = np.count_nonzero(np.any(images[True][0] != images[False][0], axis=2))
    opened = np.count_nonzero(np.any(images[True][1] != images[False][1], axis=2))
    assert shut < 0.1 * opened, (shut, opened)
    ict = load_face()
    with Renderer(ict.mesh, ict.landmarks, (64, 48), RenderOptions(occlusion=False)) as r:
        assert r.socket is None


def test_two_renderers_alive_at_once_each_draw_their_own(face):
    """OpenGL calls go to the thread's current context: a renderer made before another one
    still draws its own picture (each makes its context current)."""
    opts = RenderOptions(occlusion=False)
    profile = replace(opts, view="profile")
    with Renderer(face.mesh, face.landmarks, (96, 72), opts) as alone:
        front = alone.render()
    with Renderer(face.mesh, face.landmarks, (96, 72), profile) as alone:
        side = alone.render()
    with Renderer(face.mesh, face.landmarks, (96, 72), opts) as a, \
            Renderer(face.mesh, face.landmarks, (96, 72), profile) as b:
        assert np.array_equal(a.render(), front)
        assert np.array_equal(b.render(), side)
        assert np.array_equal(a.render(), front)
