"""Options shared by the subcommands that take a face or a speaker profile."""

from __future__ import annotations

import argparse

from ..controls import MAX_FPS, check_fps
from ..errors import LipmotionError


def add_face_options(p: argparse.ArgumentParser) -> None:
    """--mesh, --landmarks, --rig: the face to drive (default: the built-in head)."""
    g = p.add_argument_group("face")
    g.add_argument("--mesh", help="face mesh (OBJ, PLY, STL, OFF, glTF/GLB); default: the built-in head")
    g.add_argument("--landmarks", help="landmark JSON for --mesh (default: <mesh>.landmarks.json "
                   "beside it, else found automatically)")
    g.add_argument("--rig", help="rig JSON (from `lipmotion rig`, possibly edited)")


def add_transcript_options(p: argparse.ArgumentParser, batch: bool = False) -> None:
    """--transcript FILE / --text "..." (or, for batch, --transcripts) and --language: the
    transcript-aided mode (:mod:`lipmotion.transcript`)."""
    g = p.add_argument_group("transcript (the words spoken drive the lips where they fit the audio)")
    if batch:
        g.add_argument("--transcripts", action="store_true",
                       help="use the transcript beside each input (<utt>.txt, .lab, or subtitles "
                       ".srt, .vtt); an input without one is analysed from the audio alone")
    else:
        t = g.add_mutually_exclusive_group()
        t.add_argument("--transcript", metavar="FILE",
                       help="a UTF-8 text file with the words spoken (.txt, .lab), or the "
                       "recording's subtitles (.srt, .vtt)")
        t.add_argument("--text", metavar='"WORDS"', help="the words spoken")
    g.add_argument("--language", default="en-us",
                   help="the transcript's language, an espeak-ng voice name (default en-us, "
                   "aligned by pocketsphinx, the best for English of any accent; others by "
                   "DTW; `espeak-ng --voices` lists them)")


def transcript_of(args: argparse.Namespace):
    """The transcript the options give: a Path (--transcript), a str (--text) or None."""
    from pathlib import Path

    if getattr(args, "transcript", None) is not None:
        return Path(args.transcript)
    return getattr(args, "text", None)


def report_alignment(alignment) -> None:
    """Print how the transcript was aligned (nothing without one)."""
    if alignment is not None:
        print(alignment.describe())


def model_help(which: str = "for --mode") -> str:
    """--model's help; ``which``: which of a folder's files is read."""
    return ("the mapping's network: a model file, or a folder written by "
            f"`lipmotion train` (its file {which}); default: the shipped one")


def add_mapping_options(p: argparse.ArgumentParser, mode: bool = True,
                        mode_help: str = "offline anticipates the sound (look-ahead); causal is "
                        "live-style") -> None:
    """--profile, --mode, --model: how speech maps to muscles (``mode`` False: no --mode, the
    causal network, as live input has no future to look at)."""
    g = p.add_argument_group("mapping")
    g.add_argument("--profile", help="speaker profile from `lipmotion calibrate`")
    if mode:
        g.add_argument("--mode", choices=("offline", "causal"), default="offline", help=mode_help)
    g.add_argument("--model", metavar="PATH",
                   help=model_help("for --mode" if mode else "for the causal mode"))


def mapping_of(args: argparse.Namespace):
    """The options' speaker profile and frame model, each read once: (Profile or None, FrameModel)."""
    from ..mapping import as_model, load_profile

    profile = load_profile(args.profile) if args.profile else None
    return profile, as_model(args.model, getattr(args, "mode", "causal"))


def face_of(args: argparse.Namespace):
    """The options' face (--mesh, --landmarks, --rig; default the built-in head), loaded once."""
    from ..face.rig import load_face

    return load_face(args.mesh, args.landmarks, getattr(args, "rig", None))


def lipsync_of(args: argparse.Namespace, life: bool):
    """:func:`lipmotion.pipeline.lipsync` of ``args.input`` with the options: the input checked
    before the face is loaded, the profile, model and face read once; ``life``: blinks and head
    motion seeded by --seed."""
    from ..io import require_file
    from ..pipeline import lipsync

    require_file(args.input, "audio file")
    profile, model = mapping_of(args)
    return lipsync(args.input, profile=profile, mode=args.mode, model=model, face=face_of(args),
                   transcript=transcript_of(args), language=args.language, life=life,
                   seed=args.seed)


def fps_option(value, maximum: float = MAX_FPS) -> float:
    """--fps, checked by :func:`lipmotion.controls.check_fps`; the error names the flag."""
    try:
        return check_fps(value, maximum)
    except LipmotionError:
        raise LipmotionError(f"--fps {value:g}: use 1-{maximum:g} frames/s") from None


def size_option(text: str, flag: str = "--size") -> tuple[int, int]:
    """--size WIDTHxHEIGHT -> (width, height), 16-8192 pixels each; the error names the flag."""
    try:
        w, h = (int(v) for v in str(text).lower().split("x"))
    except ValueError:
        raise LipmotionError(f"{flag} {text!r}: write it as WIDTHxHEIGHT, e.g. 640x480") from None
    if not (16 <= w <= 8192 and 16 <= h <= 8192):
        raise LipmotionError(f"{flag} {text!r}: width and height must be 16-8192 pixels")
    return w, h
