"""``python -m lipmotion`` and the ``lipmotion`` command: the CLI, with Ctrl-C handled at any moment."""

import sys


def run() -> None:
    """Run :func:`lipmotion.cli.main` and exit with its code.

    A Ctrl-C while the CLI is still importing exits 130 without a traceback; one that breaks a
    C extension's import surfaces as an ImportError, so the signal is recognised by a flag, not
    by the exception. A Ctrl-C that lands after the command finished is ignored: the work is done.
    """
    importing, interrupted = True, []

    def on_sigint(signum, frame):
        interrupted.append(signum)
        if importing:
            raise KeyboardInterrupt

    try:
        import signal

        if signal.getsignal(signal.SIGINT) is not signal.SIG_IGN:
            signal.signal(signal.SIGINT, on_sigint)
        from .cli import main
    except BaseException as exc:
        if interrupted or isinstance(exc, KeyboardInterrupt):
            sys.exit(130)
        raise
    importing = False
    try:
        code = main()  # takes SIGINT over while the command runs, then puts on_sigint back
    finally:
        # ignored, not handled, through the interpreter's shutdown, which puts a handled
        # signal's default (killing) action back before the process ends
        signal.signal(signal.SIGINT, signal.SIG_IGN)
    sys.exit(code)


if __name__ == "__main__":
    try:
        run()
    except KeyboardInterrupt:  # at run's first line, before it could install its handler
        sys.exit(130)
