"""From speech to muscles: the paper's mapping V_m = f(c_m, l_m).

    from lipmotion.mapping import map_features, speech_to_track, Mapper, load_profile
    track = speech_to_track("speech.wav")                    # offline, default speaker
    track = speech_to_track(audio, mode="causal", profile="me.json")
    track = map_features(features, profile=None, mode="offline")

    live = Mapper(mode="causal")                             # streaming
    for block in blocks:
        frames = live.push(analyzer.push(block))             # ControlTrack of the final frames
    frames = live.push(analyzer.flush()); rest = live.flush()

No speech recognition and no phonemes: loudness (adaptive noise floor and
gain) decides how far the mouth opens, the LPC cepstrum shapes the lips (open
vs close, rounded vs spread, lips closed on p/b/m) through a small network
trained on aligned synthetic speech in six languages (``tools/train_mapping.py``),
and per-muscle attack/release dynamics keep the motion smooth.

With a transcript (``speech_to_track(..., transcript="...", language="de")``, ``lipsync``
likewise), the words' aligned phones drive the muscles where they fit the audio:
:mod:`lipmotion.transcript`.
"""

from __future__ import annotations

import os

from ..controls import ControlTrack
from .mapper import MODES, Mapper, first_speech_frame, map_features
from .model import TARGET_NAMES, FrameModel, as_model, default_model, load_model
from .profile import Profile, as_profile, load_profile

#: The language of a transcript when none is given (US English, aligned by pocketsphinx).
DEFAULT_LANGUAGE = "en-us"

__all__ = [
    "DEFAULT_LANGUAGE",
    "MODES",
    "TARGET_NAMES",
    "FrameModel",
    "Mapper",
    "Profile",
    "as_model",
    "as_profile",
    "default_model",
    "first_speech_frame",
    "lipsync",
    "load_model",
    "load_profile",
    "map_features",
    "speech_to_track",
    "speech_to_track_aligned",
]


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
        The frame model: a model file or a folder written by ``tools/train_mapping.py``
        (:func:`load_model`); None: the shipped one of ``mode``.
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
    track, _ = speech_to_track_aligned(source, profile, mode, model, transcript, language)
    return track.resample(fps) if fps else track


def speech_to_track_aligned(source, profile=None, mode: str = "offline", model=None,
                            transcript: str | os.PathLike | None = None,
                            language: str = DEFAULT_LANGUAGE):
    """:func:`speech_to_track` at 100 frames/s, and how the transcript was aligned.

    Returns
    -------
    (ControlTrack, TranscriptAlignment or None)
        None without a transcript (:class:`lipmotion.transcript.TranscriptAlignment`).
    """
    from ..audio import ANALYSIS_RATE, Audio
    from ..features import analyze, analyze_file

    if transcript is not None:  # bad words or language fail before the audio is read
        from ..transcript import check_language, read_transcript

        transcript = read_transcript(transcript)
        language = check_language(language)
    if isinstance(source, Audio):
        features = analyze(source.at_rate(ANALYSIS_RATE))
    else:  # a file: read and analysed block by block, so memory stays bounded
        features = analyze_file(source, rate=ANALYSIS_RATE, float32=True)
    profile = as_profile(profile)
    model = as_model(model, mode)
    track = map_features(features, profile=profile, mode=mode, model=model)
    if transcript is None:
        return track, None
    from ..transcript import transcript_track

    return transcript_track(source, features, track, transcript, language, model,
                            profile or Profile(), mode)


def lipsync(source, profile: Profile | str | os.PathLike | None = None, mode: str = "offline",
            mesh: str | os.PathLike | None = None, landmarks: str | os.PathLike | None = None,
            rig: str | os.PathLike | None = None,
            model: FrameModel | str | os.PathLike | None = None, face=None,
            transcript: str | os.PathLike | None = None, language: str = DEFAULT_LANGUAGE):
    """Speech -> control track + mouth measures on a face: what ``lipmotion analyze`` writes.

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

    Returns
    -------
    lipmotion.export.LipSyncResult
        ``track`` at 100 frames/s, ``mouth`` measured on the face, ``sound_file``, and with a
        transcript ``alignment`` (:class:`lipmotion.transcript.TranscriptAlignment`: the
        method used, the phones, where the audio-only mapping took over).
    """
    from ..export.base import LipSyncResult
    from ..face.rig import load_face
    from ..io import require_file

    if not hasattr(source, "samples"):
        require_file(source, "audio file")
    profile = as_profile(profile)
    model = as_model(model, mode)
    face = load_face(mesh, landmarks, rig) if face is None else face
    track, alignment = speech_to_track_aligned(source, profile, mode, model, transcript, language)
    mouth = face.rig.mouth_track(track)
    sound = "" if hasattr(source, "samples") else os.fspath(source)
    return LipSyncResult(track, mouth, sound, track.duration, alignment=alignment)
