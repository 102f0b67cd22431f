"""The main jobs end to end, as library calls (the CLI's `animate` and `pose`).

    import lipmotion
    lipmotion.animate("speech.wav", "talk.mp4")                # the built-in head
    lipmotion.animate("speech.wav", "talk.mp4", mesh="my_face.obj", landmarks="my_face.landmarks.json")
    lipmotion.pose({"risorius_left": 0.6, "jaw_angle": 12}, "pose.png")
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import TYPE_CHECKING

from .audio import sample_path
from .controls import MAX_VIDEO_FPS, ControlVector, check_control, check_fps
from .errors import LipmotionError
from .io import is_stream, refuse_overwriting_inputs, require_file

if TYPE_CHECKING:
    from .render.options import RenderOptions

#: Where `lipmotion animate` with no input writes.
DEMO_OUTPUT = "lipmotion-demo.mp4"
#: Image suffixes `pose` renders; mesh suffixes it writes the deformed mesh to.
IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg")
MESH_SUFFIXES = (".obj", ".ply", ".glb", ".stl")


def parse_size(text: str) -> tuple[int, int]:
    """'640x480' -> (640, 480), with a clear error."""
    try:
        w, h = (int(v) for v in str(text).lower().split("x"))
    except ValueError:
        raise LipmotionError(f"size {text!r}: write it as WIDTHxHEIGHT, e.g. 640x480") from None
    if not (16 <= w <= 8192 and 16 <= h <= 8192):
        raise LipmotionError(f"size {text!r}: width and height must be 16-8192 pixels")
    return w, h


def animate(
    input: str | os.PathLike | None = None,
    output: str | os.PathLike = DEMO_OUTPUT,
    *,
    mesh: str | os.PathLike | None = None,
    landmarks: str | os.PathLike | None = None,
    rig: str | os.PathLike | None = None,
    profile=None,
    mode: str = "offline",
    model=None,
    fps: float = 30.0,
    size: tuple[int, int] = (640, 480),
    quiet: bool = False,
    seed: int = 0,
    still: bool = False,
    transcript: str | os.PathLike | None = None,
    language: str = "en-us",
    render_options: RenderOptions | None = None,
):
    """Speech -> a talking-face MP4 (H.264 video + the speech as AAC).

    Parameters
    ----------
    input : path, optional
        The speech (any file :func:`lipmotion.audio.load` reads); default: the
        bundled sample.
    output : path
        The MP4 to write (atomically).
    mesh, landmarks, rig : path, optional
        The face (default: the built-in head); see :func:`lipmotion.face.rig.load_face`.
    profile : Profile or path, optional
        A speaker profile from ``lipmotion calibrate``.
    mode : {"offline", "causal"}
        Offline anticipates the sound with a bounded look-ahead.
    model : FrameModel or path, optional
        The mapping's frame model: a model file or a folder written by
        ``tools/train_mapping.py`` (:func:`lipmotion.mapping.load_model`); default: the
        shipped one of ``mode``.
    fps : float
        Video frames per second: frame k shows the face at time k / fps.
    size : (int, int)
        Width, height in pixels.
    quiet : bool
        No progress bar.
    seed : int
        Seeds the blinks and head motion (:func:`speech_life`): the same seed, the same video.
    still : bool
        No blinks and no head motion.
    transcript : str, path or None
        The words spoken (a ``str`` is the text, a ``pathlib.Path`` a UTF-8 file): the phones
        drive the lips where they fit the audio (:mod:`lipmotion.transcript`).
    language : str
        The transcript's espeak-ng language (``en-us``: pocketsphinx; others: DTW).
    render_options : lipmotion.render.RenderOptions, optional
        How the face is drawn (view, zoom, anti-aliasing, ...); default ``RenderOptions()``.

    Returns
    -------
    lipmotion.render.video.VideoInfo
        With ``alignment`` set where a transcript was given.
    """
    import dataclasses

    from .face.rig import load_face
    from .mapping import as_model, speech_to_track_aligned
    from .render.video import render_track

    source = Path(input) if input is not None else sample_path()
    require_file(source, "audio file")
    refuse_overwriting_inputs(output, [source])
    if not is_stream(output) and not str(output).lower().endswith((".mp4", ".m4v", ".mov")):
        raise LipmotionError(f"{output}: the video is H.264/AAC; name it .mp4")
    fps = check_fps(fps, MAX_VIDEO_FPS)
    model = as_model(model, mode)
    face = load_face(mesh, landmarks, rig)
    track, alignment = speech_to_track_aligned(source, profile, mode, model, transcript, language)
    life = None if still else speech_life(track, source, seed)
    info = render_track(face, track, output, fps=fps, size=size, audio_path=source,
                        quiet=quiet, life=life, options=render_options)
    return dataclasses.replace(info, alignment=alignment)


def speech_energy(source, times):
    """RMS energy of the speech in 25-ms windows centred at ``times`` (seconds)."""
    import numpy as np

    from .audio import load

    audio = load(source)
    x = np.asarray(audio.samples, dtype=np.float64)
    if x.ndim > 1:
        x = x.mean(axis=1)
    half = max(int(0.0125 * audio.rate), 1)
    c = np.concatenate([[0.0], np.cumsum(x * x)])
    centre = np.clip((np.asarray(times) * audio.rate).astype(int), 0, len(x))
    lo, hi = np.clip(centre - half, 0, len(x)), np.clip(centre + half, 0, len(x))
    return np.sqrt((c[hi] - c[lo]) / np.maximum(hi - lo, 1))


def speech_life(track, source=None, seed: int = 0):
    """Blinks and head motion for a control track, from the speech's energy when given."""
    from .face.life import life_track

    energy = speech_energy(source, track.times) if source is not None else None
    return life_track(track, seed=seed, energy=energy)


def still_render_options(**options) -> RenderOptions:
    """The :class:`~lipmotion.render.RenderOptions` of a still picture, ``options`` set in them.

    MSAA unless ``antialias`` says otherwise: a still can afford it (a video on
    a software rasteriser takes FXAA, about a third of the cost).
    """
    from .render.options import RenderOptions

    return RenderOptions(**{"antialias": "msaa", **options})


def pose(
    controls: dict[str, float] | ControlVector,
    output: str | os.PathLike,
    *,
    mesh: str | os.PathLike | None = None,
    landmarks: str | os.PathLike | None = None,
    rig: str | os.PathLike | None = None,
    size: tuple[int, int] = (640, 480),
    render_options: RenderOptions | None = None,
) -> Path:
    """One control vector on a face: a still image (.png/.jpg) or the deformed mesh.

    Parameters
    ----------
    controls : dict or ControlVector
        e.g. ``{"risorius_left": 0.6, "jaw_angle": 12}``; unnamed controls are 0.
    output : path
        ``.png``/``.jpg`` renders a still; ``.obj``/``.ply``/``.glb``/``.stl``
        writes the deformed mesh (same vertex order as the input mesh).
    size : (int, int)
        Width, height of a still, pixels.
    render_options : lipmotion.render.RenderOptions, optional
        How a still is drawn; default :func:`still_render_options`.
    """
    from .face.mesh import save_mesh
    from .face.rig import load_face

    if not isinstance(controls, ControlVector):
        for name, value in controls.items():
            check_control(name, value)
    v = controls if isinstance(controls, ControlVector) else ControlVector.from_dict(controls)
    suffix = Path(output).suffix.lower()
    if suffix not in IMAGE_SUFFIXES + MESH_SUFFIXES:
        raise LipmotionError(
            f"{output}: unknown output type {suffix!r}; use an image "
            f"({', '.join(IMAGE_SUFFIXES)}) or a mesh ({', '.join(MESH_SUFFIXES)})"
        )
    face = load_face(mesh, landmarks, rig)
    vertices = face.rig.deform_frame(v)
    if suffix in MESH_SUFFIXES:
        return save_mesh(face.mesh, output, vertices=vertices)
    from PIL import Image

    from .io import atomic_output
    from .render.gl import Renderer

    options = still_render_options() if render_options is None else render_options
    # probing the posed vertices lets the renderer decide back-face culling on what is
    # actually shown (an open mouth, open meshes)
    with Renderer(face.mesh, face.landmarks, size, options, probe_vertices=[vertices]) as renderer:
        image = renderer.render(vertices)
    with atomic_output(output) as tmp:
        Image.fromarray(image).save(tmp, format="JPEG" if suffix != ".png" else "PNG")
    return Path(output)
