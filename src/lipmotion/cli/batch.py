"""``lipmotion batch INPUT... -o DIR``: many recordings, one output each, on every core or a Dask
cluster (:func:`lipmotion.jobs.batch`)."""

from __future__ import annotations

import argparse
import sys

from ..controls import MAX_FPS, MAX_VIDEO_FPS
from .common import add_face_options, add_mapping_options, add_transcript_options, fps_option


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "batch",
        help="analyse many recordings (files, folders, globs, list files) into one output each",
        description="Analyse every input (audio files, folders of them, glob patterns such as "
        "'lines/**/*.wav', or list files .txt/.lst with one path per line) and write one output "
        "per input under -o DIR, in any export format or as video. Outputs newer than their "
        "input are skipped (--force redoes them); a bad input is reported and skipped; "
        "DIR/batch-report.json lists every input's status, seconds, output and error. Exit "
        "status 0 only when every input succeeded.",
    )
    p.add_argument("inputs", nargs="+", metavar="INPUT", help="audio file, folder, glob or list file")
    p.add_argument("-o", "--output", required=True, metavar="DIR", help="output folder")
    p.add_argument("-f", "--format", default="track-csv",
                   help="an export format (track-csv, track-json, rhubarb-tsv, arkit-csv, ...; "
                   "see `lipmotion analyze --help`) or video (default track-csv)")
    p.add_argument("-j", "--jobs", type=int, default=None,
                   help="worker processes (default: every core)")
    p.add_argument("--force", action="store_true", help="redo outputs that are up to date")
    p.add_argument("--scheduler", metavar="tcp://HOST:8786",
                   help="run on this Dask cluster (pip install \"lipmotion[dask]\"; workers "
                   "must see the same paths)")
    p.add_argument("--fps", type=float, default=None,
                   help="output frames per second, for the formats that have one and video "
                   "(default 30, as analyze and animate)")
    p.add_argument("--extended-shapes", default=None, metavar="SHAPES",
                   help='Rhubarb formats: the extended mouth shapes, any of "GHX"')
    p.add_argument("--seed", type=int, default=0,
                   help="ARKit, glTF and video: seeds the blinks and head motion (default 0)")
    p.add_argument("--still", action="store_true",
                   help="ARKit, glTF and video: no blinks and no head motion")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    add_face_options(p)
    add_mapping_options(p)
    add_transcript_options(p, batch=True)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from ..jobs import REPORT_NAME, batch, batch_writer

    writer = batch_writer(args.format)  # None: video
    video = writer is None
    if args.fps is not None:
        fps = fps_option(args.fps, MAX_VIDEO_FPS if video else MAX_FPS)
    else:  # analyze's default, for the formats that have a frame rate (cue files have none)
        fps = None if video or "fps" not in writer.option_names() else 30.0
    options = {"fps": fps, "extended_shapes": args.extended_shapes}
    report = batch(args.inputs, args.output, args.format, jobs=args.jobs, force=args.force,
                   scheduler=args.scheduler, progress=not args.quiet and sys.stderr.isatty(),
                   mesh=args.mesh, landmarks=args.landmarks, rig=args.rig, profile=args.profile,
                   mode=args.mode, model=args.model, transcripts=args.transcripts,
                   language=args.language, seed=args.seed, still=args.still, **options)
    for r in report.results:
        if r.status == "failed":
            where = "" if r.error.startswith(r.input) else f"{r.input}: "
            print(f"lipmotion batch: {where}{r.error}", file=sys.stderr)
    print(f"{report.count('ok')} written, {report.count('skipped')} up to date, "
          f"{report.count('failed')} failed, in {report.seconds:.1f} s "
          f"({report.scheduler}, {report.jobs} jobs); report: {args.output}/{REPORT_NAME}")
    return 0 if report.ok else 1
