"""From speech to muscles: the paper's mapping V_m = f(c_m, l_m).

    from lipmotion.mapping import map_features, Mapper, load_model, load_profile
    track = map_features(features)                           # offline, default speaker
    track = map_features(features, profile=load_profile("me.json"), mode="causal")

    live = Mapper(mode="causal")                             # streaming
    for block in blocks:
        frames = live.push(analyzer.push(block))             # ControlTrack of the final frames
    frames = live.push(analyzer.flush()); rest = live.flush()

No speech recognition and no phonemes: loudness (adaptive noise floor and
gain) decides how far the mouth opens, the LPC cepstrum shapes the lips (open
vs close, rounded vs spread, lips closed on p/b/m) through a small network
trained on aligned synthetic and natural speech (``tools/train_mapping.py``; an energy
valley closes the lips too: :class:`ClosureValley`), and per-muscle attack/release dynamics
keep the motion smooth.

From a recording to a track, with or without a transcript: :func:`lipmotion.pipeline.speech_to_track`
and :func:`lipmotion.pipeline.lipsync`.
"""

from __future__ import annotations

from .mapper import (
    DEFAULT_GATE,
    DEFAULT_VALLEY,
    MODES,
    ClosureValley,
    Mapper,
    SpeechGate,
    first_speech_frame,
    last_speech_frame,
    map_features,
    speech_frames,
)
from .model import TARGET_NAMES, FrameModel, as_model, default_model, load_model, model_or_default
from .profile import Profile, as_profile, load_profile

__all__ = [
    "DEFAULT_GATE",
    "DEFAULT_VALLEY",
    "MODES",
    "ClosureValley",
    "SpeechGate",
    "TARGET_NAMES",
    "FrameModel",
    "Mapper",
    "Profile",
    "as_model",
    "as_profile",
    "default_model",
    "first_speech_frame",
    "last_speech_frame",
    "load_model",
    "load_profile",
    "map_features",
    "speech_frames",
    "model_or_default",
]
