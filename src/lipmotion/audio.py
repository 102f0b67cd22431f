"""Speech in: load any audio file libsndfile reads, downmix, resample.

The paper analyses 11,025 Hz mono speech. :func:`load` reads a file through
soundfile (WAV PCM 8/16/24/32-bit and float, FLAC, OGG, ...; any channel count;
8 kHz to 192 kHz), averages the channels, removes a DC offset that matters
(:func:`dc_offset`) and resamples with a polyphase anti-aliasing filter
(:func:`scipy.signal.resample_poly`'s, :func:`resample_poly`).

Long files need not fit in memory: :func:`iter_blocks` yields the same samples
block by block, through :class:`StreamingResampler`, which gives exactly the
samples :func:`resample` gives on the whole signal.
"""

from __future__ import annotations

import functools
import os
import warnings
from collections.abc import Iterator
from dataclasses import dataclass
from math import gcd
from pathlib import Path

import numpy as np
from numpy.lib.stride_tricks import sliding_window_view

from .errors import LipmotionError, LipmotionWarning

# soundfile is imported where used, so commands that read no audio do not load it

#: The paper's analysis rate, Hz.
ANALYSIS_RATE: int = 11025

#: Sample rates accepted on input, Hz.
MIN_INPUT_RATE: int = 8000
MAX_INPUT_RATE: int = 192000


@dataclass(frozen=True)
class Audio:
    """Mono audio at one sample rate.

    Attributes
    ----------
    samples : ndarray, shape (n,), float32
        Samples in [-1, 1] (full scale = 1).
    rate : int
        Sample rate of ``samples``, Hz.
    source_rate : int
        Sample rate of the file it came from, Hz (= ``rate`` if not from a file).
    path : str or None
        The file it came from.
    """

    samples: np.ndarray
    rate: int
    source_rate: int = 0
    path: str | None = None

    def __post_init__(self) -> None:
        x = np.ascontiguousarray(self.samples, dtype=np.float32)
        if x.ndim != 1:
            raise LipmotionError("Audio.samples must be 1-D (mono); downmix first")
        object.__setattr__(self, "samples", x)
        object.__setattr__(self, "rate", int(self.rate))
        if not self.source_rate:
            object.__setattr__(self, "source_rate", int(self.rate))

    @property
    def duration(self) -> float:
        """Length in seconds."""
        return self.samples.size / self.rate

    def at_rate(self, rate: int = ANALYSIS_RATE) -> Audio:
        """This audio at ``rate`` Hz (:func:`resample`; itself when it is at that rate already),
        keeping its source rate and path."""
        if self.rate == int(rate):
            return self
        return Audio(resample(self.samples, self.rate, rate), rate, self.source_rate, self.path)


def _ratio(from_rate: int, to_rate: int) -> tuple[int, int]:
    g = gcd(int(from_rate), int(to_rate))
    return int(to_rate) // g, int(from_rate) // g


@functools.lru_cache(maxsize=8)
def _polyphase_filter(up: int, down: int) -> tuple[np.ndarray, int]:
    """resample_poly's default filter as a polyphase table: (up, K) taps, and the output offset.

    ``firwin(2 * 10 * max(up, down) + 1, 1 / max(up, down), window=("kaiser", 5.0)) * up``,
    zero-padded in front as resample_poly pads it; row ``ph`` holds the taps ``ph + k * up``.
    """
    max_rate = max(up, down)
    half_len = 10 * max_rate
    m = np.arange(2 * half_len + 1) - half_len
    h = np.sinc(m / max_rate) / max_rate * np.kaiser(2 * half_len + 1, 5.0)
    h = h / h.sum() * up
    n_pre_pad = down - half_len % down
    h = np.concatenate([np.zeros(n_pre_pad), h])
    k = -(-h.size // up)
    table = np.zeros(up * k)
    table[: h.size] = h
    table = table.reshape(k, up).T.copy()
    table.setflags(write=False)
    return table, (half_len + n_pre_pad) // down


def resample_poly(x: np.ndarray, up: int, down: int) -> np.ndarray:
    """:func:`scipy.signal.resample_poly` (default Kaiser filter, zero padding), in numpy.

    The same filter and output samples, to rounding error; written here because importing
    scipy.signal takes over a second, more than resampling a 10-minute file (issue 28, and
    docs/experiments.md for the comparison with python-soxr).
    """
    x = np.asarray(x, dtype=np.float64)
    n_out = -(-x.size * up // down)
    table, pre_remove = _polyphase_filter(up, down)
    k = table.shape[1]
    padded = np.concatenate([np.zeros(k - 1), x, np.zeros(k + down)])
    windows = sliding_window_view(padded, k)  # windows[i] = x[i - k + 1 .. i]
    y = np.empty(n_out)
    # output j = sum_k h[t % up + k up] x[t // up - k], t = (j + pre_remove) down: the outputs
    # j = r, r + up, r + 2 up, ... share one phase and their inputs advance by `down`, so each
    # such run is one product of strided windows and the phase's taps; chunks of 512 runs keep
    # the windows in cache
    taps = table[:, ::-1]
    chunk = up * 512
    for c0 in range(0, n_out, chunk):
        c1 = min(n_out, c0 + chunk)
        for j0 in range(c0, min(c1, c0 + up)):
            t = (j0 + pre_remove) * down
            y[j0:c1:up] = windows[t // up :: down][: len(range(j0, c1, up))] @ taps[t % up]
    return y


def resampled_length(n: int, from_rate: int, to_rate: int) -> int:
    """How many samples :func:`resample` (and :func:`iter_blocks`) make of ``n``."""
    if int(from_rate) == int(to_rate):
        return int(n)
    up, down = _ratio(from_rate, to_rate)
    return -(-int(n) * up // down)


def resample(samples: np.ndarray, from_rate: int, to_rate: int) -> np.ndarray:
    """Resample with a polyphase anti-aliasing FIR filter.

    Parameters
    ----------
    samples : ndarray, shape (n,)
        Input signal.
    from_rate, to_rate : int
        Sample rates in Hz.

    Returns
    -------
    ndarray, shape (ceil(n * to_rate / from_rate),), float64
        Output sample ``j`` estimates the input at time ``j / to_rate`` seconds.
    """
    x = np.asarray(samples, dtype=np.float64)
    if int(from_rate) == int(to_rate):
        return x.copy()
    up, down = _ratio(from_rate, to_rate)
    return resample_poly(x, up, down)


class StreamingResampler:
    """Block-wise resampling that reproduces :func:`resample` on the whole signal.

    Blocks of any size go in; out come the output samples whose filter support is
    complete. Each step runs :func:`scipy.signal.resample_poly` on a segment that
    starts on the filter's phase grid with enough context on both sides, and keeps
    the interior outputs, so results match the one-shot call to rounding error.
    Memory is bounded by the block size plus a few filter lengths.

    Parameters
    ----------
    from_rate, to_rate : int
        Sample rates in Hz.
    """

    def __init__(self, from_rate: int, to_rate: int):
        self.from_rate = int(from_rate)
        self.to_rate = int(to_rate)
        self.up, self.down = _ratio(self.from_rate, self.to_rate)
        # resample_poly's default filter has 2 * 10 * max(up, down) + 1 taps at the
        # upsampled rate: half of it, in input samples, rounded up to the phase grid.
        half_in = 10 * max(self.up, self.down) // self.up + 2
        self._pad = -(-half_in // self.down) * self.down
        self._buf = np.zeros(0)
        self._buf_start = 0  # input index of self._buf[0]
        self._next_out = 0  # index of the next output sample to emit
        self._n_in = 0

    @property
    def latency_samples(self) -> int:
        """Input samples the resampler holds back before it can emit an output."""
        return self._pad + self.down

    def _emit(self, final: bool) -> np.ndarray:
        n_total_out = -(-self._n_in * self.up // self.down)
        if final:
            last_out = n_total_out
        else:
            # outputs j with support inside what we have: input time j*down/up + pad <= n_in
            last_out = max(0, ((self._n_in - self._pad) * self.up) // self.down)
            last_out = min(last_out, n_total_out)
        if last_out <= self._next_out:
            return np.zeros(0)
        # segment of input starting on the phase grid (multiple of down), with context
        first_in = (self._next_out * self.down) // self.up - self._pad
        first_in = max(0, (first_in // self.down) * self.down)
        end_in = min(self._n_in, -(-last_out * self.down // self.up) + self._pad)
        seg = self._buf[first_in - self._buf_start : end_in - self._buf_start]
        y = resample_poly(seg, self.up, self.down)
        offset = first_in * self.up // self.down
        out = y[self._next_out - offset : last_out - offset]
        self._next_out = last_out
        # drop input no longer needed as context
        keep_from = (self._next_out * self.down) // self.up - self._pad
        keep_from = max(0, (keep_from // self.down) * self.down)
        if keep_from > self._buf_start:
            self._buf = self._buf[keep_from - self._buf_start :]
            self._buf_start = keep_from
        return out

    def push(self, samples: np.ndarray) -> np.ndarray:
        """Feed input samples; return the output samples that are now complete."""
        x = np.asarray(samples, dtype=np.float64).ravel()
        self._n_in += x.size
        if self.up == self.down == 1:  # same rate: pass the samples through
            return x.copy()
        self._buf = np.concatenate([self._buf, x]) if self._buf.size else x.copy()
        return self._emit(final=False)

    def flush(self) -> np.ndarray:
        """End of input: return the remaining output samples."""
        if self.up == self.down == 1:  # push passed everything through already
            return np.zeros(0)
        return self._emit(final=True)


def _open(path: str | os.PathLike):
    """The file opened as a :class:`soundfile.SoundFile`, checked (one-line errors)."""
    import soundfile as sf

    p = Path(path)
    if not p.exists():
        raise LipmotionError(f"{p}: no such audio file; check the path")
    if p.is_dir():
        raise LipmotionError(f"{p}: is a folder, expected an audio file")
    if p.stat().st_size == 0:
        raise LipmotionError(f"{p}: the file is empty; give a WAV, FLAC or OGG file with speech")
    try:
        f = sf.SoundFile(str(p))
    except (sf.LibsndfileError, RuntimeError, TypeError) as exc:
        detail = str(exc).split(":")[-1].strip() or "unknown format"
        raise LipmotionError(
            f"{p}: not a readable audio file ({detail}); give a WAV, FLAC or OGG file"
        ) from None
    if f.frames == 0:
        f.close()
        raise LipmotionError(f"{p}: the audio has no samples; give a file with speech")
    if not MIN_INPUT_RATE <= f.samplerate <= MAX_INPUT_RATE:
        rate = f.samplerate
        f.close()
        raise LipmotionError(
            f"{p}: sample rate {rate} Hz is not supported; use {MIN_INPUT_RATE}-{MAX_INPUT_RATE} Hz"
        )
    if f.format in ("WAV", "WAVEX"):
        _warn_if_cut_short(p, f)
    return f


def _wav_data_chunk(path: Path) -> tuple[int, int] | None:
    """(declared size, bytes present) of a RIFF WAVE file's data chunk; None if not found."""
    size = path.stat().st_size
    with open(path, "rb") as fh:
        head = fh.read(12)
        if len(head) < 12 or head[:4] != b"RIFF" or head[8:12] != b"WAVE":
            return None
        at = 12
        for _ in range(64):  # a WAV has a handful of chunks before its data
            fh.seek(at)
            chunk = fh.read(8)
            if len(chunk) < 8:
                return None
            n = int.from_bytes(chunk[4:8], "little")
            if chunk[:4] == b"data":
                return n, size - at - 8
            at += 8 + n + (n & 1)
    return None


def _warn_if_cut_short(path: Path, f) -> None:
    """A warning when a WAV's header promises more samples than the file holds (a cut copy).

    libsndfile reads what is there without a word. Sizes of 0 and 0xFFFFFFFF mean
    "unknown" (a recorder that never finished its header) and are not warned about.
    """
    try:
        found = _wav_data_chunk(path)
    except OSError:
        return
    if found is None:
        return
    declared, present = found
    if declared in (0, 0xFFFFFFFF) or declared <= present:
        return
    frame_bytes = present / max(f.frames, 1)
    promised = declared / frame_bytes / f.samplerate if frame_bytes > 0 else float("nan")
    if promised - f.frames / f.samplerate < 0.01:  # a few bytes short (a padded or cut last frame)
        return
    warnings.warn(LipmotionWarning(
        f"{path}: the file is cut short: its header promises {promised:.2f} s, "
        f"{f.frames / f.samplerate:.2f} s are there; using what is there"), stacklevel=1)


def _check_finite(block: np.ndarray, path: str | os.PathLike) -> None:
    if not np.all(np.isfinite(block)):
        raise LipmotionError(
            f"{path}: the audio contains NaN or infinite samples; re-export it as PCM"
        )


def check_rate(rate: int) -> int:
    """Validate an analysis rate in Hz (integer, 4,000-48,000)."""
    if isinstance(rate, float) and not float(rate).is_integer():
        raise LipmotionError(f"sample rate must be a whole number of Hz, got {rate}")
    rate = int(rate)
    if not 4000 <= rate <= 48000:
        raise LipmotionError(f"analysis rate {rate} Hz is not supported; use 4000-48000 Hz")
    return rate


def info(path: str | os.PathLike) -> tuple[int, int, int]:
    """(sample rate Hz, channels, samples per channel) of an audio file, checked as by load."""
    with _open(path) as f:
        return f.samplerate, f.channels, f.frames


#: A DC offset (the mean of the first DC_WINDOW_S seconds) is removed before analysis when it
#: exceeds both DC_MIN (full scale = 1) and DC_MIN_RATIO of the samples' standard deviation. An
#: offset halves the mouth motion (the energy's range shrinks); recordings without one (their
#: mean is < 1 % of the deviation) are left exactly as they are.
DC_MIN: float = 1e-3
DC_MIN_RATIO: float = 0.05
DC_WINDOW_S: float = 30.0


def dc_offset(mono: np.ndarray) -> float:
    """The DC offset to subtract from a file's mono samples, from their first DC_WINDOW_S
    seconds (``mono`` is that stretch); 0.0 when it is too small to matter."""
    if mono.size == 0:
        return 0.0
    m = float(np.mean(mono))
    return m if abs(m) > DC_MIN and abs(m) > DC_MIN_RATIO * float(np.std(mono)) else 0.0


def load(path: str | os.PathLike, rate: int = ANALYSIS_RATE) -> Audio:
    """Read an audio file as mono at ``rate`` Hz.

    Parameters
    ----------
    path : path-like
        Any file libsndfile reads (WAV, FLAC, OGG, AIFF, ...).
    rate : int
        Target sample rate in Hz (default 11,025, the paper's).

    Returns
    -------
    Audio
        Mono float32 samples at ``rate``, channels averaged.

    Raises
    ------
    LipmotionError
        Missing, empty or unreadable file, unsupported rate, non-finite samples.
    """
    rate = check_rate(rate)
    with _open(path) as f:
        data = f.read(dtype="float64", always_2d=True)
        source_rate = f.samplerate
    _check_finite(data, path)
    mono = data.mean(axis=1)
    dc = dc_offset(mono[: int(DC_WINDOW_S * source_rate)])
    if dc:
        mono -= dc
    samples = resample(mono, source_rate, rate)
    return Audio(samples.astype(np.float32), rate, source_rate, str(path))


def iter_blocks(
    path: str | os.PathLike, rate: int = ANALYSIS_RATE, block_seconds: float = 30.0
) -> Iterator[np.ndarray]:
    """Yield a file's mono samples at ``rate`` Hz block by block (bounded memory).

    The concatenated blocks equal ``load(path, rate).samples`` (to rounding error).
    """
    rate = check_rate(rate)
    with _open(path) as f:
        source_rate = f.samplerate
        resampler = StreamingResampler(source_rate, rate)
        block = max(1, int(block_seconds * source_rate))
        head = f.read(int(DC_WINDOW_S * source_rate), dtype="float64", always_2d=True)
        _check_finite(head, path)
        dc = dc_offset(head.mean(axis=1))
        f.seek(0)
        for data in f.blocks(blocksize=block, dtype="float64", always_2d=True):
            _check_finite(data, path)
            mono = data[:, 0] if data.shape[1] == 1 else data.mean(axis=1)
            out = resampler.push(mono - dc if dc else mono)
            if out.size:
                yield out
        out = resampler.flush()
        if out.size:
            yield out



def sample_path() -> Path:
    """The bundled sample speech (espeak-ng, made by tools/make_sample.py)."""
    return Path(__file__).resolve().parent / "data" / "sample.wav"
