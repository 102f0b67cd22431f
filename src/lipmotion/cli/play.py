"""``lipmotion play INPUT``: play a file and animate the face in sync with the audio device."""

from __future__ import annotations

import argparse

from .common import (
    add_face_options,
    add_mapping_options,
    add_transcript_options,
    face_of,
    mapping_of,
    report_alignment,
    transcript_of,
)
from .live import add_live_output_options, parse_outputs, status_printer


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "play",
        help="play speech and animate the face in sync with the sound device's clock",
        description="Play an audio file on an output device and animate the face in sync with "
        "the samples the device plays (its own clock, not the wall clock), in a window and/or "
        "over VMC (--osc) and WebSocket (--ws). With --transcript or --text, the words drive the "
        "lips (aligned before the sound starts).",
    )
    p.add_argument("input", help="audio file (WAV, FLAC, MP3, M4A, a video's sound, ...)")
    p.add_argument("--device", help="output device: number or part of the name (see `lipmotion devices`)")
    add_face_options(p)
    add_mapping_options(p, mode_help="offline anticipates the sound (default; the file is read "
                        "ahead); causal shows what live mode would")
    add_transcript_options(p)
    add_live_output_options(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from ..audio import info
    from ..live.app import run_play
    from ..live.sources import output_device

    outputs = parse_outputs(args)
    rate, _, frames = info(args.input)  # a bad file or device fails before the face is built
    output_device(args.device)
    profile, model = mapping_of(args)
    track = alignment = None
    if transcript_of(args) is not None:  # the words' track is made before the sound starts
        from ..pipeline import speech_to_track_aligned

        status = status_printer(args)
        if status is not None:  # about 4 s a minute of audio before the sound starts: say why
            status(f"aligning the transcript to {frames / rate:.1f} s of audio before playing")

        track, alignment = speech_to_track_aligned(args.input, profile, args.mode, model,
                                                   transcript_of(args), args.language)
    face = face_of(args)
    summary = run_play(args.input, face, profile, mode=args.mode, device=args.device,
                       status=status_printer(args), model=model, track=track, **outputs)
    print(summary.describe())
    report_alignment(alignment)
    return 0
