"""The ``lipmotion`` command line: parses arguments, calls the library, reports.

Each subcommand lives in its own small module under :mod:`lipmotion.cli` with a
``register(subparsers)`` function that adds its parser and sets ``func`` to a
handler ``func(args) -> int``. Everything a subcommand does is a documented call
into the library; nothing else happens here.

Exit codes: 0 success, 1 bad input (a :class:`~lipmotion.errors.LipmotionError`,
printed as one line), 2 bad usage (argparse or a
:class:`~lipmotion.errors.UsageError`), 128 + N on signal N (SIGINT, SIGTERM,
SIGHUP: partial outputs are removed first).
"""

from __future__ import annotations

import argparse
import contextlib
import importlib
import os
import signal
import sys

from .. import __version__
from ..errors import LipmotionError, LipmotionWarning, Terminated, UsageError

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


def _on_signal(signum, frame):
    # once: a second signal must not cut the clean-up of the first short
    for sig in _SIGNALS:
        signal.signal(sig, signal.SIG_IGN)
    raise Terminated(signum)


_SIGNALS = tuple(getattr(signal, n) for n in ("SIGINT", "SIGTERM", "SIGHUP") if hasattr(signal, n))


def install_signal_handlers() -> dict:
    """SIGINT, SIGTERM and SIGHUP raise :class:`Terminated`, so partial outputs are removed.

    Returns the handlers replaced, for :func:`main` to put back.
    """
    import threading

    old: dict = {}
    if threading.current_thread() is not threading.main_thread():
        return old
    for sig in _SIGNALS:
        handler = signal.getsignal(sig)
        if handler is not signal.SIG_IGN:  # keep nohup's ignored SIGHUP
            old[sig] = handler
            signal.signal(sig, _on_signal)
    return old


#: Arguments that name something other than an input file.
_NOT_INPUTS = frozenset({"output", "command", "format", "size", "view", "mode", "antialias"})


def _input_files(args: argparse.Namespace) -> list[str]:
    """The arguments that may name an input file (to refuse an output that is one)."""
    found = []
    for name, value in vars(args).items():
        values = value if isinstance(value, list) else [value]
        if name not in _NOT_INPUTS:
            for v in values:
                if isinstance(v, str):  # a path, or NAME=PATH (calibrate's --vowel a=a.wav)
                    found += [c for c in (v, v.partition("=")[2]) if c and os.path.isfile(c)]
    return found


def _show_warning(command: str):
    """warnings.showwarning for the CLI: a LipmotionWarning is one ``warning:`` line."""
    import warnings

    default = warnings.showwarning

    def show(message, category, filename, lineno, file=None, line=None):
        if issubclass(category, LipmotionWarning):
            print(f"lipmotion {command}: warning: {message}", file=sys.stderr, flush=True)
        else:
            default(message, category, filename, lineno, file, line)

    return show


def main(argv: list[str] | None = None) -> int:
    """Run the command line; returns the exit code."""
    import warnings

    command = "?"
    debug = False
    old_handlers: dict = {}
    old_show = warnings.showwarning
    try:
        old_handlers = install_signal_handlers()
        parser = build_parser()
        args = parser.parse_args(argv)
        command, debug = args.command, args.debug
        warnings.showwarning = _show_warning(command)
        if not getattr(args, "func", None):
            parser.print_help(sys.stderr)
            return 2
        from ..io import is_stdout, refuse_overwriting_inputs

        output = getattr(args, "output", None)
        if isinstance(output, str):
            refuse_overwriting_inputs(output, _input_files(args))
        # the output is the standard output: the messages go to stderr, out of its way
        to_stderr = isinstance(output, str) and is_stdout(output)
        with contextlib.redirect_stdout(sys.stderr) if to_stderr else contextlib.nullcontext():
            return int(args.func(args) or 0)
    except LipmotionError as exc:
        if debug:
            raise
        print(f"lipmotion {command}: error: {exc}", file=sys.stderr)
        return 2 if isinstance(exc, UsageError) else 1
    except OSError as exc:  # a failure of the system that no reader or writer turned into one line
        if debug:
            raise
        where = f"{exc.filename}: " if exc.filename else ""
        print(f"lipmotion {command}: error: {where}{exc.strerror or exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt as exc:
        signum = exc.signum if isinstance(exc, Terminated) else signal.SIGINT
        name = "interrupted" if signum == signal.SIGINT else f"stopped by {signal.Signals(signum).name}"
        with contextlib.suppress(OSError):
            print(f"lipmotion {command}: {name}", file=sys.stderr)
        return 128 + int(signum)
    finally:
        warnings.showwarning = old_show
        for sig, handler in old_handlers.items():
            signal.signal(sig, handler)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
