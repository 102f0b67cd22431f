"""The ``lipmotion`` command line: parses arguments, calls the library, reports.

Each subcommand lives in its own small module under :mod:`lipmotion.cli` with a
``register(subparsers)`` function that adds its parser and sets ``func`` to a
handler ``func(args) -> int``. Everything a subcommand does is a documented call
into the library; nothing else happens here.

Exit codes: 0 success, 1 bad input (a :class:`~lipmotion.errors.LipmotionError`,
printed as one line), 2 bad usage (argparse).
"""

from __future__ import annotations

import argparse
import importlib
import sys

from .. import __version__
from ..errors import LipmotionError

#: Every subcommand: (name, its module under lipmotion.cli, the one line ``--help`` lists), in
#: that order. ``lipmotion --help`` and ``--version`` read this table instead of importing every
#: command's module (and so numpy, scipy, ...); only the command that runs is imported and
#: registered in full. tests/test_cli.py checks the lines match what each module registers.
COMMANDS: tuple[tuple[str, str, str], ...] = (
    ("animate", "animate",
     "speech -> talking-head video (MP4, H.264 + AAC); no input: the bundled sample"),
    ("features", "features",
     "analyse speech: short-time energy and LPC cepstrum per frame (CSV or NPZ)"),
    ("analyze", "analyze", "speech -> per-frame muscle contractions, jaw angle and mouth measures"),
    ("calibrate", "calibrate",
     "build a speaker profile from one recording per vowel (or a microphone session)"),
    ("head", "head", "write the built-in head mesh (.obj, .ply, .glb) and its landmarks"),
    ("rig", "rig", "fit the muscles and the jaw to a face mesh and write the rig (JSON)"),
    ("batch", "batch",
     "analyse many recordings (files, folders, globs, list files) into one output each"),
    ("export", "export",
     "speech -> glTF 2.0 (.glb): the face, a morph target per muscle, the animation"),
    ("plot", "plot", "picture of the pipeline: waveform, energy, LPCC, muscle and jaw curves"),
    ("pose", "pose",
     "render one control vector as a still (.png) or write the deformed mesh (.obj/.ply/.glb)"),
    ("live", "live",
     "animate the face from the microphone in real time (window, OSC/VMC, WebSocket)"),
    ("devices", "live", "list the audio devices (for --device)"),
    ("play", "play", "play speech and animate the face in sync with the sound device's clock"),
)

#: Subcommand modules, in the order ``--help`` lists them.
COMMAND_MODULES: tuple[str, ...] = tuple(dict.fromkeys(module for _, module, _ in COMMANDS))


def _command_of(argv: list[str]) -> str | None:
    """The subcommand ``argv`` names (its first word that is not an option), if any."""
    names = {name for name, _, _ in COMMANDS}
    word = next((a for a in argv if not a.startswith("-")), None)
    return word if word in names else None


def build_parser(argv: list[str] | None = None) -> argparse.ArgumentParser:
    """The parser; with ``argv``, only the command it names is registered in full (the others
    are listed by name and help line, so ``--help`` imports nothing heavy)."""
    parser = argparse.ArgumentParser(
        prog="lipmotion",
        description="Speech-driven lip animation on a physically based face model "
        "(Lin et al. 2007): speech -> energy + LPC cepstrum -> muscles + jaw -> any face mesh.",
    )
    parser.add_argument("--version", action="version", version=f"lipmotion {__version__}")
    parser.add_argument(
        "--debug", action="store_true", help="show the full traceback when something fails"
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    wanted = None if argv is None else _command_of(argv)
    full = COMMAND_MODULES if argv is None else {m for n, m, _ in COMMANDS if n == wanted}
    for module_name in COMMAND_MODULES:
        if module_name in full:
            importlib.import_module(f"{__name__}.{module_name}").register(sub)
        else:
            for name, module, line in COMMANDS:
                if module == module_name:
                    sub.add_parser(name, help=line)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Run the command line; returns the exit code."""
    argv = sys.argv[1:] if argv is None else [str(a) for a in argv]
    parser = build_parser(argv)
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help(sys.stderr)
        return 2
    try:
        return int(args.func(args) or 0)
    except LipmotionError as exc:
        if args.debug:
            raise
        print(f"lipmotion {args.command}: error: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print(f"lipmotion {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
