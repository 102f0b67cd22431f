"""A low-latency streaming resampler for live input at rates the analysis does not use.

:class:`lipmotion.audio.StreamingResampler` gives the offline analysis's samples
exactly (libsoxr's stream), which at 48,000 -> 11,025 Hz means holding back about
3,700 input samples (77 ms): too much for a 50-ms live budget. Live input needs only a
good anti-aliasing low-pass, so :class:`LowLatencyResampler` evaluates each output
sample directly as a Kaiser-windowed sinc over the input samples within
``half_width`` of its position (all phases precomputed, one gather and one
row-wise dot product per block). Its delay is ``half_width`` input samples plus
at most one: 2 ms at 48 kHz with the default 96.

Output sample ``j`` estimates the input at time ``j / to_rate`` seconds, like
:func:`lipmotion.audio.resample`.
"""

from __future__ import annotations

from fractions import Fraction

import numpy as np

from ..audio import resampled_length


class LowLatencyResampler:
    """Streaming windowed-sinc resampler, ``from_rate`` -> ``to_rate``.

    Parameters
    ----------
    from_rate, to_rate : int
        Sample rates, Hz.
    half_width : int
        Kernel half-width in input samples (the delay).
    cutoff : float
        Low-pass cutoff as a fraction of the lower rate's Nyquist frequency.
    beta : float
        Kaiser window shape (8: about 80 dB stopband).
    """

    def __init__(self, from_rate: int, to_rate: int, half_width: int = 96, cutoff: float = 0.9,
                 beta: float = 8.0):
        self.from_rate, self.to_rate = int(from_rate), int(to_rate)
        step = Fraction(self.from_rate, self.to_rate)  # input samples per output sample
        self._num, self._den = step.numerator, step.denominator
        self.half_width = h = int(half_width)
        fc = cutoff * 0.5 * min(self.from_rate, self.to_rate) / self.from_rate  # cycles/sample
        # output j sits at input position j * num / den = base + phase / den
        phases = np.arange(self._den)
        offsets = np.arange(-h + 1, h + 1)  # taps base-h+1 .. base+h
        d = offsets[None, :] - phases[:, None] / self._den  # distance from the output position
        win = np.i0(beta * np.sqrt(np.clip(1 - (d / h) ** 2, 0, 1))) / np.i0(beta)  # Kaiser
        w = 2 * fc * np.sinc(2 * fc * d) * win
        w /= w.sum(axis=1, keepdims=True)  # unit gain at DC for every phase
        self._table = w
        self._offsets = offsets
        self._buf = np.zeros(h)  # history; self._buf[0] is input index self._start
        self._start = -h
        self._n_in = 0
        self._next = 0  # next output index

    @property
    def latency_samples(self) -> int:
        """Input samples held back before an output can be computed."""
        return self.half_width + 1

    def push(self, samples: np.ndarray) -> np.ndarray:
        """Feed input samples; return the output samples now computable (float64)."""
        x = np.asarray(samples, dtype=np.float64).ravel()
        self._buf = np.concatenate([self._buf, x])
        self._n_in += x.size
        # output j needs input up to base_j + h, base_j = floor(j * num / den)
        last = ((self._n_in - 1 - self.half_width) * self._den) // self._num  # last j computable
        if last < self._next:
            return np.zeros(0)
        j = np.arange(self._next, last + 1)
        base = (j * self._num) // self._den
        phase = (j * self._num) % self._den
        idx = base[:, None] + self._offsets[None, :] - self._start
        out = np.einsum("ij,ij->i", self._buf[np.clip(idx, 0, None)] * (idx >= 0),
                        self._table[phase])
        self._next = last + 1
        keep = (self._next * self._num) // self._den - self.half_width + 1 - self._start
        if keep > 0:
            self._buf = self._buf[keep:]
            self._start += keep
        return out

    def flush(self) -> np.ndarray:
        """End of input: the remaining outputs (zeros stand in for the future)."""
        n_total = resampled_length(self._n_in, self.from_rate, self.to_rate)
        need = max(0, n_total - self._next)
        if need == 0:
            return np.zeros(0)
        out = self.push(np.zeros(self.half_width + 2))
        return out[:need]


__all__ = ["LowLatencyResampler"]
