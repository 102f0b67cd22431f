"""``lipmotion analyze INPUT -o track.csv``: speech -> muscle contractions, jaw angle, mouth measures.

Calls :func:`lipmotion.pipeline.lipsync` and writes the result with an
exporter of :mod:`lipmotion.export`. The output format comes from ``-f`` or
the output's suffix: a plain ``.csv`` or ``.json`` is the control track
(``track-csv`` / ``track-json``: time, the 11 contractions by name,
jaw_angle in degrees, lip_gap, mouth_width, lip_protrusion); other suffixes
and names (``rhubarb-tsv``, ``arkit-csv``, ...) choose the other exporters.
"""

from __future__ import annotations

import argparse

from ..errors import LipmotionError
from .common import (
    add_face_options,
    add_mapping_options,
    add_transcript_options,
    fps_option,
    lipsync_of,
    report_alignment,
)


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "analyze",
        help="speech -> per-frame muscle contractions, jaw angle and mouth measures",
        description="Analyse speech and write, per output frame, the 11 muscle contractions, "
        "the jaw angle (degrees) and the mouth measures (lip gap, mouth width, lip protrusion) "
        "on the built-in head or --mesh. .csv/.json give the control track; -f picks another "
        "format.",
    )
    p.add_argument("input", help="speech recording (WAV, FLAC, MP3, M4A, a video's sound, ...)")
    p.add_argument("-o", "--output", required=True, help="output file, e.g. track.csv or track.json")
    p.add_argument("-f", "--format", default=None,
                   help="output format (default: from the suffix; .csv/.json = the control track)")
    p.add_argument("--fps", type=float, default=30.0,
                   help="output frames per second (default 30; 1-1000)")
    p.add_argument("--extended-shapes", default=None, metavar="SHAPES",
                   help='Rhubarb formats: the extended mouth shapes to use, any of "GHX" '
                   '(default "GHX", as Rhubarb; "" for none)')
    p.add_argument("--seed", type=int, default=0,
                   help="ARKit and glTF: seeds the blinks and head motion (default 0)")
    p.add_argument("--still", action="store_true",
                   help="ARKit and glTF: no blinks and no head rotation")
    add_face_options(p)
    add_mapping_options(p)
    add_transcript_options(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from .. import export
    from ..controls import frame_times

    fps = fps_option(args.fps)
    name = args.format or export.format_for_path(args.output)
    writer = export.get_writer(name)
    options = {"fps": fps} if "fps" in writer.option_names() else {}
    if args.extended_shapes is not None:
        if "extended_shapes" not in writer.option_names():
            raise LipmotionError(f"--extended-shapes applies to the Rhubarb formats, not {name}")
        options["extended_shapes"] = args.extended_shapes
    result = lipsync_of(args, life=writer.carries_life and not args.still)
    writer.with_options(**options).write(result, args.output)
    # the frame count for the formats with a frame grid (cue formats have none)
    frames = f"{frame_times(result.duration, fps).size} frames at {fps:g} frames/s, " if "fps" in options else ""
    print(f"wrote {args.output} ({name}, {result.duration:.2f} s, {frames}{args.mode})")
    report_alignment(result.alignment)
    return 0
