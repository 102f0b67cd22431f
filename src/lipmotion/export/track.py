"""The control track itself, as CSV or JSON (``lipmotion analyze -o track.csv``).

Columns, one row per output frame (``fps``, default 30 frames/s):

=========================  ===============================================
column                     meaning
=========================  ===============================================
``time``                   seconds (frame k at k / fps)
11 muscle names            contraction, 0 = rest (``orbicularis_oris``,
                           ``risorius_left`` ... ``depressor_anguli_oris_right``,
                           :data:`~lipmotion.controls.MUSCLE_NAMES` order)
``jaw_angle``              degrees, 0 = closed
``lip_gap``                inner lip distance on the driven face, mesh units
``mouth_width``            corner-to-corner distance, mesh units
``lip_protrusion``         forward offset of the lips from rest, mesh units
=========================  ===============================================

The mouth columns are present when the result carries mouth measures (the
CLI always measures them on the built-in head or ``--mesh``). The JSON file is
``{"format": "lipmotion-track", "version": 1, "fps", "duration", "sound_file",
"columns": [...], "frames": [[...], ...], "face": {"face_size", "rest_lip_gap",
"rest_mouth_width"}}`` with the same columns; divide by ``face.face_size`` for
face-independent numbers.
"""

from __future__ import annotations

import csv
import json
import os
from dataclasses import dataclass
from pathlib import Path
from typing import ClassVar

import numpy as np

from ..controls import JAW_ANGLE, MUSCLE_NAMES
from ..io import atomic_output
from ..result import LipSyncResult
from .base import Exporter, output_times

MOUTH_COLUMNS: tuple[str, ...] = ("lip_gap", "mouth_width", "lip_protrusion")
TRACK_COLUMNS: tuple[str, ...] = ("time",) + MUSCLE_NAMES + (JAW_ANGLE,) + MOUTH_COLUMNS


def track_table(result: LipSyncResult, fps: float | None = 30.0) -> tuple[list[str], np.ndarray]:
    """Columns and rows (T, n) of a result sampled at ``fps`` (None: the track's own frames)."""
    times, _ = output_times(result.track, result.duration, fps)
    sampled = result.track.at(times)
    cols = [times, *sampled.contractions.T, sampled.jaw_angle]
    names = ["time", *MUSCLE_NAMES, JAW_ANGLE]
    mouth = result.mouth
    if mouth is not None:
        mt = np.asarray(mouth.times, dtype=np.float64)
        for name in MOUTH_COLUMNS:
            values = np.asarray(getattr(mouth, name), dtype=np.float64)
            cols.append(np.interp(times, mt, values) if mt.size else np.zeros(times.size))
            names.append(name)
    return names, np.column_stack(cols) if times.size else np.zeros((0, len(names)))


#: Rows of the track CSV formatted at once.
_CSV_BLOCK = 4096


@dataclass(frozen=True)
class TrackCsvExporter(Exporter):
    """The control track and mouth measures as CSV (header row, then one row per frame)."""

    name: ClassVar[str] = "track-csv"
    suffixes: ClassVar[tuple[str, ...]] = (".track.csv", ".csv")
    priority: ClassVar[int] = 1  # a plain .csv is the track, not ARKit's
    description: ClassVar[str] = "the control track: time, 11 contractions, jaw_angle, mouth measures (CSV)"
    fps: float | None = 30.0

    def write(self, result: LipSyncResult, path: str | os.PathLike) -> Path:
        names, rows = track_table(result, self.fps)
        # the rows formatted a block at a time with one %-format each (what csv.writer writes
        # for unquoted numbers, CRLF-terminated, 8 times as fast)
        line = ",".join(["%.6f"] + ["%.6g"] * (len(names) - 1)) + "\r\n"
        with atomic_output(path) as tmp, open(tmp, "w", encoding="utf-8", newline="") as f:
            csv.writer(f).writerow(names)
            for i in range(0, rows.shape[0], _CSV_BLOCK):
                block = rows[i: i + _CSV_BLOCK]
                f.write((line * block.shape[0]) % tuple(block.ravel().tolist()))
        return Path(path)


@dataclass(frozen=True)
class TrackJsonExporter(Exporter):
    """The control track and mouth measures as JSON (columns + rows)."""

    name: ClassVar[str] = "track-json"
    suffixes: ClassVar[tuple[str, ...]] = (".track.json", ".json")
    priority: ClassVar[int] = 1  # a plain .json is the track, not Rhubarb's
    description: ClassVar[str] = "the control track: time, 11 contractions, jaw_angle, mouth measures (JSON)"
    fps: float | None = 30.0

    def render(self, result: LipSyncResult) -> str:
        names, rows = track_table(result, self.fps)
        _, fps = output_times(result.track, result.duration, self.fps)
        doc: dict = {
            "format": "lipmotion-track", "version": 1, "fps": fps,
            "duration": round(float(result.duration), 6), "sound_file": result.sound_file,
            "columns": names,
            "frames": [[round(float(v), 6) for v in row] for row in rows],
        }
        if result.mouth is not None:
            doc["face"] = {
                "face_size": float(result.mouth.face_size),
                "rest_lip_gap": float(result.mouth.rest_lip_gap),
                "rest_mouth_width": float(result.mouth.rest_mouth_width),
            }
        return json.dumps(doc, separators=(",", ":")) + "\n"


#: Registered by :mod:`lipmotion.export` under their names.
EXPORTERS = (TrackCsvExporter(), TrackJsonExporter())
