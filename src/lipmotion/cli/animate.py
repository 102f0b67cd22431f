"""``lipmotion animate [INPUT] -o OUT.mp4``: the talking head, with the speech, as a video."""

from __future__ import annotations

import argparse
import sys

from ..controls import MAX_VIDEO_FPS
from .common import (
    add_face_options,
    add_mapping_options,
    add_transcript_options,
    face_of,
    fps_option,
    mapping_of,
    report_alignment,
    size_option,
    transcript_of,
)


def register(sub: argparse._SubParsersAction) -> None:
    from ..pipeline import DEMO_OUTPUT

    p = sub.add_parser(
        "animate",
        help="speech -> talking-head video (MP4, H.264 + AAC); no input: the bundled sample",
        description="Drive a face (the built-in head or --mesh) with the speech and render it "
        "with OpenGL to an MP4 with the speech muxed in. Frame k shows the face at time k/fps. "
        f"With no INPUT, animates the bundled sample into {DEMO_OUTPUT}; without -o, writes "
        "<INPUT name>.lipmotion.mp4 in the current folder.",
    )
    p.add_argument("input", nargs="?", help="speech recording (default: the bundled sample)")
    p.add_argument("-o", "--output", default=None,
                   help=f"output video (default: <INPUT name>.lipmotion.mp4 here; {DEMO_OUTPUT} for "
                        "the bundled sample)")
    p.add_argument("--fps", type=float, default=30.0, help="frames per second (default 30)")
    p.add_argument("--size", default="640x480", help="WIDTHxHEIGHT in pixels (default 640x480)")
    p.add_argument("--view", default="front", choices=("front", "three-quarter", "profile", "three_quarter"),
                   help="camera: front, three-quarter (three_quarter) or profile (default front)")
    p.add_argument("--antialias", default="auto", choices=("auto", "fxaa", "msaa", "none"),
                   help="edge smoothing: auto (FXAA on a software renderer, MSAA on a GPU), "
                   "or none for the fastest render")
    p.add_argument("--seed", type=int, default=0,
                   help="seeds the blinks and head motion (same seed, same video; default 0)")
    p.add_argument("--still", action="store_true", help="no blinks and no head motion")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    add_face_options(p)
    add_mapping_options(p)
    add_transcript_options(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from ..pipeline import animate, default_video_output
    from ..render.options import RenderOptions

    if args.output is None:
        args.output = default_video_output(args.input)
    fps, size = fps_option(args.fps, MAX_VIDEO_FPS), size_option(args.size)
    profile, model = mapping_of(args)
    info = animate(
        args.input, args.output, face=face_of(args), profile=profile, mode=args.mode, model=model,
        fps=fps, size=size, quiet=args.quiet or not sys.stderr.isatty(), seed=args.seed,
        still=args.still, transcript=transcript_of(args), language=args.language,
        render_options=RenderOptions(view=args.view, antialias=args.antialias),
    )
    audio = f", speech {info.audio_duration:.2f} s" if info.audio_duration else ""
    print(f"{args.output}: {info.n_frames} frames at {info.fps:g} frames/s, "
          f"{info.duration:.2f} s{audio}")
    report_alignment(info.alignment)
    return 0
