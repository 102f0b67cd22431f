"""What the face stage derives from the bundled head, shipped precomputed.

The built-in ICT head is package data, so what the code derives from it (its painted colours,
its connected parts, the rig's lip-side field along the surface, the renderer's ambient
occlusion of its rest pose) is the same in every process, and computing it imports matplotlib
and scipy's graph routines or reads back 64 depth maps: up to a second of every command's
start. ``tools/make_ict_head.py`` writes those results to
``face/data/ict_head_derived.npz``, each under the SHA-256 of its inputs; :func:`cached` returns
the shipped result when the inputs are those, and computes it otherwise (any other mesh, or a
head changed since). A test checks that the shipped results are what the code
computes today (``tests/test_render_default_face.py``).
"""

from __future__ import annotations

import contextlib
import functools
import hashlib
from collections.abc import Callable, Iterator
from importlib import resources

import numpy as np

#: The shipped results (package data), read once.
DERIVED_FILE = "ict_head_derived.npz"

_recording: dict[str, np.ndarray] | None = None  # set while tools/make_ict_head.py records
_bypass = False  # set by the freshness test: compute everything


def digest(*inputs) -> str:
    """SHA-256 of arrays (dtype, shape and bytes) and plain values (their repr), in order."""
    h = hashlib.sha256()
    for x in inputs:
        if isinstance(x, np.ndarray):
            a = np.ascontiguousarray(x)
            h.update(f"{a.dtype.str}{a.shape}".encode())
            h.update(a.tobytes())
        else:
            h.update(repr(x).encode())
        h.update(b"|")
    return h.hexdigest()


@functools.lru_cache(maxsize=1)
def _shipped() -> dict[str, np.ndarray]:
    path = resources.files("lipmotion.face") / "data" / DERIVED_FILE
    if not path.is_file():
        return {}
    with resources.as_file(path) as p, np.load(p, allow_pickle=False) as data:
        table = {k: data[k] for k in data.files}
    for array in table.values():  # shared by every caller: nobody may write into them
        array.setflags(write=False)
    return table


def cached(kind: str, inputs: tuple, compute: Callable[[], np.ndarray | tuple[np.ndarray, ...]]):
    """``compute()``, or the shipped result for exactly these ``inputs``.

    Parameters
    ----------
    kind : str
        What is computed (``"components"``, ``"slit_side"``, ``"paint"``, ``"occlusion"``).
    inputs : tuple
        Everything the result depends on (arrays and plain values).
    compute : callable
        Returns an array or a tuple of arrays.
    """
    key = f"{kind}-{digest(*inputs)}"
    table = {} if _bypass else _shipped()
    if f"{key}-0" in table:
        n = sum(1 for k in table if k.startswith(f"{key}-"))
        parts = tuple(table[f"{key}-{i}"] for i in range(n))
        return parts if n > 1 else parts[0]
    result = compute()
    if _recording is not None:
        parts = result if isinstance(result, tuple) else (result,)
        for i, part in enumerate(parts):
            _recording[f"{key}-{i}"] = np.asarray(part)
    return result


@contextlib.contextmanager
def recording() -> Iterator[dict[str, np.ndarray]]:
    """Compute everything afresh and collect the results (for ``tools/make_ict_head.py``)."""
    global _recording
    _recording = {}
    try:
        with computed():
            yield _recording
    finally:
        _recording = None


@contextlib.contextmanager
def computed() -> Iterator[None]:
    """Compute everything afresh, ignoring the shipped results (for the freshness test)."""
    global _bypass
    _bypass = True
    try:
        yield
    finally:
        _bypass = False
