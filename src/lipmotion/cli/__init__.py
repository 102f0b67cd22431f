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

#: Subcommand modules, in the order ``--help`` lists them.
COMMAND_MODULES: tuple[str, ...] = (
    "animate",
    "features",
    "analyze",
    "calibrate",
    "head",
    "rig",
    "export",
    "plot",
    "pose",
    "live",
    "play",
)


def build_parser() -> argparse.ArgumentParser:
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
    for name in COMMAND_MODULES:
        module = importlib.import_module(f"{__name__}.{name}")
        module.register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Run the command line; returns the exit code."""
    parser = build_parser()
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
