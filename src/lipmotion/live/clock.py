"""The audio device's clock: which sample is being heard now.

An output stream's callback knows two things each time it runs: the stream
position of the first sample it writes, and (from PortAudio) when that sample
will reach the DAC, ``outputBufferDacTime``. :class:`DeviceClock` keeps the
last few such anchors, ``(position, dac time)``, and answers "which position is
audible at time t" by extrapolating from them at the nominal rate. Every
callback re-anchors the clock on the device's own sample count, so the answer
never drifts from the sound however long the file (a device crystal a little
off its nominal rate, or a wall clock that drifts, only matters over one
callback period); silence the device inserts after an underrun moves the
anchors with it.

Times are ``time.perf_counter()`` seconds; positions are samples at the clock's
rate. Thread safe: the audio thread calls :meth:`anchor`, anyone else
:meth:`position` / :meth:`seconds`.
"""

from __future__ import annotations

import threading
import time
from collections import deque

import numpy as np


class DeviceClock:
    """Maps ``time.perf_counter()`` to the stream position being heard.

    Parameters
    ----------
    rate : float
        Stream sample rate, Hz.
    history : int
        Anchors kept; the answer uses their median offset, which rejects a
        single late or early timestamp (jitter of the host's timing report).
    """

    def __init__(self, rate: float, history: int = 5):
        self.rate = float(rate)
        # each anchor as "perf time at which position 0 would be heard": dac - pos / rate
        self._zeros: deque[float] = deque(maxlen=max(1, int(history)))
        self._lock = threading.Lock()
        self._last = -np.inf
        self.anchors = 0

    @property
    def started(self) -> bool:
        """Whether the device has reported a playing position yet."""
        return self.anchors > 0

    #: Two consecutive anchors that agree within this (s) but differ from the median by
    #: more than :attr:`JUMP` are a real step (silence inserted after an underrun, a
    #: restarted device): the history is dropped and the clock follows at once.
    AGREE: float = 0.003
    JUMP: float = 0.008

    def anchor(self, position: float, dac_time: float) -> None:
        """The sample at stream ``position`` reaches the DAC at ``dac_time`` (perf seconds)."""
        z = float(dac_time) - float(position) / self.rate
        with self._lock:
            self._zeros.append(z)
            self.anchors += 1
            zs = self._zeros
            if len(zs) >= 3 and abs(zs[-1] - zs[-2]) < self.AGREE \
                    and abs(zs[-1] - float(np.median(zs))) > self.JUMP:
                last_two = list(zs)[-2:]
                zs.clear()
                zs.extend(last_two)

    def anchor_from_callback(self, position: float, time_info, now: float | None = None,
                             fallback_latency: float = 0.0) -> None:
        """Anchor from a PortAudio output callback's ``time`` argument.

        ``outputBufferDacTime - currentTime`` is how far in the future the
        buffer plays; host APIs that report no DAC time fall back to
        ``fallback_latency`` (e.g. the stream's ``latency``).
        """
        now = time.perf_counter() if now is None else now
        dac = float(getattr(time_info, "outputBufferDacTime", 0.0) or 0.0)
        cur = float(getattr(time_info, "currentTime", 0.0) or 0.0)
        ahead = dac - cur if dac > 0 and cur > 0 and 0 <= dac - cur < 2.0 else fallback_latency
        self.anchor(position, now + ahead)

    def zero_time(self) -> float:
        """Perf time at which stream position 0 is (or was) heard; nan before any anchor."""
        with self._lock:
            if not self._zeros:
                return float("nan")
            return float(np.median(self._zeros))

    def position(self, at: float | None = None) -> float:
        """Stream position (samples, fractional) audible at perf time ``at`` (default now).

        Negative before the first sample is heard; ``-inf`` before any anchor.
        """
        at = time.perf_counter() if at is None else at
        z = self.zero_time()
        if not np.isfinite(z):
            return -np.inf
        return (at - z) * self.rate

    def display_position(self) -> float:
        """:meth:`position` now, never stepping back by less than 50 ms (jitter-free display).

        A larger step back (a restarted stream) is followed.
        """
        pos = self.position()
        with self._lock:
            if pos < self._last and self._last - pos < 0.05 * self.rate:
                return self._last
            self._last = pos
        return pos

    def seconds(self, at: float | None = None) -> float:
        """:meth:`position` in seconds of the stream."""
        return self.position(at) / self.rate

    def time_of(self, position: float) -> float:
        """Perf time at which stream ``position`` is heard (nan before any anchor)."""
        return self.zero_time() + float(position) / self.rate


__all__ = ["DeviceClock"]
