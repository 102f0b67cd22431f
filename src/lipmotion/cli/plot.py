"""``lipmotion plot INPUT -o plot.png``: waveform, energy, LPCC, muscles and jaw on one time axis."""

from __future__ import annotations

import argparse

from ..errors import LipmotionError
from .common import (
    add_mapping_options,
    add_transcript_options,
    mapping_of,
    report_alignment,
    transcript_of,
)

SUFFIXES = (".png", ".pdf", ".svg")


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "plot",
        help="picture of the pipeline: waveform, energy, LPCC, muscle and jaw curves",
        description="Plot the waveform, the short-time energy (dB), the LPC cepstrum as a heat "
        "map, and the 11 muscle contractions and the jaw angle over time, on one shared axis.",
    )
    p.add_argument("input", help="speech recording (WAV, FLAC, MP3, M4A, a video's sound, ...)")
    p.add_argument("-o", "--output", required=True, help="output image: .png, .pdf or .svg")
    add_mapping_options(p)
    add_transcript_options(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from ..audio import load
    from ..features import analyze
    from ..io import refuse_folder
    from ..pipeline import speech_to_track_aligned
    from ..plot import plot_pipeline

    refuse_folder(args.output)
    if not str(args.output).lower().endswith(SUFFIXES):
        raise LipmotionError(f"{args.output}: unknown image type; use {', '.join(SUFFIXES)}")
    profile, model = mapping_of(args)
    audio = load(args.input)
    features = analyze(audio)
    track, alignment = speech_to_track_aligned(audio, profile, args.mode, model,
                                               transcript_of(args), args.language)
    plot_pipeline(audio, features, track, args.output)
    print(f"{args.output}: {audio.duration:.2f} s of speech, {features.n_frames} frames")
    report_alignment(alignment)
    return 0
