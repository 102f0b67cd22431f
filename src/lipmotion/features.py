"""The paper's speech analysis: Hamming frames -> short-time energy, LPC, LPC cepstrum.

Pure functions over arrays (:func:`frame_signal`, :func:`short_time_energy`,
:func:`autocorrelation`, :func:`levinson`, :func:`lpc_to_cepstrum`, and
:func:`periodicity`, beyond the paper: how voiced a frame is), one call
for a whole signal (:func:`analyze`) or file (:func:`analyze_file`, bounded
memory), and :class:`StreamingAnalyzer`, which is fed blocks of any size and
yields exactly the frames of the offline analysis. All are vectorised over
frames.

Framing
-------
Frame ``m`` is centred on sample ``c_m = round(m * rate / frame_rate)`` and
covers samples ``c_m - N/2 .. c_m + N/2 - 1`` (N = 256 by default), the signal
being zero outside ``[0, n)``. Its time is ``c_m / rate`` seconds, so frame 0
is at t = 0. Frames are produced while ``c_m < n``.

LPC convention
--------------
``lpc[m, k-1] = a(k)`` is the predictor ``s[n] ~ sum_k a(k) s[n-k]`` (SPTK and
pysptk use the opposite sign), found by the autocorrelation method and
Levinson-Durbin. The cepstrum follows the paper's eq. 4 (PAPER.md)::

    c(1) = a(1)
    c(n) = a(n) + sum_{k=1}^{n-1} (n-k)/n * c(n-k) * a(k)
"""

from __future__ import annotations

import functools
import os
from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np
from numpy.lib.stride_tricks import sliding_window_view

from .audio import ANALYSIS_RATE, Audio, check_rate, iter_blocks, resampled_length
from .audio import info as audio_info
from .errors import LipmotionError
from .io import atomic_output, is_stream
from .threads import per_frame

#: Default frame length, samples (23.2 ms at 11,025 Hz).
FRAME_LENGTH: int = 256
#: Default frames per second (the paper uses 33-100).
FRAME_RATE: float = 100.0
#: Default LPC order p.
LPC_ORDER: int = 12
#: Energies below this (mean square, full scale = 1) count as digital silence:
#: their LPC and LPCC are 0 and their energy_db is :data:`ENERGY_FLOOR_DB`.
ENERGY_FLOOR: float = 1e-12
#: Up to this many frames at once (live blocks), per-frame loops in plain floats are faster.
_FEW_FRAMES: int = 4
ENERGY_FLOOR_DB: float = -120.0
#: Pitch range that :func:`periodicity` searches, Hz (the lowest is also bounded by half a frame:
#: 86 Hz at 256 samples, 11,025 Hz).
F0_RANGE_HZ: tuple[float, float] = (90.0, 400.0)


@dataclass(frozen=True)
class Features:
    """Per-frame speech features.

    Attributes
    ----------
    times : ndarray, shape (T,)
        Frame centres, seconds.
    energy : ndarray, shape (T,)
        Short-time energy l_m: mean square of the Hamming-windowed frame
        (full scale = 1; a full-scale sine gives about 0.2).
    energy_db : ndarray, shape (T,)
        ``10 log10(energy)``, floored at -120 dB.
    lpc : ndarray, shape (T, p)
        Predictor coefficients a(1..p).
    lpcc : ndarray, shape (T, q)
        LPC cepstrum c(1..q) (q = p by default).
    rate : int
        Sample rate analysed, Hz.
    frame_rate : float
        Frames per second.
    frame_length : int
        Window length, samples.
    duration : float
        Length of the analysed signal, seconds.
    voicing : ndarray, shape (T,), or None
        :func:`periodicity` of each frame, 0..1 (about 0.9 in a vowel, 0.2-0.4 in
        breath noise); None where it was not analysed.
    """

    times: np.ndarray
    energy: np.ndarray
    energy_db: np.ndarray
    lpc: np.ndarray
    lpcc: np.ndarray
    rate: int
    frame_rate: float
    frame_length: int
    duration: float
    voicing: np.ndarray | None = None

    def __len__(self) -> int:
        return self.times.size

    @property
    def order(self) -> int:
        """LPC order p."""
        return self.lpc.shape[1]

    @property
    def n_frames(self) -> int:
        return self.times.size

    def slice(self, start: int, stop: int) -> Features:
        """Frames ``start:stop`` (same metadata)."""
        return Features(
            self.times[start:stop], self.energy[start:stop], self.energy_db[start:stop],
            self.lpc[start:stop], self.lpcc[start:stop], self.rate, self.frame_rate,
            self.frame_length, self.duration,
            None if self.voicing is None else self.voicing[start:stop],
        )

    @classmethod
    def concatenate(cls, parts: Iterable[Features], duration: float | None = None) -> Features:
        """Join consecutive feature blocks into one."""
        parts = list(parts)
        if not parts:
            raise ValueError("no feature blocks to concatenate")
        first = parts[0]
        return cls(
            np.concatenate([p.times for p in parts]),
            np.concatenate([p.energy for p in parts]),
            np.concatenate([p.energy_db for p in parts]),
            np.concatenate([p.lpc for p in parts]),
            np.concatenate([p.lpcc for p in parts]),
            first.rate, first.frame_rate, first.frame_length,
            parts[-1].duration if duration is None else duration,
            None if any(p.voicing is None for p in parts) else np.concatenate([p.voicing for p in parts]),
        )


# ---------------------------------------------------------------------------
# Pure functions over frames


def hamming(frame_length: int = FRAME_LENGTH) -> np.ndarray:
    """The symmetric Hamming window, 0.54 - 0.46 cos(2 pi n / (N - 1))."""
    return np.hamming(frame_length)


def short_time_energy(frames: np.ndarray) -> np.ndarray:
    """Mean square of each (already windowed) frame; ``frames`` is (T, N)."""
    return np.einsum("ij,ij->i", frames, frames) / frames.shape[1]


def autocorrelation(frames: np.ndarray, order: int) -> np.ndarray:
    """Autocorrelation r(0..order) of each frame, shape (T, order + 1).

    ``r(k) = sum_n x[n] x[n+k]`` over the frame (the autocorrelation method).
    """
    t, n = frames.shape
    padded = np.zeros((t, n + order))
    padded[:, :n] = frames
    return _autocorrelation_padded(padded, n, order)


def _autocorrelation_padded(padded: np.ndarray, n: int, order: int) -> np.ndarray:
    """Autocorrelation of frames stored as ``padded[:, :n]`` with ``order`` zeros after."""
    lagged = sliding_window_view(padded, n, axis=1)[:, : order + 1, :]  # (T, p+1, N) view
    return np.einsum("tn,tkn->tk", padded[:, :n], lagged)


def levinson(r: np.ndarray, order: int) -> tuple[np.ndarray, np.ndarray]:
    """Levinson-Durbin recursion, vectorised over frames.

    Parameters
    ----------
    r : ndarray, shape (T, >= order + 1)
        Autocorrelations r(0..order).
    order : int
        Predictor order p.

    Returns
    -------
    a : ndarray, shape (T, p)
        Predictor coefficients a(1..p) solving the normal equations
        ``sum_k a(k) r(|i-k|) = r(i)``, i = 1..p. Frames with r(0) <= 0 give 0.
    error : ndarray, shape (T,)
        Final prediction error power.
    """
    t = r.shape[0]
    if t <= _FEW_FRAMES:
        rows = [_levinson_one(row[: order + 1], order) for row in np.asarray(r, float).tolist()]
        return (np.array([row[0] for row in rows]).reshape(t, order),
                np.array([row[1] for row in rows]))
    a = np.zeros((t, order))
    r0 = r[:, 0]
    ok = r0 > 0
    err = np.where(ok, r0, 1.0)
    for i in range(order):
        # reflection coefficient k_i = (r(i+1) - sum_j a(j) r(i+1-j)) / E
        acc = r[:, i + 1] - np.einsum("ij,ij->i", a[:, :i], r[:, i:0:-1]) if i else r[:, 1].copy()
        k = np.where(ok, acc / err, 0.0)
        # a round-off |k| >= 1 would make the filter unstable: stop that frame here
        bad = np.abs(k) >= 1.0
        if bad.any():
            ok = ok & ~bad
            k = np.where(ok, k, 0.0)
        prev = a[:, :i].copy()
        a[:, :i] = prev - k[:, None] * prev[:, ::-1]
        a[:, i] = k
        err = np.where(ok, err * (1.0 - k * k), err)
    a[r0 <= 0] = 0.0
    return a, np.where(r0 > 0, err, 0.0)


def _levinson_one(r: list[float], order: int) -> tuple[list[float], float]:
    """:func:`levinson` for one frame, in plain floats (same stopping rules)."""
    a = [0.0] * order
    if not r[0] > 0:
        return a, 0.0
    err = r[0]
    for i in range(order):
        acc = r[i + 1] - sum(a[j] * r[i - j] for j in range(i))
        k = acc / err
        if abs(k) >= 1.0:  # round-off instability: stop this frame here
            break
        prev = a[:i]
        for j in range(i):
            a[j] = prev[j] - k * prev[i - 1 - j]
        a[i] = k
        err *= 1.0 - k * k
    return a, err


def lpc_to_cepstrum(a: np.ndarray, n_cepstrum: int | None = None) -> np.ndarray:
    """LPC cepstrum by the paper's recursion (eq. 4), vectorised over frames.

    Parameters
    ----------
    a : ndarray, shape (T, p)
        Predictor coefficients a(1..p).
    n_cepstrum : int, optional
        Number of coefficients q (default p); beyond p the recursion drops a(n).

    Returns
    -------
    ndarray, shape (T, q)
        c(1..q).
    """
    t, p = a.shape
    q = p if n_cepstrum is None else int(n_cepstrum)
    if t <= _FEW_FRAMES:  # live use: plain floats beat numpy's per-call overhead
        return np.array([_cepstrum_one(row, q) for row in a.tolist()]).reshape(t, q)
    c = np.zeros((t, q))
    for n in range(1, q + 1):
        acc = a[:, n - 1].copy() if n <= p else np.zeros(t)
        for k in range(1, min(n - 1, p) + 1):
            acc += (n - k) / n * c[:, n - k - 1] * a[:, k - 1]
        c[:, n - 1] = acc
    return c


def _cepstrum_one(a: list[float], q: int) -> list[float]:
    """The recursion of :func:`lpc_to_cepstrum` for one frame, in plain floats."""
    p = len(a)
    c: list[float] = []
    for n in range(1, q + 1):
        acc = a[n - 1] if n <= p else 0.0
        for k in range(1, min(n - 1, p) + 1):
            acc += (n - k) / n * c[n - k - 1] * a[k - 1]
        c.append(acc)
    return c


def frame_features(
    frames: np.ndarray, order: int = LPC_ORDER, n_cepstrum: int | None = None
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Energy, energy in dB, LPC and LPCC of raw (unwindowed) frames (T, N).

    Digital silence (energy below :data:`ENERGY_FLOOR`, including denormal
    input) gives LPC = LPCC = 0 and the dB floor, never NaN.
    """
    frames = np.asarray(frames, dtype=np.float64)
    t, n = frames.shape
    padded = np.zeros((t, n + order))  # windowed frames followed by `order` zeros
    w = padded[:, :n]
    np.multiply(frames, hamming(n), out=w)
    energy = short_time_energy(w)
    silent = energy < ENERGY_FLOOR
    r = _autocorrelation_padded(padded, n, order)
    r[silent] = 0.0
    a, _ = levinson(r, order)
    c = lpc_to_cepstrum(a, n_cepstrum)
    with np.errstate(divide="ignore"):
        energy_db = np.where(silent, ENERGY_FLOOR_DB, 10.0 * np.log10(np.maximum(energy, ENERGY_FLOOR)))
    return energy, energy_db, a, c


def periodicity(frames: np.ndarray, rate: int, f0_range_hz: tuple[float, float] = F0_RANGE_HZ) -> np.ndarray:
    """How voiced each raw (unwindowed) frame (T, N) is: 0..1.

    The highest normalised autocorrelation of the Hamming-windowed, mean-removed frame at a
    pitch lag (``rate / f0`` for f0 in ``f0_range_hz``, at most N/2 samples), divided by the
    window's own autocorrelation at that lag (Boersma 1993), clipped to 0..1. A vowel gives about
    0.9, breath noise 0.2-0.4, whatever its level or spectrum; digital silence gives 0.
    """
    frames = np.asarray(frames, dtype=np.float64)
    t, n = frames.shape
    lo = int(np.ceil(rate / f0_range_hz[1]))
    hi = int(min(rate / f0_range_hz[0], n // 2))
    if t == 0 or hi < lo:
        return np.zeros(t)
    nfft = n + hi  # the circular autocorrelation is exact up to lag hi (384 for 256 samples)
    w = hamming(n)
    x = frames - frames.mean(axis=1, keepdims=True)
    x *= w
    spec = np.fft.rfft(x, nfft, axis=1)
    r = np.fft.irfft(spec.real ** 2 + spec.imag ** 2, nfft, axis=1)[:, : hi + 1]
    rw = np.fft.irfft(np.abs(np.fft.rfft(w, nfft)) ** 2, nfft)[: hi + 1]
    r0 = r[:, :1]
    voiced = r0[:, 0] > ENERGY_FLOOR * n
    norm = (r[:, lo:] / np.where(voiced[:, None], r0, 1.0)) / (rw[lo:] / rw[0])
    return np.where(voiced, np.clip(norm.max(axis=1), 0.0, 1.0), 0.0)


# ---------------------------------------------------------------------------
# Parameters


def check_parameters(
    rate: int, frame_rate: float, order: int, frame_length: int = FRAME_LENGTH
) -> tuple[int, float, int, int]:
    """Validate analysis parameters; a clear one-line error for each bad one."""
    rate = check_rate(rate)
    try:
        frame_rate = float(frame_rate)
    except (TypeError, ValueError):
        raise LipmotionError(f"frame rate must be a number, got {frame_rate!r}") from None
    if not np.isfinite(frame_rate) or not 1.0 <= frame_rate <= 1000.0:
        raise LipmotionError(f"frame rate {frame_rate} is not supported; use 1-1000 frames/s")
    if rate / frame_rate < 1.0:
        raise LipmotionError(f"frame rate {frame_rate} is above the sample rate {rate}")
    if int(frame_length) != frame_length or not 16 <= frame_length <= 8192:
        raise LipmotionError(f"frame length {frame_length} is not supported; use 16-8192 samples")
    if int(order) != order or not 1 <= order < min(frame_length, 100):
        raise LipmotionError(
            f"LPC order {order} is not supported; use 1-{min(frame_length, 100) - 1}"
        )
    return rate, frame_rate, int(order), int(frame_length)


def frame_centres(n_samples: int, rate: int, frame_rate: float) -> np.ndarray:
    """Centre sample index c_m = round(m * rate / frame_rate) of every frame with c_m < n."""
    hop = rate / frame_rate
    n_frames = int(np.ceil(n_samples / hop)) + 1
    c = np.round(np.arange(n_frames) * hop).astype(np.int64)
    return c[c < n_samples]


# ---------------------------------------------------------------------------
# Streaming and offline analysis


class StreamingAnalyzer:
    """Feed samples in blocks of any size; get the offline analysis's frames.

    A frame is emitted as soon as its last sample has arrived (its centre plus
    N/2), so the algorithmic latency is N/2 samples after the frame time
    (11.6 ms at the defaults) plus up to one hop of waiting. Memory holds one
    frame length plus the current block.

    Parameters
    ----------
    rate : int
        Sample rate of the samples pushed, Hz.
    frame_rate : float
        Frames per second.
    order : int
        LPC order p.
    frame_length : int
        Hamming window length N, samples.
    voicing : bool
        Also compute each frame's :func:`periodicity` (the default; the mapping uses it after
        pauses). False: the paper's analysis alone, 2-3 times as fast; ``Features.voicing`` is None.
    """

    def __init__(
        self,
        rate: int = ANALYSIS_RATE,
        frame_rate: float = FRAME_RATE,
        order: int = LPC_ORDER,
        frame_length: int = FRAME_LENGTH,
        voicing: bool = True,
    ):
        self.rate, self.frame_rate, self.order, self.frame_length = check_parameters(
            rate, frame_rate, order, frame_length
        )
        self.voicing = bool(voicing)
        self._hop = self.rate / self.frame_rate
        half = self.frame_length // 2
        # buffer holds samples from absolute index self._start (may be negative: zeros)
        self._buf = np.zeros(half)
        self._start = -half
        self._n = 0  # samples pushed
        self._m = 0  # next frame index
        self._done = False

    @property
    def samples_seen(self) -> int:
        return self._n

    @property
    def latency_seconds(self) -> float:
        """Time from a frame's centre until it can be emitted (half a window)."""
        return (self.frame_length - self.frame_length // 2) / self.rate

    def _centre(self, m: np.ndarray | int) -> np.ndarray:
        return np.round(np.asarray(m) * self._hop).astype(np.int64)

    def _take(self, last_m: int) -> Features:
        """Frames self._m .. last_m - 1 from the buffer."""
        half = self.frame_length // 2
        ms = np.arange(self._m, last_m)
        centres = self._centre(ms)
        if ms.size:
            starts = centres - half - self._start
            windows = sliding_window_view(self._buf, self.frame_length)
            frames = windows[starts]
            energy, energy_db, a, c = per_frame(frame_features, frames, order=self.order)
            voicing = per_frame(periodicity, frames, rate=self.rate) if self.voicing else None
        else:
            energy = energy_db = np.zeros(0)
            voicing = np.zeros(0) if self.voicing else None
            a = c = np.zeros((0, self.order))
        self._m = last_m
        # drop samples no frame needs any more
        next_start = int(self._centre(self._m)) - half
        if next_start > self._start:
            self._buf = self._buf[next_start - self._start :]
            self._start = next_start
        return Features(
            centres / self.rate, energy, energy_db, a, c, self.rate, self.frame_rate,
            self.frame_length, self._n / self.rate, voicing,
        )

    def push(self, samples: np.ndarray) -> Features:
        """Feed samples (any length, mono, at ``rate``); return the frames now complete."""
        if self._done:
            raise RuntimeError("StreamingAnalyzer.push after flush")
        x = np.asarray(samples, dtype=np.float64).ravel()
        if not np.all(np.isfinite(x)):
            raise LipmotionError("the audio contains NaN or infinite samples")
        self._buf = np.concatenate([self._buf, x])
        self._n += x.size
        # frame m is complete when centre + (N - N/2) <= n
        tail = self.frame_length - self.frame_length // 2
        last_m = int(np.floor((self._n - tail) / self._hop)) + 1
        while last_m > self._m and self._centre(last_m - 1) + tail > self._n:
            last_m -= 1
        return self._take(max(self._m, last_m))

    def flush(self) -> Features:
        """End of input: zero-pad and return the remaining frames (centres < n)."""
        self._done = True
        n_frames = frame_centres(self._n, self.rate, self.frame_rate).size
        self._buf = np.concatenate([self._buf, np.zeros(self.frame_length)])
        return self._take(max(self._m, n_frames))


def _check_length(n_samples: int, frame_length: int, rate: int, source: str) -> None:
    if n_samples < frame_length:
        raise LipmotionError(
            f"{source}: the audio is {n_samples / rate * 1000:.1f} ms long, shorter than one "
            f"analysis frame ({frame_length / rate * 1000:.1f} ms); give a longer recording"
        )


def analyze(
    audio: Audio,
    frame_rate: float = FRAME_RATE,
    order: int = LPC_ORDER,
    frame_length: int = FRAME_LENGTH,
    voicing: bool = True,
) -> Features:
    """Energy, LPC, LPCC and voicing of every frame of a signal.

    Parameters
    ----------
    audio : Audio
        Mono samples (resample to 11,025 Hz first for the paper's analysis).
    frame_rate : float
        Frames per second (default 100; the paper uses 33-100).
    order : int
        LPC order p (default 12).
    frame_length : int
        Hamming window length, samples (default 256).
    voicing : bool
        Also each frame's :func:`periodicity` (default); False leaves ``Features.voicing`` None.

    Returns
    -------
    Features
    """
    rate, frame_rate, order, frame_length = check_parameters(
        audio.rate, frame_rate, order, frame_length
    )
    _check_length(audio.samples.size, frame_length, rate, audio.path or "audio")
    if not np.all(np.isfinite(audio.samples)):
        raise LipmotionError(f"{audio.path or 'audio'}: the audio contains NaN or infinite samples")
    block = int(ANALYSIS_BLOCK_S * rate)
    return _analyze_blocks((audio.samples[i: i + block] for i in range(0, audio.samples.size, block)),
                           audio.samples.size, rate, frame_rate, order, frame_length, voicing,
                           f"{audio.path or 'the audio'}")


#: :func:`analyze` pushes a signal through the analysis this many seconds at a time: the
#: frames are the same, and a long signal's working arrays are those of one block.
ANALYSIS_BLOCK_S = 30.0


def _analyze_blocks(blocks, n_samples: int, rate: int, frame_rate: float, order: int,
                    frame_length: int, voicing: bool, source: str = "the audio") -> Features:
    """The frames of ``n_samples`` samples given block by block, into preallocated arrays (one
    copy of the result in memory, never two); ``source`` names them in the error raised when
    the blocks hold another number of samples."""
    t = frame_centres(n_samples, rate, frame_rate).size
    times, energy, energy_db = np.empty(t), np.empty(t), np.empty(t)
    lpc, lpcc = np.empty((t, order)), np.empty((t, order))
    periodic = np.empty(t) if voicing else None
    analyzer = StreamingAnalyzer(rate, frame_rate, order, frame_length, voicing)
    filled = 0

    def store(part: Features) -> None:
        nonlocal filled
        k = part.n_frames
        for dst, src in ((times, part.times), (energy, part.energy), (energy_db, part.energy_db),
                         (lpc, part.lpc), (lpcc, part.lpcc), (periodic, part.voicing)):
            if dst is not None:
                dst[filled : filled + k] = src
        filled += k

    for block in blocks:
        store(analyzer.push(block))
    store(analyzer.flush())
    if filled != t:
        raise LipmotionError(f"{source} changed while it was read; try again")
    return Features(times, energy, energy_db, lpc, lpcc, rate, frame_rate, frame_length,
                    analyzer.samples_seen / rate, periodic)


def analyze_file(
    path: str | os.PathLike,
    rate: int = ANALYSIS_RATE,
    frame_rate: float = FRAME_RATE,
    order: int = LPC_ORDER,
    frame_length: int = FRAME_LENGTH,
    block_seconds: float = 30.0,
    voicing: bool = True,
    float32: bool = False,
) -> Features:
    """Analyse an audio file block by block (memory bounded for hour-long files).

    Gives the same frames as ``analyze(load(path, rate), ...)``, to rounding error; with
    ``float32`` the samples are first rounded to float32, as :func:`~lipmotion.audio.load`
    stores them, so the frames are those of ``analyze(load(path))`` to the last bits.
    """
    rate, frame_rate, order, frame_length = check_parameters(rate, frame_rate, order, frame_length)
    source_rate, _, source_samples = audio_info(path)
    n_samples = resampled_length(source_samples, source_rate, rate)
    _check_length(n_samples, frame_length, rate, str(path))
    blocks = (b.astype(np.float32) if float32 else b for b in iter_blocks(path, rate, block_seconds))
    return _analyze_blocks(blocks, n_samples, rate, frame_rate, order, frame_length, voicing,
                           f"{path}: the file")


# ---------------------------------------------------------------------------
# Files


def feature_columns(features: Features) -> list[str]:
    """Column names of a feature table: time, energy, energy_db, lpcc_1 .. lpcc_q (and voicing,
    when the features have it)."""
    q = features.lpcc.shape[1]
    voicing = [] if features.voicing is None else ["voicing"]
    return ["time", "energy", "energy_db"] + [f"lpcc_{i}" for i in range(1, q + 1)] + voicing


def save_features(features: Features, path: str | os.PathLike) -> None:
    """Write features as CSV (``.csv``) or NumPy archive (``.npz``), atomically.

    CSV columns: ``time`` (frame centre, s), ``energy``, ``energy_db``,
    ``lpcc_1 .. lpcc_p``, ``voicing`` (:func:`periodicity`, 0..1; left out when the features
    have none). The ``.npz`` holds the same arrays by those names (``lpcc`` as one (T, p) array)
    plus ``lpc`` and the analysis parameters.
    """

    suffix = os.path.splitext(str(path))[1].lower()
    if suffix not in (".csv", ".npz") and is_stream(path):
        suffix = ".csv"  # stdout, a device or a FIFO: the text table
    if suffix not in (".csv", ".npz"):
        raise LipmotionError(f"{path}: unknown feature file type {suffix!r}; use .csv or .npz")
    with atomic_output(path) as tmp:
        if suffix == ".csv":
            voicing = [] if features.voicing is None else [features.voicing]
            table = np.column_stack([features.times, features.energy, features.energy_db, features.lpcc,
                                     *voicing])
            header = ",".join(feature_columns(features))
            np.savetxt(tmp, table, delimiter=",", header=header, comments="", fmt="%.10g")
        else:
            extra = {} if features.voicing is None else {"voicing": features.voicing}
            with open(tmp, "wb") as fh:
                np.savez(
                    fh, time=features.times, energy=features.energy, energy_db=features.energy_db,
                    lpcc=features.lpcc, lpc=features.lpc, rate=features.rate,
                    frame_rate=features.frame_rate, frame_length=features.frame_length,
                    duration=features.duration, **extra,
                )


# ---- the LPC envelope: speech-band energy, prediction gain, formants -------------------

#: Frames whose model spectra are computed at once (a 512-point spectrum of 4096 frames: 8 MB).
_SPECTRUM_BLOCK = 4096


def _inverse_filter_power(a: np.ndarray, n_fft: int) -> np.ndarray:
    """|1 - sum a(k) e^{-jwk}|^2 of each frame on the ``n_fft``-point rfft grid, floored at
    1e-12: the all-pole model spectrum of predictor ``a`` (T, p) is its reciprocal.

    The DFT of the p + 1 taps as two matrix products with a cosine and a sine table: 2.5-4
    times as fast as a zero-padded rfft of so short a polynomial (equal to 1e-11).
    """
    cos, sin = _dft_tables(n_fft, a.shape[1] + 1)
    taps = np.hstack([np.ones((a.shape[0], 1)), -a])
    re, im = taps @ cos, taps @ sin
    return np.maximum(re * re + im * im, 1e-12)


@functools.lru_cache(maxsize=16)
def _dft_tables(n_fft: int, n_taps: int) -> tuple[np.ndarray, np.ndarray]:
    """(n_taps, n_fft/2 + 1) ``cos(w_m k)`` and ``sin(w_m k)`` on the rfft grid (read-only)."""
    angle = 2.0 * np.pi * np.outer(np.arange(n_taps), np.arange(n_fft // 2 + 1)) / n_fft
    tables = np.cos(angle), np.sin(angle)
    for table in tables:
        table.setflags(write=False)
    return tables


#: Power of the LPC model spectrum below this frequency does not count as speech, Hz.
SPEECH_BAND_LOW_HZ: float = 150.0


def speech_band_db(energy_db: np.ndarray, lpc: np.ndarray, rate: float,
                   low_hz: float = SPEECH_BAND_LOW_HZ) -> np.ndarray:
    """Short-time energy in dB, less the share of the LPC envelope's power below ``low_hz``.

    ``energy_db + 10 log10(1 - P_low / P)``, with P the power of the all-pole
    model 1 / |1 - sum a(k) e^{-jwk}|^2 on a 512-point grid. Voiced speech loses
    0.5-3 dB; rumble, hum and handling noise (all their power below 150 Hz) lose
    20-30 dB, so they never open the mouth. (l_m is still the paper's energy;
    the LPC it is weighted by is the paper's a_m.)
    """
    a = np.asarray(lpc, dtype=np.float64)
    e = np.asarray(energy_db, dtype=np.float64)
    if a.shape[0] == 0:
        return e.copy()
    return e + 10.0 * np.log10(np.maximum(1.0 - per_frame(_low_share, a, rate=rate,
                                                            low_hz=low_hz), 1e-6))


def _low_share(a: np.ndarray, rate: float, low_hz: float) -> np.ndarray:
    """Share (T,) of the all-pole model's power (512-point grid) below ``low_hz``."""
    freq = np.fft.rfftfreq(512, 1.0 / rate)
    low = np.empty(a.shape[0])
    for i in range(0, a.shape[0], _SPECTRUM_BLOCK):  # a block at a time: memory stays bounded
        power = 1.0 / _inverse_filter_power(a[i : i + _SPECTRUM_BLOCK], 512)
        low[i : i + _SPECTRUM_BLOCK] = power[:, freq < low_hz].sum(axis=1) / power.sum(axis=1)
    return low


def prediction_gain_db(lpc: np.ndarray, n_fft: int = 256) -> np.ndarray:
    """LPC prediction gain R(0) / E_p of each frame, dB: how far it resonates (noise ~ 0-8 dB).

    The mean over frequency of the all-pole model spectrum 1 / |1 - sum a(k) e^{-jwk}|^2
    on an ``n_fft``-point rfft grid (T,).
    """
    a = np.asarray(lpc, dtype=np.float64)
    mean = np.concatenate([np.zeros(0)] + [
        np.mean(1.0 / _inverse_filter_power(a[i : i + _SPECTRUM_BLOCK], n_fft), axis=1)
        for i in range(0, a.shape[0], _SPECTRUM_BLOCK)])
    return 10.0 * np.log10(mean)


#: Number of formant features per frame (F1, F2, F3 in octaves re 1 kHz).
N_FORMANTS: int = 3
#: Formant search band, Hz, and the widest bandwidth accepted as a formant, Hz.
FORMANT_BAND = (150.0, 5000.0)
FORMANT_MAX_BANDWIDTH = 700.0
#: Stand-ins when fewer formants are found (a neutral vocal tract), Hz.
FORMANT_DEFAULTS = (500.0, 1500.0, 2500.0)


def formants(lpc: np.ndarray, rate: float, pre_emphasis_hz: float = 0.0,
             where: np.ndarray | None = None) -> np.ndarray:
    """F1..F3 of each frame from the roots of the LPC polynomial, in octaves re 1 kHz.

    The predictor ``s[n] ~ sum a(k) s[n-k]`` has the all-pole model
    1 / (1 - sum a(k) z^-k); its complex roots with frequency in
    :data:`FORMANT_BAND` and bandwidth below :data:`FORMANT_MAX_BANDWIDTH`,
    sorted, are the formants (FACE.md: F1 rises with the mouth opening, F2 is
    high for spread front vowels, low for rounded back ones). Missing ones take
    :data:`FORMANT_DEFAULTS`. Returns (T, 3).

    With ``pre_emphasis_hz`` > 0 the roots are those of an all-pole model of the
    same order refitted to the model spectrum pre-emphasised from that frequency
    (``|1 - mu e^{-jw}|^2``, ``mu = exp(-2 pi pre_emphasis_hz / rate)``; Praat's
    formant analysis pre-emphasises from 50 Hz). Without it the steep glottal
    slope of voiced speech takes a pole pair of its own at high pitch: at 200 Hz
    an [i] (F1 300, F2 2300 Hz) reads 240 and 490 Hz, an open [e] at 260 Hz
    reads F1 490 instead of 650 Hz; pre-emphasised, both are within 5 %.
    The paper's LPC and cepstrum (``lpc``, ``lpcc``) are not changed.

    ``where`` (T,) bool, optional: only those frames are analysed, the others get the defaults
    (the mapping needs no formants where the loudness is 0, :func:`frame_inputs`).
    """
    a = np.asarray(lpc, dtype=np.float64)
    t, p = a.shape
    out = np.tile(np.log2(np.array(FORMANT_DEFAULTS) / 1000.0), (t, 1))
    if t == 0 or p < 2:
        return out
    ok = np.all(np.isfinite(a), axis=1) & np.any(a != 0, axis=1)
    if where is not None:
        ok &= np.asarray(where, dtype=bool)
    roots = np.zeros((t, p), dtype=complex)
    if ok.any():
        roots[ok] = per_frame(_lpc_roots, a[ok], rate=rate, pre_emphasis_hz=pre_emphasis_hz)
    freq = np.angle(roots) * rate / (2 * np.pi)
    bw = -np.log(np.maximum(np.abs(roots), 1e-12)) * rate / np.pi
    good = (roots.imag > 0) & (freq >= FORMANT_BAND[0]) & (freq <= FORMANT_BAND[1]) & (
        bw < FORMANT_MAX_BANDWIDTH) & ok[:, None]
    f = np.where(good, freq, np.inf)
    f.sort(axis=1)
    for k in range(N_FORMANTS):
        col = f[:, k]
        has = np.isfinite(col)
        out[has, k] = np.log2(col[has] / 1000.0)
    return out


def _lpc_roots(a: np.ndarray, rate: float, pre_emphasis_hz: float) -> np.ndarray:
    """Roots (T, >= p) of each frame's 1 - sum a(k) z^-k (pre-emphasised first, see
    :func:`formants`) with a bandwidth below :data:`FORMANT_MAX_BANDWIDTH`, the upper half
    plane's one of each conjugate pair, zero-padded: the roots :func:`formants` can use.

    Newton's method from each minimum of |A| on a circle inside the unit circle finds the sharp
    roots (:func:`_newton_roots`). Dividing them out must leave a polynomial without a root
    that sharp (:func:`_inside_radius`); where it does not (about 6 % of speech frames: a
    missed pole pair near the bandwidth limit), the frame's roots are the eigenvalues of its
    companion matrix. Equal to the eigenvalues to 1e-8, in a third of their time.
    """
    t, p = a.shape
    if pre_emphasis_hz > 0:
        a = _pre_emphasised_lpc(a, rate, pre_emphasis_hz)
    radius = float(np.exp(-np.pi * FORMANT_MAX_BANDWIDTH / rate))
    if t < _NEWTON_ABOVE:  # a live block: eigenvalues cost less than the search's set-up
        roots, found, complete = np.zeros((t, 0), complex), np.zeros((t, 0), bool), np.zeros(t, bool)
    else:
        roots, found, complete = _newton_roots(a, radius)
    out = np.zeros((t, max(p, roots.shape[1])), dtype=complex)
    # (the real roots were found only for the check)
    out[:, : roots.shape[1]] = np.where(found & complete[:, None] & (roots.imag > 0), roots, 0.0)
    rest = np.flatnonzero(~complete)
    if rest.size:
        comp = np.zeros((rest.size, p, p))
        comp[:, 0, :] = a[rest]
        comp[:, np.arange(1, p), np.arange(p - 1)] = 1.0
        eig = np.linalg.eigvals(comp)
        out[rest] = 0.0
        out[rest, :p] = np.where((np.abs(eig) > radius) & (eig.imag > 0), eig, 0.0)
    return out


#: The circle (radius, and points over its upper half) on which the minima of |A| seed the
#: Newton search for the sharp LPC roots: 0.92 missed the fewest of 0.88-0.96.
_SEED_RADIUS, _SEED_POINTS = 0.92, 128
#: Fewer frames than this (live blocks) take the eigenvalues: for 1-4 frames in half the time.
_NEWTON_ABOVE = 32
#: Newton iterations per pass; after each, only the seeds not yet converged go on (a seed has
#: converged when its step is below 1e-7 of it: the step taken leaves an error near 1e-14).
_NEWTON_PASSES = (4, 2, 2, 2, 2, 2)


def _newton_roots(a: np.ndarray, radius: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The roots of P(z) = z^p - sum a(k) z^(p-k) of each frame (T, p) outside ``radius``, by
    Newton's method from the minima of |A| on the circle of :data:`_SEED_RADIUS`.

    Returns (roots (T, K) complex, found (T, K) bool, complete (T,) bool): the distinct
    converged roots of magnitude above ``radius`` (the upper half plane's one of each
    conjugate pair, real ones too) where ``found``, and whether they are all such roots of
    their frame (the polynomial with them divided out has none).
    """
    t, p = a.shape
    coef = np.hstack([np.ones((t, 1)), -a])  # P's coefficients, highest power first
    with np.errstate(over="ignore", invalid="ignore", divide="ignore"):  # huge a: no root
        cos, sin, w = _seed_tables(p + 1)
        taps = coef.astype(np.float32)  # the seeds need no more; Newton runs in float64
        re, im = taps @ cos, taps @ sin
        v = re * re
        v += im * im  # |A(r e^jw)|^2 for 0 <= w <= pi
        d = np.diff(v, axis=1)
        falling = d < 0
        minimum = np.empty(v.shape, bool)  # the ends are minima against their mirror images
        minimum[:, 0], minimum[:, -1] = d[:, 0] > 0, falling[:, -1]
        np.greater(falling[:, :-1], falling[:, 1:], out=minimum[:, 1:-1])
        frame, at = np.nonzero(minimum)  # sorted by frame
        z = _SEED_RADIUS * np.exp(1j * w[at])
        cf = np.ascontiguousarray(coef.T[:, frame])  # (p + 1, seeds)
        done = np.zeros(z.size, bool)
        todo = np.arange(z.size)
        for iterations in _NEWTON_PASSES:
            zs, cs = z[todo], cf if todo.size == z.size else cf[:, todo]
            for _ in range(iterations):
                pz, dz = zs + cs[1], np.ones_like(zs)  # Horner: P(z) and P'(z)
                for i in range(2, p + 1):
                    dz *= zs
                    dz += pz
                    pz *= zs
                    pz += cs[i]
                step = pz / dz
                finite = np.isfinite(step)
                zs = zs - np.where(finite, step, 0.0)
            z[todo] = zs
            converged = finite & (np.abs(step) <= 1e-7 * np.maximum(np.abs(zs), 1e-3))
            done[todo[converged]] = True
            todo = todo[~converged]
            if todo.size == 0:
                break
    z = np.where(z.imag < 0, np.conj(z), z)
    real = np.abs(z.imag) < 1e-9
    z = np.where(real, z.real + 0j, z)
    # the seeds of each frame side by side: slot j holds its (j + 1)-th seed
    slot = np.arange(frame.size) - np.searchsorted(frame, frame)
    k = int(slot.max(initial=-1)) + 1
    roots = np.zeros((t, k), dtype=complex)
    found = np.zeros((t, k), bool)
    is_real = np.zeros((t, k), bool)
    roots[frame, slot], is_real[frame, slot] = z, real
    found[frame, slot] = done & (np.abs(z) > radius)
    for j in range(1, k):  # seeds that found a root an earlier seed found
        for i in range(j):
            found[:, j] &= ~(found[:, i] & (np.abs(roots[:, j] - roots[:, i]) < 1e-7))
    return roots, found, _inside_radius(_deflated(coef, roots, found, is_real), radius)


@functools.lru_cache(maxsize=4)
def _seed_tables(n_taps: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """float32 (n_taps, :data:`_SEED_POINTS` + 1) tables of ``r^-k cos(w k)`` and
    ``r^-k sin(w k)`` (r = :data:`_SEED_RADIUS`), and w, 0..pi (read-only)."""
    k = np.arange(n_taps)[:, None]
    w = np.pi * np.arange(_SEED_POINTS + 1) / _SEED_POINTS
    scale = _SEED_RADIUS ** -k
    tables = ((np.cos(k * w) * scale).astype(np.float32),
              (np.sin(k * w) * scale).astype(np.float32), w)
    for table in tables:
        table.setflags(write=False)
    return tables


def _deflated(coef: np.ndarray, roots: np.ndarray, found: np.ndarray, real: np.ndarray
              ) -> np.ndarray:
    """Each frame's polynomial (T, p + 1; highest power first, monic) with its ``roots``
    (T, K) divided out where ``found`` (a ``real`` root alone, a complex one with its
    conjugate), padded with zeros after the quotient's last coefficient."""
    t, n = coef.shape
    poly, degree = coef.copy(), np.full(t, n - 1)
    for j in range(roots.shape[1]):
        f = np.flatnonzero(found[:, j])
        r, zj = real[f, j], roots[f, j]
        b = np.where(r, -zj.real, -2.0 * zj.real)  # divide by z^2 + b z + c (c = 0: z + b)
        c = np.where(r, 0.0, np.abs(zj) ** 2)
        old = poly[f]
        q = np.zeros_like(old)
        q[:, 0] = 1.0
        q[:, 1] = old[:, 1] - b
        for i in range(2, n):
            q[:, i] = old[:, i] - b * q[:, i - 1] - c * q[:, i - 2]
        degree[f] -= np.where(r, 1, 2)
        q[np.arange(n)[None, :] > degree[f][:, None]] = 0.0  # the remainder (about 0) goes
        poly[f] = q
    return poly


def _inside_radius(poly: np.ndarray, radius: float) -> np.ndarray:
    """(T,) whether every root of each monic polynomial (T, p + 1; highest power first) lies
    within ``radius``: its reflection coefficients (the Levinson recursion run backwards, the
    Schur-Cohn test) with z scaled by ``radius`` all of magnitude below 1."""
    p = poly.shape[1] - 1
    a = -poly[:, 1:] * radius ** -np.arange(1.0, p + 1)
    ok = np.ones(poly.shape[0], bool)
    for m in range(p, 0, -1):
        k = a[:, m - 1]
        ok &= np.abs(k) < 1.0
        if m > 1:
            km = np.where(ok, k, 0.0)[:, None]
            a = (a[:, : m - 1] + km * a[:, m - 2::-1]) / (1.0 - km * km)
    return ok


def _pre_emphasised_lpc(a: np.ndarray, rate: float, pre_emphasis_hz: float) -> np.ndarray:
    """Predictor coefficients (same order) of the all-pole spectrum of ``a`` pre-emphasised.

    The autocorrelation of ``|1 - mu e^{-jw}|^2 / |A(e^{jw})|^2`` is
    ``(1 + mu^2) r(k) - mu (r(k-1) + r(k+1))`` with r that of ``1 / |A|^2``, which the
    reflection coefficients of ``a`` give exactly (:func:`model_autocorrelation`); then the
    Levinson recursion. Frames whose ``a`` is not a stable filter are returned unchanged.
    """
    p = a.shape[1]
    mu = np.exp(-2.0 * np.pi * pre_emphasis_hz / rate)
    r, stable = model_autocorrelation(a, p + 1)
    before = np.concatenate([r[:, 1:2], r[:, :p]], axis=1)  # r(|k - 1|), k = 0..p
    emphasised = levinson((1.0 + mu * mu) * r[:, : p + 1] - mu * (before + r[:, 1:]), p)[0]
    return np.where(stable[:, None], emphasised, a)


def model_autocorrelation(a: np.ndarray, n_lags: int) -> tuple[np.ndarray, np.ndarray]:
    """Autocorrelation r(0..n_lags) of the all-pole model ``1 / A(z)``, A = 1 - sum a(k) z^-k.

    The exact (not frequency-sampled) autocorrelation of the model's impulse response, from
    the reflection coefficients (the Levinson recursion run backwards) and then forward
    again (Markel and Gray 1976); beyond lag p by the predictor itself. Vectorised over
    frames: (T, p) -> ((T, n_lags + 1), stable (T,)); an unstable frame (a reflection
    coefficient of magnitude >= 1) has r = 0 and stable False.
    """
    a = np.asarray(a, dtype=np.float64)
    t, p = a.shape
    steps = [a]  # predictors of order p, p-1, .., 1 (step-down)
    k = np.zeros((t, p))
    for m in range(p, 0, -1):
        k[:, m - 1] = steps[-1][:, m - 1]
        if m > 1:
            km = k[:, m - 1:m]
            with np.errstate(divide="ignore", invalid="ignore"):
                steps.append((steps[-1][:, : m - 1] + km * steps[-1][:, m - 2::-1]) / (1.0 - km * km))
    stable = np.all(np.abs(k) < 1.0, axis=1)
    k = np.where(stable[:, None], k, 0.0)
    steps = [np.where(stable[:, None], s, 0.0) for s in steps[::-1]]  # order 1 .. p
    r = np.zeros((t, n_lags + 1))
    r[:, 0] = 1.0 / np.prod(1.0 - k * k, axis=1)  # unit prediction error
    err = r[:, 0].copy()
    for i in range(min(p, n_lags)):  # r(i+1) = k(i+1) E(i) + sum_j a_i(j) r(i+1-j)
        r[:, i + 1] = k[:, i] * err + (np.einsum("ij,ij->i", steps[i - 1], r[:, i:0:-1]) if i else 0.0)
        err = err * (1.0 - k[:, i] ** 2)
    for m in range(p + 1, n_lags + 1):  # r(m) = sum_j a(j) r(m-j)
        r[:, m] = np.einsum("ij,ij->i", steps[-1], r[:, m - 1:m - p - 1:-1])
    r[~stable] = 0.0
    return r, stable
