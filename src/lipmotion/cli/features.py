"""``lipmotion features INPUT -o OUT.csv|.npz``: the paper's speech analysis to a file."""

from __future__ import annotations

import argparse

from .. import features as F
from ..audio import ANALYSIS_RATE
from ..errors import LipmotionError
from ..io import is_stream, refuse_folder


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "features",
        help="analyse speech: short-time energy and LPC cepstrum per frame (CSV or NPZ)",
        description="Frame the speech (Hamming window), compute short-time energy and the LPC "
        "cepstrum per frame, and write a table: time (frame centre, s), energy, energy_db, "
        "lpcc_1 .. lpcc_p, voicing (0..1: how periodic the frame is).",
    )
    p.add_argument("input", help="audio file (WAV, FLAC, MP3, M4A, a video's sound, ...)")
    p.add_argument("-o", "--output", required=True, help="output file, .csv or .npz")
    p.add_argument("--rate", type=int, default=ANALYSIS_RATE, help="analysis rate, Hz (default %(default)s)")
    p.add_argument("--frame-rate", type=float, default=F.FRAME_RATE, help="frames per second (default %(default)s)")
    p.add_argument("--order", type=int, default=F.LPC_ORDER, help="LPC order p (default %(default)s)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    refuse_folder(args.output)
    if not is_stream(args.output) and not str(args.output).lower().endswith((".csv", ".npz")):
        raise LipmotionError(f"{args.output}: unknown feature file type; use .csv or .npz")
    feats = F.analyze_file(args.input, rate=args.rate, frame_rate=args.frame_rate, order=args.order)
    F.save_features(feats, args.output)
    print(f"{args.output}: {feats.n_frames} frames, {feats.duration:.2f} s, LPC order {feats.order}")
    return 0
