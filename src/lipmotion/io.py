"""Small file helpers shared by every writer: atomic output and path checks."""

from __future__ import annotations

import contextlib
import os
import tempfile
from collections.abc import Iterator
from pathlib import Path

from .errors import LipmotionError


@contextlib.contextmanager
def atomic_output(path: str | os.PathLike, suffix: str | None = None) -> Iterator[Path]:
    """Yield a temporary path beside ``path``; rename it onto ``path`` on success.

    If the body raises, the temporary file is removed and ``path`` is untouched,
    so a failure never leaves a half-written output behind.

    Parameters
    ----------
    path : path-like
        The final output file.
    suffix : str, optional
        Suffix of the temporary file (defaults to the final file's suffix, so
        tools that choose a format by extension, e.g. ffmpeg, still work).
    """
    final = Path(path)
    parent = final.parent if str(final.parent) else Path(".")
    if not parent.is_dir():
        raise LipmotionError(f"{final}: the folder {parent} does not exist; create it first")
    fd, tmp = tempfile.mkstemp(
        prefix=f".{final.name}.", suffix=suffix if suffix is not None else final.suffix,
        dir=parent,
    )
    os.close(fd)
    tmp_path = Path(tmp)
    try:
        yield tmp_path
        # mkstemp makes the file private (0600); give it the usual permissions
        os.chmod(tmp_path, 0o666 & ~_umask())
        os.replace(tmp_path, final)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            tmp_path.unlink()
        raise


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def require_file(path: str | os.PathLike, what: str = "file") -> Path:
    """Check that ``path`` is an existing, non-empty file; a one-line error otherwise."""
    p = Path(path)
    if not p.exists():
        raise LipmotionError(f"{p}: no such {what}; check the path")
    if p.is_dir():
        raise LipmotionError(f"{p}: is a folder, expected a {what}")
    if p.stat().st_size == 0:
        raise LipmotionError(f"{p}: the {what} is empty")
    return p
