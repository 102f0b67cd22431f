"""The main jobs end to end, as library calls (what the CLI's commands call).

    import lipmotion
    track = lipmotion.speech_to_track("speech.wav")            # the control track, 100 frames/s
    result = lipmotion.lipsync("speech.wav")                   # track + mouth + face: any exporter
    lipmotion.export.export(result, "cues.tsv")                # Rhubarb's TSV (by the suffix)
    lipmotion.animate("speech.wav", "talk.mp4")                # the built-in head
    lipmotion.animate("speech.wav", "talk.mp4", mesh="my_face.obj", landmarks="my_face.landmarks.json")
    lipmotion.pose({"risorius_left": 0.6, "jaw_angle": 12}, "pose.png")

These are the front door: a model, profile or face may be given as a path or as the object, and
each is resolved here once; the stages below (:mod:`lipmotion.mapping`, :mod:`lipmotion.face`,
:mod:`lipmotion.render`, :mod:`lipmotion.export`) take the built objects.
"""

from __future__ import annotations

import contextlib
import os
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from .audio import ANALYSIS_RATE, Audio, iter_blocks, resampled_length, sample_path
from .audio import info as audio_info
from .controls import MAX_VIDEO_FPS, ControlTrack, ControlVector, check_control, check_fps
from .errors import LipmotionError
from .face.life import life_track
from .face.mesh import save_mesh
from .face.rig import load_face
from .features import analyze, analyze_file
from .io import atomic_output, is_stream, refuse_folder, refuse_overwriting_inputs, require_file
from .mapping import FrameModel, Profile, as_model, as_profile, map_features, model_or_default
from .result import LipSyncResult
from .transcript import (
    DEFAULT_LANGUAGE,
    check_language,
    read_cues,
    read_transcript,
    speech_ahead,
    transcript_track,
)

if TYPE_CHECKING:
    from .render.options import RenderOptions

#: Where `lipmotion animate` with no input writes.
DEMO_OUTPUT = "lipmotion-demo.mp4"
#: Image suffixes `pose` renders; mesh suffixes it writes the deformed mesh to.
IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg")
MESH_SUFFIXES = (".obj", ".ply", ".glb", ".stl")


def default_video_output(input: str | os.PathLike | None) -> Path:
    """Where ``lipmotion animate`` writes without ``-o``: :data:`DEMO_OUTPUT` for the bundled
    sample, else ``<input name>.lipmotion.mp4`` in the current folder (a name of its own, so
    a take's own video beside its sound is never overwritten)."""
    return Path(DEMO_OUTPUT if input is None else f"{Path(input).stem}.lipmotion.mp4")


def speech_to_track(source, profile: Profile | str | os.PathLike | None = None,
                    mode: str = "offline", fps: float | None = None,
                    model: FrameModel | str | os.PathLike | None = None,
                    transcript: str | os.PathLike | None = None,
                    language: str = DEFAULT_LANGUAGE) -> ControlTrack:
    """Speech (a file path or an :class:`~lipmotion.audio.Audio`) -> control track.

    Parameters
    ----------
    source : path or Audio
        Any audio file :func:`lipmotion.audio.load` reads, or samples in memory
        (resampled to 11,025 Hz if needed).
    profile : Profile, path or None
        Speaker profile from ``lipmotion calibrate``.
    mode : {"offline", "causal"}
    fps : float, optional
        Resample the track to this frame rate (default: the analysis's 100 frames/s).
    model : FrameModel, path or None
        The frame model: a model file or a folder written by ``lipmotion train``
        (:func:`lipmotion.mapping.load_model`); None: the shipped one of ``mode``.
    transcript : str, path or None
        The words spoken: a ``str`` is the text, a path (``pathlib.Path``) a UTF-8 text file.
        Given, the phones drive the muscles (:mod:`lipmotion.transcript`); None: the
        audio-only mapping.
    language : str
        The transcript's language, an espeak-ng voice name (``en-us``: pocketsphinx; others:
        DTW against espeak-ng's speech).

    Returns
    -------
    ControlTrack
    """
    track, _ = speech_to_track_aligned(source, as_profile(profile), mode, as_model(model, mode),
                                       transcript, language)
    return track.resample(fps) if fps else track


def speech_to_track_aligned(source, profile: Profile | None = None, mode: str = "offline",
                            model: FrameModel | None = None,
                            transcript: str | os.PathLike | None = None,
                            language: str = DEFAULT_LANGUAGE):
    """:func:`speech_to_track` at 100 frames/s with the profile and model already built, and
    how the transcript was aligned.

    Returns
    -------
    (ControlTrack, TranscriptAlignment or None)
        None without a transcript (:class:`lipmotion.transcript.TranscriptAlignment`).
    """
    cues, ahead = None, contextlib.nullcontext()
    if transcript is not None:  # bad words or language fail before the audio is read
        words = read_transcript(transcript)  # checked first: size, encoding, words
        cues = read_cues(transcript)  # subtitles' timed cues (None for a text)
        transcript = words
        language = check_language(language)
        ahead = speech_ahead(source, words, language, cues)  # espeak-ng's, while this analyses
    with ahead:
        if isinstance(source, Audio):
            features = analyze(source.at_rate(ANALYSIS_RATE))
        else:  # a file: read and analysed block by block, so memory stays bounded
            features = analyze_file(source, rate=ANALYSIS_RATE, float32=True)
        model = model_or_default(model, mode)
        if transcript is None:
            return map_features(features, profile=profile, mode=mode, model=model), None
        # transcript mode reads the shipped offline frame model's outputs; when that is this
        # mapping's own model (and no profile changes its inputs), they come with the track
        own = mode == "offline" and profile is None and model is model_or_default(None, "offline")
        track, heard = map_features(features, mode=mode, model=model, return_outputs=True) if own \
            else (map_features(features, profile=profile, mode=mode, model=model), None)
        return transcript_track(source, features, track, transcript, language, model,
                                profile or Profile(), mode, heard=heard, cues=cues)


def lipsync(source, profile: Profile | str | os.PathLike | None = None, mode: str = "offline",
            mesh: str | os.PathLike | None = None, landmarks: str | os.PathLike | None = None,
            rig: str | os.PathLike | None = None,
            model: FrameModel | str | os.PathLike | None = None, face=None,
            transcript: str | os.PathLike | None = None, language: str = DEFAULT_LANGUAGE,
            life: bool = False, seed: int = 0) -> LipSyncResult:
    """Speech -> control track + mouth measures on a face: what every exporter writes.

    Parameters
    ----------
    source : path or Audio
    profile, mode, model
        As for :func:`speech_to_track`.
    mesh, landmarks, rig : path, optional
        The face to measure the mouth on (default: the built-in head); see
        :func:`lipmotion.face.rig.load_face`.
    face : lipmotion.face.rig.Face, optional
        A face already loaded (used instead of mesh, landmarks, rig: a batch loads it once).
    transcript : str, path or None
        The words spoken (a ``str`` is the text, a ``pathlib.Path`` a UTF-8 file): the phones
        drive the muscles where the alignment fits (:mod:`lipmotion.transcript`).
    language : str
        The transcript's espeak-ng language (``en-us``: pocketsphinx; others: DTW).
    life : bool
        Add blinks and head motion (:func:`speech_life`, seeded by ``seed``) for the formats
        that carry them (ARKit, glTF).

    Returns
    -------
    lipmotion.result.LipSyncResult
        ``track`` at 100 frames/s, ``mouth`` measured on ``face``, ``face``, ``sound_file``,
        ``life`` when asked, and with a transcript ``alignment``
        (:class:`lipmotion.transcript.TranscriptAlignment`: the method used, the phones, where
        the audio-only mapping took over).
    """

    if not isinstance(source, Audio):
        require_file(source, "audio file")
    profile = as_profile(profile)
    model = as_model(model, mode)
    face = load_face(mesh, landmarks, rig) if face is None else face
    track, alignment = speech_to_track_aligned(source, profile, mode, model, transcript, language)
    mouth = face.rig.mouth_track(track)
    sound = "" if isinstance(source, Audio) else os.fspath(source)
    motion = speech_life(track, source, seed) if life else None
    return LipSyncResult(track, mouth, sound, track.duration, life=motion, alignment=alignment,
                         face=face)


def animate(
    input: str | os.PathLike | None = None,
    output: str | os.PathLike = DEMO_OUTPUT,
    *,
    mesh: str | os.PathLike | None = None,
    landmarks: str | os.PathLike | None = None,
    rig: str | os.PathLike | None = None,
    face=None,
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
    face : lipmotion.face.rig.Face, optional
        A face already loaded (used instead of mesh, landmarks, rig).
    profile : Profile or path, optional
        A speaker profile from ``lipmotion calibrate``.
    mode : {"offline", "causal"}
        Offline anticipates the sound with a bounded look-ahead.
    model : FrameModel or path, optional
        The mapping's frame model: a model file or a folder written by
        ``lipmotion train`` (:func:`lipmotion.mapping.load_model`); default: the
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

    from .render.video import render_track

    source = Path(input) if input is not None else sample_path()
    require_file(source, "audio file")
    refuse_overwriting_inputs(output, [source])
    refuse_folder(output)
    if not is_stream(output) and not str(output).lower().endswith((".mp4", ".m4v", ".mov")):
        raise LipmotionError(f"{output}: the video is H.264/AAC; name it .mp4")
    fps = check_fps(fps, MAX_VIDEO_FPS)
    model = as_model(model, mode)
    face = load_face(mesh, landmarks, rig) if face is None else face
    track, alignment = speech_to_track_aligned(source, as_profile(profile), mode, model,
                                               transcript, language)
    life = None if still else speech_life(track, source, seed)
    info = render_track(face, track, output, fps=fps, size=size, audio_path=source,
                        quiet=quiet, life=life, options=render_options)
    return dataclasses.replace(info, alignment=alignment)


def speech_energy(source, times):
    """RMS energy of the speech in 25-ms windows centred at ``times`` (seconds).

    ``source``: a file (read at 11,025 Hz block by block, :func:`lipmotion.audio.iter_blocks`,
    so an hour costs no more memory than a minute) or an :class:`~lipmotion.audio.Audio`.
    """
    if isinstance(source, Audio):
        rate, n = source.rate, source.samples.shape[0]
        blocks = iter([np.asarray(source.samples)])
    else:
        from_rate, _, frames = audio_info(source)
        rate, n = ANALYSIS_RATE, resampled_length(frames, from_rate, ANALYSIS_RATE)
        blocks = iter_blocks(source, ANALYSIS_RATE)
    half = max(int(0.0125 * rate), 1)
    centre = np.clip((np.asarray(times) * rate).astype(int), 0, n)
    lo, hi = np.clip(centre - half, 0, n), np.clip(centre + half, 0, n)
    # the running sum of squares at the window edges, one block at a time: c[k] = sum x[:k]
    need, where = np.unique(np.concatenate([lo, hi]), return_inverse=True)
    c = np.zeros(need.size)
    carry, start, done = 0.0, 0, 0
    for block in blocks:
        x = np.asarray(block, dtype=np.float32).astype(np.float64)  # as load() keeps them
        if x.ndim > 1:
            x = x.mean(axis=1)
        run = np.cumsum(np.concatenate([[carry], x * x]))  # run[j] = c[start + j]
        end = start + x.size
        upto = int(np.searchsorted(need, end, side="right"))
        c[done:upto] = run[need[done:upto] - start]
        carry, start, done = float(run[-1]), end, upto
    c[done:] = carry
    c_lo, c_hi = c[where[: lo.size]], c[where[lo.size:]]
    return np.sqrt((c_hi - c_lo) / np.maximum(hi - lo, 1))


def speech_life(track, source=None, seed: int = 0):
    """Blinks and head motion for a control track, from the speech's energy when given."""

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
    face=None,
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
    mesh, landmarks, rig : path, optional
        The face (default: the built-in head); see :func:`lipmotion.face.rig.load_face`.
    face : lipmotion.face.rig.Face, optional
        A face already loaded (used instead of mesh, landmarks, rig).
    size : (int, int)
        Width, height of a still, pixels.
    render_options : lipmotion.render.RenderOptions, optional
        How a still is drawn; default :func:`still_render_options`.
    """

    if not isinstance(controls, ControlVector):
        for name, value in controls.items():
            check_control(name, value)
    v = controls if isinstance(controls, ControlVector) else ControlVector.from_dict(controls)
    refuse_folder(output)
    suffix = Path(output).suffix.lower()
    if suffix not in IMAGE_SUFFIXES + MESH_SUFFIXES:
        raise LipmotionError(
            f"{output}: unknown output type {suffix!r}; use an image "
            f"({', '.join(IMAGE_SUFFIXES)}) or a mesh ({', '.join(MESH_SUFFIXES)})"
        )
    face = load_face(mesh, landmarks, rig) if face is None else face
    vertices = face.rig.deform_frame(v)
    if suffix in MESH_SUFFIXES:
        return save_mesh(face.mesh, output, vertices=vertices)
    from PIL import Image

    from .render.gl import Renderer

    options = still_render_options() if render_options is None else render_options
    # probing the posed vertices lets the renderer decide back-face culling on what is
    # actually shown (an open mouth, open meshes)
    with Renderer(face.mesh, face.landmarks, size, options, probe_vertices=[vertices]) as renderer:
        image = renderer.render(vertices)
    with atomic_output(output) as tmp:
        Image.fromarray(image).save(tmp, format="JPEG" if suffix != ".png" else "PNG")
    return Path(output)
