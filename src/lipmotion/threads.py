"""Per-frame work split over the cores in threads (issue 28).

numpy's FFTs, matrix products and LAPACK calls release the GIL, so frames computed in chunks on
a few threads take a fraction of the time of one call on a multi-core machine. Live blocks and
short files stay in the calling thread.
"""

from __future__ import annotations

import os

import numpy as np

#: Threads that per-frame work is split over (numpy's FFTs, matrix products and LAPACK calls
#: release the GIL); None: every core this process may use. Batch workers set 1: their pool
#: already uses every core.
THREADS: int | None = None
#: Fewer frames than this are computed in the calling thread (live blocks, short files).
_THREADED_ABOVE: int = 1024
_POOLS: dict = {}  # thread count -> the ThreadPoolExecutor of its helpers, made on first use
if hasattr(os, "register_at_fork"):  # a forked child has none of the parent's threads
    os.register_at_fork(after_in_child=_POOLS.clear)


def available_cores() -> int:
    """Cores this process may use (its CPU affinity on Linux)."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # not on Linux
        return max(1, os.cpu_count() or 1)


def per_frame(fn, *arrays: np.ndarray, **kwargs):
    """``fn(*arrays, **kwargs)`` for a per-frame ``fn``, its frames (axis 0) split over
    :data:`THREADS` threads and the results (an array or a tuple of arrays) joined.

    Each frame goes through the same arithmetic as in one call: the values are those of one
    call, to the rounding of a matrix product where ``fn`` has one (1e-15 relative).
    """
    n = min(THREADS or available_cores(), arrays[0].shape[0] // _THREADED_ABOVE)
    if n < 2:
        return fn(*arrays, **kwargs)
    if n not in _POOLS:
        from concurrent.futures import ThreadPoolExecutor

        _POOLS[n] = ThreadPoolExecutor(n - 1, thread_name_prefix="lipmotion")
    bounds = np.linspace(0, arrays[0].shape[0], n + 1).astype(int)

    def chunk(i: int):
        return fn(*(x[bounds[i]: bounds[i + 1]] for x in arrays), **kwargs)

    # the calling thread takes the first chunk itself: n - 1 helpers (and malloc arenas)
    rest = [_POOLS[n].submit(chunk, i) for i in range(1, n)]
    parts = [chunk(0)] + [future.result() for future in rest]
    if isinstance(parts[0], tuple):
        return tuple(np.concatenate(column) for column in zip(*parts, strict=True))
    return np.concatenate(parts)
