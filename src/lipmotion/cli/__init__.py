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
    ("train", "train",
     "train the mapping's network on your own aligned speech (a folder for --model)"),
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


#: The signal that stopped the command, once one has (an exception it caused may not say so).
_received: list[int] = []


def _on_signal(signum, frame):
    _received.append(signum)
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


#: Library parameters whose flag has another name than the parameter (``parameter`` of
#: :class:`~lipmotion.errors.LipmotionError`); the others are found by their argparse dest.
PARAMETER_FLAGS: dict[str, str] = {
    "window": "--no-window",
    "max_clients": "--ws-max-clients",
    "origins": "--ws-origin",
    "vowels": "--vowel",
}


def _flag(parser: argparse.ArgumentParser, command: str, parameter: str) -> str | None:
    """The running command's flag for a library parameter, or None when it has none."""
    sub = next((a for a in parser._actions if isinstance(a, argparse._SubParsersAction)), None)
    actions = sub.choices[command]._actions if sub is not None and command in sub.choices else []
    for action in actions:
        if action.dest == parameter and action.option_strings:
            return "/".join(action.option_strings)
    flag = PARAMETER_FLAGS.get(parameter)
    return flag if flag and any(flag in a.option_strings for a in actions) else None


def flag_message(exc: LipmotionError, flag: str | None) -> str:
    """A library error in the CLI's words: its parameter's name at the start of the message
    becomes the flag ("jobs 0: ..." -> "--jobs 0: ..."), or the flag follows in brackets."""
    message, parameter = exc.message, exc.parameter
    if not flag or not parameter:
        return message
    for lead in (f"{parameter} ", f"{parameter}:"):
        if message.startswith(lead):
            return flag + message[len(parameter):]
    return f"{message} ({flag})"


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


def _stopped(command: str, signum: int) -> int:
    """Say which signal stopped ``command``; its exit code, 128 + the signal's number."""
    name = "interrupted" if signum == signal.SIGINT else f"stopped by {signal.Signals(signum).name}"
    with contextlib.suppress(OSError):
        print(f"lipmotion {command}: {name}", file=sys.stderr)
    return 128 + int(signum)


def main(argv: list[str] | None = None) -> int:
    """Run the command line; returns the exit code."""
    import warnings

    command = "?"
    debug = False
    parser = None
    old_handlers: dict = {}
    old_show = warnings.showwarning
    _received.clear()
    try:
        old_handlers = install_signal_handlers()
        argv = sys.argv[1:] if argv is None else [str(a) for a in argv]
        parser = build_parser(argv)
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
        flag = _flag(parser, command, exc.parameter) if exc.parameter and parser else None
        print(f"lipmotion {command}: error: {flag_message(exc, flag)}", file=sys.stderr)
        return 2 if isinstance(exc, UsageError) else 1
    except OSError as exc:  # a failure of the system that no reader or writer turned into one line
        if debug:
            raise
        where = f"{exc.filename}: " if exc.filename else ""
        print(f"lipmotion {command}: error: {where}{exc.strerror or exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt as exc:
        return _stopped(command, exc.signum if isinstance(exc, Terminated) else signal.SIGINT)
    except Exception:
        # a signal that breaks a C extension's import surfaces as an ImportError, not Terminated
        if _received and not debug:
            return _stopped(command, _received[0])
        raise
    finally:
        warnings.showwarning = old_show
        for sig, handler in old_handlers.items():
            signal.signal(sig, handler)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
