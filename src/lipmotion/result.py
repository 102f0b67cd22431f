"""The result of lip sync on one recording: what every exporter, renderer and streamer reads.

:func:`lipmotion.pipeline.lipsync` builds it; :mod:`lipmotion.export` writes it in any format.
It sits above the face stage (it holds the face's mouth measures) and below render, export and
live, which all read it.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .controls import ControlTrack
from .errors import LipmotionError
from .face.measures import MouthTrack


@dataclass(frozen=True)
class LipSyncResult:
    """Everything an exporter may need about one analysed recording.

    Attributes
    ----------
    track : ControlTrack
        The muscle contractions and jaw angle over time (the mapping's output).
    mouth : MouthTrack or None
        Mouth measures of the face driven by ``track`` (``face.rig.mouth_track``).
        Mouth cues and visemes need it; ARKit weights use it for ``mouthClose``
        when present.
    sound_file : str
        Path of the analysed recording as the user gave it ("" when there is
        none, e.g. a microphone); Rhubarb's formats write its absolute form.
    duration : float or None
        Length of the recording in seconds; None takes ``track.duration``.
    life : LifeTrack or None
        Blinks and head motion (:func:`lipmotion.face.life.life_track`), for the
        formats that carry them (ARKit's eye blinks and head angles); None: none.
    alignment : TranscriptAlignment or None
        With a transcript (:mod:`lipmotion.transcript`): the aligned phones, the method and
        where the audio-only mapping was used; the Rhubarb cues read the phones. None: the
        audio-only mapping.
    face : Face or None
        The face the track drove (:func:`lipmotion.face.rig.load_face`), for the formats that
        carry the mesh (glTF); None: not kept.
    """

    track: ControlTrack
    mouth: MouthTrack | None = None
    sound_file: str = ""
    duration: float | None = None
    life: object | None = None
    alignment: object | None = None
    face: object | None = None

    def __post_init__(self) -> None:
        if not isinstance(self.track, ControlTrack):
            raise TypeError("LipSyncResult.track must be a ControlTrack")
        if self.mouth is not None and not isinstance(self.mouth, MouthTrack):
            raise TypeError("LipSyncResult.mouth must be a MouthTrack or None")
        duration = self.track.duration if self.duration is None else self.duration
        duration = float(duration)
        if not np.isfinite(duration) or duration < 0:
            raise LipmotionError(f"the recording's duration must be >= 0 seconds, got {duration}")
        object.__setattr__(self, "duration", duration)
        object.__setattr__(self, "sound_file", os.fspath(self.sound_file or ""))

    def absolute_sound_file(self) -> str:
        """The sound file's absolute path (not resolved, like std::filesystem::absolute)."""
        return str(Path(self.sound_file).absolute()) if self.sound_file else ""
