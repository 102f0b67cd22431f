"""Small file helpers shared by every writer: safe atomic output and path checks."""

from __future__ import annotations

import contextlib
import errno
import os
import shutil
import stat
import sys
import tempfile
from collections.abc import Iterable, Iterator
from pathlib import Path

from .errors import LipmotionError

#: Output names that mean "the standard output" (written through, never replaced).
STDOUT_NAMES = ("-", "/dev/stdout", "/dev/fd/1", "/proc/self/fd/1")


def is_stdout(path: str | os.PathLike) -> bool:
    """True when ``path`` names the standard output (``-``, ``/dev/stdout``, ...)."""
    return str(path) in STDOUT_NAMES


def refuse_folder(path: str | os.PathLike) -> None:
    """A one-line error when the output ``path`` is an existing folder (before its suffix is
    read for a format, which a folder's name says nothing about)."""
    if not is_stdout(path) and os.path.isdir(path):
        raise LipmotionError(f"{path}: is a folder; give a file name")


def is_stream(path: str | os.PathLike) -> bool:
    """True for an output written through rather than replaced: stdout, a device, a FIFO.

    Such an output has no suffix to choose a format by; the format's own
    default applies.
    """
    if is_stdout(path):
        return True
    try:
        mode = os.stat(path).st_mode
    except (OSError, ValueError):
        return False
    return stat.S_ISCHR(mode) or stat.S_ISFIFO(mode) or stat.S_ISBLK(mode)


def write_error(path: str | os.PathLike, exc: OSError) -> LipmotionError:
    """The one-line error for a failed write of ``path`` (no space, no permission, ...)."""
    reason = exc.strerror or str(exc) or type(exc).__name__
    hint = {
        errno.ENOSPC: "free some disk space or choose another output",
        errno.EDQUOT: "free some disk space or choose another output",
        errno.EACCES: "choose an output you may write, or change the folder's permissions",
        errno.EPERM: "choose an output you may write, or change the folder's permissions",
        errno.EROFS: "the file system is read-only; choose another output",
        errno.EPIPE: "the reader of the output went away",
    }.get(exc.errno, "choose another output")
    return LipmotionError(f"{path}: cannot write it ({reason}); {hint}")


@contextlib.contextmanager
def atomic_output(path: str | os.PathLike, suffix: str | None = None) -> Iterator[Path]:
    """Yield a temporary path to write; on success it becomes ``path``.

    * A regular file (or a new name) is replaced atomically: the temporary file
      lies beside it and is renamed onto it, so a failure or a signal never
      leaves a half-written output and keeps the previous one intact.
    * A symlink is followed: its target is written, the link stays.
    * The standard output (``-``, ``/dev/stdout``), a device (``/dev/null``) or a
      FIFO is written through once the output is complete; it is never
      replaced by a regular file.
    * A failed write (read-only folder, no permission, disk full) is a
      :class:`LipmotionError` that names the file.

    Parameters
    ----------
    path : path-like
        The final output file.
    suffix : str, optional
        Suffix of the temporary file (defaults to the final file's suffix, so
        tools that choose a format by extension, e.g. ffmpeg, still work).
    """
    final = Path(path)
    sfx = suffix if suffix is not None else final.suffix
    if is_stdout(path):
        with _through(final, sfx, stdout=True) as tmp:
            yield tmp
        return
    target = Path(os.path.realpath(final))  # a symlink's target (kept when it dangles)
    try:
        st = os.stat(target)
    except FileNotFoundError:
        st = None
    except OSError as exc:
        raise write_error(final, exc) from None
    if st is not None and stat.S_ISDIR(st.st_mode):
        raise LipmotionError(f"{final}: is a folder; give a file name")
    if st is not None and not stat.S_ISREG(st.st_mode):
        if stat.S_ISSOCK(st.st_mode):
            raise LipmotionError(f"{final}: is a socket, not a file lipmotion can write")
        with _through(final, sfx, stdout=False, target=target) as tmp:
            yield tmp
        return
    parent = target.parent
    if not parent.is_dir():
        raise LipmotionError(f"{final}: the folder {final.parent} does not exist; create it first")
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=sfx, dir=parent)
    except OSError as exc:
        raise write_error(final, exc) from None
    os.close(fd)
    tmp_path = Path(tmp)
    try:
        try:
            yield tmp_path
            # mkstemp makes the file private (0600); keep the old file's mode, else the usual one
            os.chmod(tmp_path, stat.S_IMODE(st.st_mode) if st is not None else 0o666 & ~_umask())
            os.replace(tmp_path, target)
        except OSError as exc:
            raise write_error(final, exc) from None
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            tmp_path.unlink()
        raise


@contextlib.contextmanager
def _through(final: Path, suffix: str, stdout: bool, target: Path | None = None) -> Iterator[Path]:
    """Write to a private temporary file, then copy it into ``target`` or the standard output."""
    folder = tempfile.mkdtemp(prefix="lipmotion-")
    tmp = Path(folder) / f"output{suffix}"
    try:
        try:
            yield tmp
            with open(tmp, "rb") as src:
                if stdout:
                    sys.stdout.flush()
                    out = os.fdopen(os.dup(1), "wb")
                else:
                    out = open(target, "wb")  # noqa: SIM115 - closed just below
                with out:
                    shutil.copyfileobj(src, out, 1 << 20)
        except OSError as exc:
            raise write_error(final, exc) from None
    finally:
        shutil.rmtree(folder, ignore_errors=True)


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def _same_file(a: str | os.PathLike, b: str | os.PathLike) -> bool:
    try:
        return os.path.samefile(a, b)
    except (OSError, ValueError):
        return False


def refuse_overwriting_inputs(output: str | os.PathLike, inputs: Iterable[str | os.PathLike | None]) -> None:
    """A one-line error when ``output`` is (or links to) one of the ``inputs``.

    Writing the output would otherwise destroy the file being read.
    """
    if output is None or is_stdout(output):
        return
    for name in inputs:
        if name is not None and str(name) and _same_file(output, name):
            raise LipmotionError(
                f"{output}: is also the input {name}; writing it would destroy the input, "
                "choose another output"
            )


#: Largest JSON input read (model, rig, profile, landmarks), bytes; the shipped model is 160 kB.
MAX_JSON_BYTES: int = 64 * 1024 * 1024


def read_json(path: str | os.PathLike, schema, what: str, hint: str = "",
              max_bytes: int = MAX_JSON_BYTES):
    """Read a JSON input file and check it against a pydantic ``schema`` (a model class).

    pydantic parses and validates in one pass: types, shapes, finite numbers and
    ranges as the schema says, numbers too large and nesting too deep (its
    parser's recursion limit) included. Every problem is one
    :class:`LipmotionError` naming the file and the field.

    ``hint`` (e.g. "refit with `lipmotion rig`") ends the error line. Returns
    the validated schema instance.
    """
    import pydantic

    p = require_file(path, what)
    size = p.stat().st_size
    if size > max_bytes:
        raise LipmotionError(f"{p}: {size / 2**20:.0f} MB is too large for a {what} "
                             f"(at most {max_bytes / 2**20:.0f} MB)")
    try:
        data = p.read_bytes()
    except OSError as exc:
        raise LipmotionError(f"{p}: cannot read it ({exc.strerror or exc})") from None
    try:
        return schema.model_validate_json(data)
    except pydantic.ValidationError as exc:
        tail = f"; {hint}" if hint else ""
        raise LipmotionError(f"{p}: {schema_problem(exc, what)}{tail}") from None


def schema_problem(exc, what: str) -> str:
    """One line from a pydantic ValidationError: the first field at fault and what is wrong."""
    err = exc.errors(include_url=False)[0]
    msg = str(err.get("msg", "invalid")).replace("\n", " ").removeprefix("Value error, ")
    if err.get("type") == "json_invalid":
        return f"not valid JSON ({msg.removeprefix('Invalid JSON: ')}); expected {article(what)}"
    loc = ".".join(_field_name(x) for x in err.get("loc", ()))
    more = len(exc.errors()) - 1
    tail = f" (and {more} more problem{'s' if more > 1 else ''})" if more else ""
    if err.get("type") in ("model_type", "dict_type"):
        msg = "must be a JSON object"
    where = f"{loc}: " if loc else ""
    return f"not a valid {what}: {where}{msg[0].lower() + msg[1:]}{tail}"


def _field_name(part) -> str:
    """A key of a field's path as the error shows it: plain names as they are, others quoted
    and escaped (a key may hold a newline, which must not break the one-line error)."""
    import json

    text = str(part)
    return text if text.replace("_", "a").isalnum() and text.isascii() else json.dumps(text)


def article(noun: str) -> str:
    """``noun`` after "a" or "an" (by its first letter: "an audio file", "a mesh file")."""
    return f"{'an' if noun[:1].lower() in 'aeio' else 'a'} {noun}"


def require_file(path: str | os.PathLike, what: str = "file") -> Path:
    """Check that ``path`` is an existing, non-empty file; a one-line error otherwise."""
    p = Path(path)
    if not p.exists():
        raise LipmotionError(f"{p}: no such {what}; check the path")
    if p.is_dir():
        raise LipmotionError(f"{p}: is a folder, expected {article(what)}")
    if p.stat().st_size == 0:
        raise LipmotionError(f"{p}: the {what} is empty")
    return p
