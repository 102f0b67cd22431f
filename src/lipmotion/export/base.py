"""The one exporter interface and the lip state it reads.

Every output format of lipmotion (Rhubarb mouth cues, visemes, ARKit weights,
the control track itself) is an :class:`Exporter`: an object with a ``name``
(``"rhubarb-tsv"``), the file ``suffixes`` it is chosen for, and
``write(result, path)``, which writes one :class:`~lipmotion.result.LipSyncResult` to one file
atomically (a temporary file beside ``path``, renamed on success). Options of a
format (Rhubarb's extended shapes, the Moho frame rate, an output frame rate)
are fields of the exporter, a frozen dataclass, so a configured exporter is
``dataclasses.replace(exporter, fps=30)``, like Rhubarb Lip Sync's exporters,
which are constructed with their options and then asked to export.

:class:`LipState` is the lip state every cue and viseme classifier reads: the
mouth measures of the deformed mesh (lip gap, mouth width, lip protrusion,
normalised by the rig's face size) and the controls (contractions, jaw angle),
sampled on one time grid.
"""

from __future__ import annotations

import abc
import dataclasses
import functools
import json
import os
from dataclasses import dataclass
from pathlib import Path
from typing import ClassVar

import numpy as np

from ..controls import MUSCLE_NAMES, ControlTrack, check_fps, frame_times
from ..errors import LipmotionError
from ..face.measures import MouthTrack
from ..io import atomic_output
from ..result import LipSyncResult

#: Contraction and jaw angle (degrees) below which the face is idle (at or returning to rest).
ACTIVE_CONTRACTION: float = 0.1
ACTIVE_JAW_DEG: float = 1.5
#: A rest shorter than this inside speech is a closure or a stop, not a pause, seconds.
IDLE_MIN_S: float = 0.12
#: Opening (over face size) at or under which the lips count as closed, and the share of the
#: recording's open mouth under which they do too (:meth:`LipState.lips_closed`).
CLOSED_GAP: float = 0.03
CLOSED_SHARE: float = 0.15


def _interp(times: np.ndarray, xp: np.ndarray, fp: np.ndarray, fill: float) -> np.ndarray:
    if xp.size == 0:
        return np.full(times.shape, fill, dtype=np.float64)
    return np.interp(times, xp, np.asarray(fp, dtype=np.float64))


@dataclass(frozen=True)
class LipState:
    """The lip state on one time grid: mouth measures and controls.

    Attributes
    ----------
    times : ndarray, shape (T,)
        Seconds.
    gap : ndarray, shape (T,)
        Lip gap / face size (0 = lips touching, ~0.5 = wide open).
    width : ndarray, shape (T,)
        Mouth width / rest width (1 = rest, > 1 spread, < 1 rounded).
    protrusion : ndarray, shape (T,)
        Lip protrusion / face size (positive = forward).
    contractions : ndarray, shape (T, 11)
        Muscle contractions in :data:`~lipmotion.controls.MUSCLE_NAMES` order.
    jaw_angle : ndarray, shape (T,)
        Degrees.
    rest_gap : float
        Lip gap / face size of the rest face (0 where the lips meet at rest).
    """

    times: np.ndarray
    gap: np.ndarray
    width: np.ndarray
    protrusion: np.ndarray
    contractions: np.ndarray
    jaw_angle: np.ndarray
    rest_gap: float = 0.0

    @classmethod
    def sample(cls, track: ControlTrack, mouth: MouthTrack, times: np.ndarray) -> LipState:
        """Sample ``track`` and ``mouth`` at ``times`` (linear, held at the ends)."""
        times = np.asarray(times, dtype=np.float64)
        controls = track.at(times)
        mt = np.asarray(mouth.times, dtype=np.float64)
        gap = _interp(times, mt, mouth.lip_gap_norm, mouth.rest_lip_gap / mouth.face_size)
        width = _interp(times, mt, mouth.mouth_width_norm, 1.0)
        prot = _interp(times, mt, mouth.lip_protrusion_norm, 0.0)
        return cls(times, gap, width, prot, controls.contractions, controls.jaw_angle,
                   float(mouth.rest_lip_gap / mouth.face_size))

    @property
    def opening(self) -> np.ndarray:
        """How far the lips are apart beyond their rest gap, over face size, shape (T,)."""
        return np.maximum(self.gap - self.rest_gap, 0.0)

    @functools.cached_property
    def active(self) -> np.ndarray:
        """Whether the face is moving (speech), not at or returning to rest, shape (T,) bool."""
        return (np.max(np.abs(self.contractions), axis=1, initial=0.0) >= ACTIVE_CONTRACTION) | (
            np.abs(self.jaw_angle) >= ACTIVE_JAW_DEG)

    @functools.cached_property
    def speaking(self) -> np.ndarray:
        """:attr:`active`, with rests shorter than :data:`IDLE_MIN_S` inside speech filled in:
        a p/b/m shuts the jaw and relaxes every muscle for a moment, which is no pause."""
        speaking = self.active.copy()  # cached: the cue, viseme and ARKit steps all read it
        if self.times.size < 2 or not speaking.any():
            return speaking
        dt = float(np.median(np.diff(self.times)))
        edges = np.flatnonzero(np.diff(speaking.astype(np.int8)))
        starts, ends = edges[speaking[edges]] + 1, edges[~speaking[edges]] + 1  # rest runs
        for a in starts:
            k = int(np.searchsorted(ends, a, side="right"))  # the rest's end, if speech follows
            if k < ends.size and (ends[k] - a) * dt < IDLE_MIN_S:
                speaking[a:ends[k]] = True
        return speaking

    def lips_closed(self) -> np.ndarray:
        """Where the lips meet in speech (p, b, m), shape (T,) bool.

        Speaking frames (:attr:`speaking`) whose opening is at most :data:`CLOSED_GAP` face sizes or
        :data:`CLOSED_SHARE` of the recording's open mouth (the 95th percentile of the
        opening over speaking frames), whichever is larger: a short bilabial that the
        mouth closes to within 15 % of its open gap is a closure, as the eye reads it.
        """
        opening, speaking = self.opening, self.speaking
        ref = float(np.percentile(opening[speaking], 95)) if speaking.any() else 0.0
        return speaking & (opening <= max(CLOSED_GAP, CLOSED_SHARE * ref))

    def muscle(self, name: str) -> np.ndarray:
        """One muscle's contraction, shape (T,)."""
        return self.contractions[:, MUSCLE_NAMES.index(name)]

    def pair(self, stem: str) -> np.ndarray:
        """Mean contraction of ``stem_left`` and ``stem_right``, shape (T,)."""
        return 0.5 * (self.muscle(f"{stem}_left") + self.muscle(f"{stem}_right"))


def require_mouth(result: LipSyncResult, what: str) -> MouthTrack:
    """The result's mouth measures, or a clear error naming what needs them."""
    if result.mouth is None:
        raise LipmotionError(
            f"{what} needs the mouth measures of the driven face; build the result with "
            "mouth=face.rig.mouth_track(track)"
        )
    return result.mouth


def output_times(track: ControlTrack, duration: float, fps: float | None) -> tuple[np.ndarray, float | None]:
    """Output frame times and their rate.

    With ``fps`` None the track's own frames are kept when they are evenly
    spaced (their rate is returned), otherwise the track is sampled at 60
    frames/s. With ``fps`` given, the frame grid of :func:`lipmotion.controls.frame_times`
    from 0 to ``duration``.
    """
    if fps is not None:
        fps = check_fps(fps)
        return frame_times(duration, fps), fps
    times = track.times
    if times.size >= 2:
        dt = np.diff(times)
        if np.allclose(dt, dt[0], rtol=1e-6, atol=1e-9) and dt[0] > 0:
            return times.copy(), float(1.0 / dt[0])
    elif times.size == 1:
        return times.copy(), None
    return output_times(track, duration, 60.0)


class Exporter(abc.ABC):
    """One output format: a name, its file suffixes, and an atomic ``write``.

    Subclasses are frozen dataclasses whose fields are the format's options;
    they set the class attributes ``name``, ``suffixes`` (most specific first,
    e.g. ``(".visemes.json",)``) and ``description`` and implement
    :meth:`render` (the file's text) or override :meth:`write`. ``priority`` breaks a tie
    between formats whose longest matching suffixes are equally long (the control track
    takes a plain ``.csv`` or ``.json``); ``carries_life`` says whether it writes the blinks and
    head motion.
    """

    name: ClassVar[str]
    suffixes: ClassVar[tuple[str, ...]]
    description: ClassVar[str] = ""
    priority: ClassVar[int] = 0
    #: Whether the format carries the result's blinks and head motion (``LipSyncResult.life``):
    #: the others need not compute them.
    carries_life: ClassVar[bool] = False

    def render(self, result: LipSyncResult) -> str:
        """The whole output file as text."""
        raise NotImplementedError(f"{type(self).__name__} writes files directly")

    def write(self, result: LipSyncResult, path: str | os.PathLike) -> Path:
        """Write ``result`` to ``path`` atomically (nothing is left on failure)."""
        text = self.render(result)
        with atomic_output(path) as tmp, open(tmp, "w", encoding="utf-8", newline="") as f:
            f.write(text)
        return Path(path)

    @classmethod
    def option_names(cls) -> tuple[str, ...]:
        """Names of the format's options (the dataclass fields)."""
        if dataclasses.is_dataclass(cls):
            return tuple(f.name for f in dataclasses.fields(cls))
        return ()

    def with_options(self, **options) -> Exporter:
        """A copy with some options changed; None values are ignored.

        An option the format does not have raises :class:`LipmotionError`
        listing the ones it has.
        """
        options = {k: v for k, v in options.items() if v is not None}
        if not options:
            return self
        known = self.option_names()
        unknown = sorted(set(options) - set(known))
        if unknown:
            have = ", ".join(known) if known else "none"
            raise LipmotionError(
                f"format {self.name} has no option {', '.join(unknown)}; its options: {have}"
            )
        return dataclasses.replace(self, **options)


def json_document(header: dict, frames_key: str, frames: list) -> str:
    """A JSON object with one line per entry of its frame list (readable, compact).

    ``header``'s items come first, then ``frames_key`` with ``frames``.
    """
    parts = [f"  {json.dumps(k)}: {json.dumps(v, separators=(', ', ': '))}" for k, v in header.items()]
    body = ",\n".join(f"    {json.dumps(f, separators=(',', ':'))}" for f in frames)
    parts.append(f"  {json.dumps(frames_key)}: [\n{body}\n  ]" if frames else f"  {json.dumps(frames_key)}: []")
    return "{\n" + ",\n".join(parts) + "\n}\n"
