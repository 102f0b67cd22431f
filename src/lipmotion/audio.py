"""Speech in: load any audio file libsndfile or ffmpeg reads, downmix, resample.

The paper analyses 11,025 Hz mono speech. :func:`load` reads a file through
soundfile (WAV PCM 8/16/24/32-bit and float, FLAC, OGG, MP3, ...; any channel count;
8 kHz to 192 kHz); what libsndfile does not read (M4A/AAC voice memos, the sound of an MP4,
MOV, MKV or WebM video, WMA, AMR) ffmpeg decodes first (:func:`decoded_copy`). It averages the
channels, removes a DC offset that matters
(:func:`dc_offset`) and resamples with libsoxr (python-soxr): faster than a polyphase
filter and with far less aliasing (docs/experiments.md).

Long files need not fit in memory: :func:`iter_blocks` yields the same samples
block by block, through :class:`StreamingResampler`, which gives exactly the
samples :func:`resample` gives on the whole signal.
"""

from __future__ import annotations

import contextlib
import functools
import itertools
import os
import subprocess
import sys
import tempfile
import threading
import warnings
from collections import OrderedDict
from collections.abc import Iterator
from dataclasses import dataclass
from math import gcd
from pathlib import Path

import numpy as np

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


#: libsoxr's quality recipe for every rate change: "HQ" (20-bit precision, 91 % of the band
#: kept flat, aliasing below -130 dB; docs/experiments.md compares it with resample_poly).
SOXR_QUALITY = "HQ"


def resampled_length(n: int, from_rate: int, to_rate: int) -> int:
    """How many samples :func:`resample` (and :func:`iter_blocks`) make of ``n``: the nearest
    whole number to ``n * to_rate / from_rate``, a half rounded down."""
    if int(from_rate) == int(to_rate):
        return int(n)
    up, down = _ratio(from_rate, to_rate)
    q, r = divmod(int(n) * up, down)
    return q + (2 * r > down)


def _to_length(y: np.ndarray, n: int) -> np.ndarray:
    # libsoxr sizes its output from the ratio in floating point, so where n * to / from ends in
    # exactly a half it may give one sample more than resampled_length; never fewer (tested)
    return y[:n] if y.size >= n else np.concatenate([y, np.zeros(n - y.size)])


def resample(samples: np.ndarray, from_rate: int, to_rate: int) -> np.ndarray:
    """Resample with libsoxr (python-soxr), its :data:`SOXR_QUALITY` recipe.

    Parameters
    ----------
    samples : ndarray, shape (n,)
        Input signal.
    from_rate, to_rate : int
        Sample rates in Hz.

    Returns
    -------
    ndarray, shape (resampled_length(n, from_rate, to_rate),), float64
        Output sample ``j`` estimates the input at time ``j / to_rate`` seconds.
    """
    x = np.ascontiguousarray(samples, dtype=np.float64)
    if int(from_rate) == int(to_rate):
        return x.copy()
    import soxr

    y = soxr.resample(x, int(from_rate), int(to_rate), quality=SOXR_QUALITY)
    return _to_length(y, resampled_length(x.size, from_rate, to_rate))


@functools.lru_cache(maxsize=16)
def _stream_delay(from_rate: int, to_rate: int) -> int:
    """Input samples libsoxr's stream holds back at this rate change (measured once)."""
    import soxr

    stream = soxr.ResampleStream(from_rate, to_rate, 1, dtype="float64", quality=SOXR_QUALITY)
    n = from_rate  # a second of input: the filter is primed
    out = stream.resample_chunk(np.zeros(n))
    held = n * to_rate / from_rate - out.size
    return int(np.ceil(held * from_rate / to_rate))


class StreamingResampler:
    """Block-wise resampling that gives exactly the samples of :func:`resample` on the whole signal.

    Blocks of any size go in; out come the output samples libsoxr's stream has finished
    (``soxr.ResampleStream``, whose output does not depend on how the input is cut; tested).
    Memory is bounded by the block size plus the filter.

    Parameters
    ----------
    from_rate, to_rate : int
        Sample rates in Hz.
    """

    def __init__(self, from_rate: int, to_rate: int):
        self.from_rate = int(from_rate)
        self.to_rate = int(to_rate)
        self._n_in = 0
        self._n_out = 0
        self._stream = None
        if self.from_rate != self.to_rate:
            import soxr

            self._stream = soxr.ResampleStream(self.from_rate, self.to_rate, 1, dtype="float64",
                                               quality=SOXR_QUALITY)

    @property
    def latency_samples(self) -> int:
        """Input samples the resampler holds back before it can emit an output."""
        return 0 if self._stream is None else _stream_delay(self.from_rate, self.to_rate)

    def push(self, samples: np.ndarray) -> np.ndarray:
        """Feed input samples; return the output samples that are now complete."""
        x = np.ascontiguousarray(samples, dtype=np.float64).ravel()
        self._n_in += x.size
        if self._stream is None:  # same rate: pass the samples through
            return x.copy()
        y = self._stream.resample_chunk(x)
        self._n_out += y.size
        return y

    def flush(self) -> np.ndarray:
        """End of input: return the remaining output samples."""
        if self._stream is None:  # push passed everything through already
            return np.zeros(0)
        y = self._stream.resample_chunk(np.zeros(0), last=True)
        y = _to_length(y, max(0, resampled_length(self._n_in, self.from_rate, self.to_rate)
                              - self._n_out))
        self._n_out += y.size
        return y


#: Threads inside :func:`_quiet_stderr`, and the real stderr while any is (one lock: a thread
#: that saved fd 2 while another had it on /dev/null would restore /dev/null for good).
_QUIET = {"depth": 0, "saved": None}
_QUIET_LOCK = threading.Lock()


@contextlib.contextmanager
def _quiet_stderr() -> Iterator[None]:
    """The process's stderr (file descriptor 2) sent to /dev/null for a moment: libsndfile's
    MP3 decoder (libmpg123) prints its own warnings there when it opens a damaged or odd file,
    a line beside lipmotion's one-line error. Nested and concurrent uses share one redirect."""
    with _QUIET_LOCK:
        if _QUIET["depth"] == 0:
            try:
                sys.stderr.flush()
                saved = os.dup(2)
            except (OSError, ValueError, AttributeError):  # no fd 2 (an embedding application)
                saved = None
            if saved is not None:
                null = os.open(os.devnull, os.O_WRONLY)
                os.dup2(null, 2)
                os.close(null)
            _QUIET["saved"] = saved
        _QUIET["depth"] += 1
    try:
        yield
    finally:
        with _QUIET_LOCK:
            _QUIET["depth"] -= 1
            saved = _QUIET["saved"]
            if _QUIET["depth"] == 0 and saved is not None:
                os.dup2(saved, 2)
                os.close(saved)
                _QUIET["saved"] = None


def _open(path: str | os.PathLike):
    """The file opened as a :class:`soundfile.SoundFile`, checked (one-line errors); a file
    libsndfile does not read is opened as ffmpeg's decoded copy (:func:`decoded_copy`)."""
    import soundfile as sf

    p = Path(path)
    if not p.exists():
        raise LipmotionError(f"{p}: no such audio file; check the path")
    if p.is_dir():
        raise LipmotionError(f"{p}: is a folder, expected an audio file")
    if p.stat().st_size == 0:
        raise LipmotionError(f"{p}: the file is empty; give a recording with speech")
    decoded = False
    try:
        with _quiet_stderr():
            f = sf.SoundFile(str(p))
    except (sf.LibsndfileError, RuntimeError, TypeError) as exc:
        detail = str(exc).split(":")[-1].strip() or "unknown format"
        copy = decoded_copy(p, detail)
        f = sf.SoundFile(str(copy))
        decoded = True
    if f.frames == 0:
        f.close()
        raise LipmotionError(f"{p}: the audio has no samples; give a file with speech")
    if not MIN_INPUT_RATE <= f.samplerate <= MAX_INPUT_RATE:
        rate = f.samplerate
        f.close()
        raise LipmotionError(
            f"{p}: sample rate {rate} Hz is not supported; use {MIN_INPUT_RATE}-{MAX_INPUT_RATE} Hz"
        )
    if f.format in ("WAV", "WAVEX") and not decoded:
        _warn_if_cut_short(p, f)
    return f


#: ffmpeg's decoded copies (mono float WAVs in a folder of this process's) of the last few
#: files read that libsndfile does not read: a command opens its input more than once.
DECODED_KEPT = 2
_DECODED: OrderedDict = OrderedDict()  # (path, size, mtime) -> the copy's Path
_DECODED_FOLDER: list = []  # the TemporaryDirectory, made on first use
_DECODED_NAMES = itertools.count()


def decoded_copy(path: str | os.PathLike, why: str = "") -> Path:
    """A mono 32-bit float WAV of the first audio stream of ``path``, decoded by ffmpeg (the
    binary imageio-ffmpeg ships), its channels averaged as :func:`load` averages them, at the
    stream's own rate: for M4A/AAC, the sound of a video (MP4, MOV, MKV, WebM), WMA, AMR and
    whatever else libsndfile cannot read. ``why``: libsndfile's complaint, for the error.

    The copy lives in a temporary folder of this process (removed at exit); only the last
    :data:`DECODED_KEPT` are kept, so a batch worker does not pile them up.
    """
    p = Path(path)
    st = p.stat()
    key = (str(p.resolve()), st.st_size, st.st_mtime_ns)
    if key in _DECODED and _DECODED[key].exists():
        _DECODED.move_to_end(key)
        return _DECODED[key]
    import imageio_ffmpeg

    exe = imageio_ffmpeg.get_ffmpeg_exe()
    unreadable = (f"{p}: not a readable audio file (neither libsndfile nor ffmpeg reads it: {{}}); "
                  "give a WAV, FLAC, MP3 or M4A file, or a video with sound")
    # the stream's channel count and rate: the header of a WAV of its first 50 ms
    probe = subprocess.run([exe, "-v", "error", "-nostdin", "-i", str(p), "-map", "0:a:0",
                            "-t", "0.05", "-c:a", "pcm_f32le", "-f", "wav", "-"],
                           capture_output=True)
    if probe.returncode != 0 or len(probe.stdout) < 44:
        said = probe.stderr.decode("utf-8", "replace")
        if "matches no streams" in said:
            raise LipmotionError(f"{p}: no audio stream in it; give a recording with speech")
        raise LipmotionError(unreadable.format(_last_words(said) or why or "unknown format"))
    fmt = probe.stdout.find(b"fmt ", 12, 4096)  # the WAV's format chunk: its channel count
    channels = int.from_bytes(probe.stdout[fmt + 10: fmt + 12], "little") if fmt >= 0 else 0
    if not _DECODED_FOLDER:
        _DECODED_FOLDER.append(tempfile.TemporaryDirectory(prefix="lipmotion-decoded-"))
        _finalize_in_pool_workers(_DECODED_FOLDER[0].cleanup)
    copy = Path(_DECODED_FOLDER[0].name) / f"{next(_DECODED_NAMES)}.wav"
    mix = [] if channels <= 1 else [  # (an unknown count: all of them, which load averages)
        "-af", "pan=mono|c0=" + "+".join(f"{1.0 / channels!r}*c{i}" for i in range(channels))]
    run = subprocess.run([exe, "-v", "error", "-nostdin", "-y", "-i", str(p), "-map", "0:a:0",
                          *mix, "-c:a", "pcm_f32le", "-rf64", "auto", "-f", "wav", str(copy)],
                         capture_output=True)
    if run.returncode != 0:
        copy.unlink(missing_ok=True)
        raise LipmotionError(unreadable.format(
            _last_words(run.stderr.decode("utf-8", "replace")) or "decoding failed"))
    _DECODED[key] = copy
    while len(_DECODED) > DECODED_KEPT:
        _, old = _DECODED.popitem(last=False)
        old.unlink(missing_ok=True)
    return copy


def _last_words(stderr: str) -> str:
    """ffmpeg's last complaint, lower case, without the file name it starts with."""
    lines = [line.strip() for line in stderr.strip().splitlines() if line.strip()]
    if not lines:
        return ""
    said = lines[-1].split(": ")[-1]
    return said[:1].lower() + said[1:]


def _finalize_in_pool_workers(cleanup) -> None:
    """``cleanup`` at exit, in a multiprocessing worker too (those leave by ``os._exit``, which
    skips atexit; their exit runs multiprocessing's finalizers)."""
    try:
        from multiprocessing import util

        util.Finalize(None, cleanup, exitpriority=0)
    except Exception:  # the TemporaryDirectory's own atexit finalizer still runs
        pass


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
    mono = data[:, 0] if data.shape[1] == 1 else data.mean(axis=1)  # a column: no copy
    dc = dc_offset(mono[: int(DC_WINDOW_S * source_rate)])
    if dc:
        mono = mono - dc
    samples = mono if int(source_rate) == int(rate) else resample(mono, source_rate, rate)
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
