"""The one error type for user-facing problems.

Anything a user can cause (a missing file, a file that is not audio, a bad mesh,
a missing landmark, a parameter out of range) raises :class:`LipmotionError` with
a one-line message that says what was wrong and what to do. The CLI catches it
once and prints it without a traceback.
"""


class LipmotionError(Exception):
    """A problem with the user's input, reported as one line.

    Parameters
    ----------
    message : str
        What was wrong and, where possible, what to do about it, in the library's own terms.
    parameter : str, optional
        The library parameter the problem is about (``"jobs"``, ``"device"``, ``"window"``).
        A message about it starts with that name when it quotes the value; the CLI puts its
        flag there, or after the message (:func:`lipmotion.cli.flag_message`).
    """

    def __init__(self, message: str, parameter: str | None = None):
        super().__init__(message)
        self.message = message
        self.parameter = parameter

    def __str__(self) -> str:
        return self.message


class UsageError(LipmotionError):
    """A command line the CLI cannot use (an unknown format or control name): exit code 2."""


class Terminated(KeyboardInterrupt):
    """A catchable signal (SIGTERM, SIGHUP) turned into an exception, so outputs are cleaned up.

    A KeyboardInterrupt, so that everything that stops cleanly on Ctrl-C stops
    the same way on these signals.
    """

    def __init__(self, signum: int):
        super().__init__(signum)
        self.signum = signum


class LipmotionWarning(UserWarning):
    """Something the user should know that does not stop the job (a cut-short file, a stalled
    source); the CLI prints it as one ``warning:`` line."""
