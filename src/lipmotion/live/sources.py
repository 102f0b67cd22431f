"""Audio in, block by block: the microphone (PortAudio through sounddevice) or a file.

Every source yields :class:`AudioBlock` objects, mono float32 at the source's
rate, each stamped with the index of its first sample in the stream and the
time (``time.perf_counter`` seconds) that sample was captured. The microphone
runs PortAudio's callback on its own thread and hands blocks over through a
bounded queue: if the reader falls behind, the oldest blocks are dropped and
counted, never stored without bound and never fatal. Overflows and underflows
PortAudio reports are counted the same way (:class:`StreamStats`).

Device selection (:func:`input_device`): ``None`` is PortAudio's default input,
an integer is a device index (as ``lipmotion devices`` lists them), text picks
the device whose name contains it (case-insensitive; an exact name wins).

Sample rate: the analysis runs at 11,025 Hz. The microphone is opened at the
first rate the device accepts among 11,025, 22,050 and 44,100 Hz (the plug /
PulseAudio devices accept any rate), else at its default rate; the live path
resamples with a 2-ms filter (:mod:`lipmotion.live.resample`).
"""

from __future__ import annotations

import os
import threading
import time
from collections import deque
from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np

from ..audio import ANALYSIS_RATE, iter_blocks
from ..errors import LipmotionError

#: Default audio block, seconds (44 samples at 11,025 Hz).
DEFAULT_BLOCK_SECONDS: float = 0.004

#: Rates tried, in order, before the device's default rate, Hz.
PREFERRED_RATES: tuple[int, ...] = (ANALYSIS_RATE, 2 * ANALYSIS_RATE, 4 * ANALYSIS_RATE)

#: Debian packages PortAudio and the virtual PulseAudio microphone need.
APT_PACKAGES = "libportaudio2 pulseaudio pulseaudio-utils libasound2-plugins"


def sounddevice():
    """Import :mod:`sounddevice`, with a one-line fix when it or PortAudio is missing."""
    try:
        import sounddevice as sd
    except ImportError:
        raise LipmotionError(
            "live audio needs the sounddevice package; run: pip install 'lipmotion[live]'"
        ) from None
    except OSError as exc:  # PortAudio library not found
        raise LipmotionError(
            f"PortAudio could not be loaded ({exc}); install it: apt-get install {APT_PACKAGES}"
        ) from None
    return sd


# --------------------------------------------------------------------------- devices


@dataclass(frozen=True)
class DeviceInfo:
    """One PortAudio device.

    Attributes
    ----------
    index : int
        PortAudio device index (what ``--device`` takes).
    name : str
    host_api : str
        E.g. ``ALSA``, ``JACK Audio Connection Kit``.
    max_input_channels, max_output_channels : int
    default_samplerate : float
        Hz.
    default_input, default_output : bool
        Whether this is the default input / output device.
    """

    index: int
    name: str
    host_api: str
    max_input_channels: int
    max_output_channels: int
    default_samplerate: float
    default_input: bool
    default_output: bool

    def describe(self) -> str:
        """One line: ``  3 pulse (ALSA) in 32, out 32, 44100 Hz  [default input]``."""
        marks = [m for m, on in (("default input", self.default_input),
                                 ("default output", self.default_output)) if on]
        tail = f"  [{', '.join(marks)}]" if marks else ""
        return (f"{self.index:3d} {self.name} ({self.host_api}) in {self.max_input_channels}, "
                f"out {self.max_output_channels}, {self.default_samplerate:g} Hz{tail}")


def list_devices() -> list[DeviceInfo]:
    """Every audio device PortAudio sees (an empty list when there are none)."""
    sd = sounddevice()
    try:
        devices = sd.query_devices()
        apis = sd.query_hostapis()
        default_in, default_out = sd.default.device
    except sd.PortAudioError as exc:
        raise LipmotionError(f"PortAudio could not list the audio devices ({exc})") from None
    # the default device (-1 when none) comes from the host API when sd.default is unset
    if default_in is None or default_in < 0:
        default_in = next((a["default_input_device"] for a in apis if a["default_input_device"] >= 0), -1)
    if default_out is None or default_out < 0:
        default_out = next((a["default_output_device"] for a in apis if a["default_output_device"] >= 0), -1)
    out = []
    for d in devices:
        out.append(DeviceInfo(
            index=int(d["index"]), name=str(d["name"]), host_api=str(apis[d["hostapi"]]["name"]),
            max_input_channels=int(d["max_input_channels"]),
            max_output_channels=int(d["max_output_channels"]),
            default_samplerate=float(d["default_samplerate"]),
            default_input=int(d["index"]) == int(default_in),
            default_output=int(d["index"]) == int(default_out),
        ))
    return out


def _pick(device: int | str | None, kind: str) -> DeviceInfo:
    channels = "max_input_channels" if kind == "input" else "max_output_channels"
    devices = [d for d in list_devices() if getattr(d, channels) > 0]
    if not devices:
        hint = ("connect a microphone, or start a virtual one (PulseAudio null sink, see "
                "the README)") if kind == "input" else "connect speakers or start PulseAudio"
        raise LipmotionError(f"no audio {kind} device found; {hint}")
    if device is None or device == "":
        default = [d for d in devices if (d.default_input if kind == "input" else d.default_output)]
        return default[0] if default else devices[0]
    if isinstance(device, int) or (isinstance(device, str) and device.strip().lstrip("-").isdigit()):
        index = int(device)
        for d in devices:
            if d.index == index:
                return d
        raise LipmotionError(
            f"audio device {index} is not an {kind} device; run 'lipmotion devices' to list them")
    text = str(device).strip().lower()
    exact = [d for d in devices if d.name.lower() == text]
    if exact:
        return exact[0]
    matches = [d for d in devices if text in d.name.lower()]
    if len(matches) == 1:
        return matches[0]
    if not matches:
        raise LipmotionError(
            f"no audio {kind} device named {device!r}; run 'lipmotion devices' to list them")
    names = ", ".join(f"{d.index} {d.name}" for d in matches[:6])
    raise LipmotionError(f"audio device {device!r} is ambiguous ({names}); give its number")


def input_device(device: int | str | None = None) -> DeviceInfo:
    """The input device for ``--device`` (None: the default input); a clear error if none."""
    return _pick(device, "input")


def output_device(device: int | str | None = None) -> DeviceInfo:
    """The output device for ``--device`` (None: the default output); a clear error if none."""
    return _pick(device, "output")


def supported_rate(device: DeviceInfo, kind: str = "input", channels: int = 1,
                   rates: tuple[int, ...] = PREFERRED_RATES) -> int:
    """The first rate of ``rates`` the device accepts, else its default rate, Hz."""
    sd = sounddevice()
    check = sd.check_input_settings if kind == "input" else sd.check_output_settings
    for rate in rates:
        try:
            check(device=device.index, channels=channels, samplerate=rate, dtype="float32")
            return int(rate)
        except Exception:  # PortAudioError or ValueError: not supported
            continue
    return int(round(device.default_samplerate))


# --------------------------------------------------------------------------- blocks


@dataclass(frozen=True)
class AudioBlock:
    """A block of mono samples from a source.

    Attributes
    ----------
    samples : ndarray (n,), float32
        At the source's rate, full scale 1.
    start : int
        Stream index of the first sample.
    capture_time : float
        When the first sample was captured, ``time.perf_counter()`` seconds
        (from PortAudio's ADC time for a microphone).
    received : float
        When the block reached lipmotion (the device callback), perf seconds;
        nan when unknown. How long it then waits is what the live loop bounds.
    """

    samples: np.ndarray
    start: int
    capture_time: float
    received: float = float("nan")


@dataclass
class StreamStats:
    """Counters of a live stream (updated by the audio thread, read by anyone).

    Attributes
    ----------
    blocks, samples : int
        Delivered so far.
    overflows : int
        Input overflows PortAudio reported (samples lost in the device).
    underflows : int
        Output underflows PortAudio reported, or playback blocks that found no
        data ready (silence played).
    dropped_blocks : int
        Blocks thrown away because the reader fell behind (bounded queue full).
    """

    blocks: int = 0
    samples: int = 0
    overflows: int = 0
    underflows: int = 0
    dropped_blocks: int = 0

    def summary(self) -> str:
        return (f"{self.overflows} overflows, {self.underflows} underflows, "
                f"{self.dropped_blocks} dropped blocks")


class _BlockQueue:
    """A bounded single-producer queue that drops the oldest block when full."""

    def __init__(self, max_blocks: int):
        self._q: deque[AudioBlock] = deque()
        self._max = max(1, int(max_blocks))
        self._cv = threading.Condition()
        self.closed = False

    def put(self, block: AudioBlock) -> bool:
        """Add a block; returns False if an old one had to be dropped."""
        with self._cv:
            dropped = len(self._q) >= self._max
            if dropped:
                self._q.popleft()
            self._q.append(block)
            self._cv.notify()
        return not dropped

    def close(self) -> None:
        with self._cv:
            self.closed = True
            self._cv.notify_all()

    def get(self, timeout: float | None) -> AudioBlock | None:
        with self._cv:
            if not self._q and not self.closed:
                self._cv.wait(timeout)
            return self._q.popleft() if self._q else None

    def __len__(self) -> int:
        return len(self._q)


class MicrophoneSource:
    """Live input from an audio device.

    Parameters
    ----------
    device : int, str or None
        See :func:`input_device`.
    rate : int, optional
        Sample rate to open the device at, Hz (default: see the module notes).
    block_seconds : float
        Samples per PortAudio callback, seconds (default 4 ms).
    queue_seconds : float
        How much audio may wait for the reader before the oldest is dropped.
    latency : "low", "high" or float
        PortAudio's suggested input latency.

    Use as a context manager (or :meth:`start` / :meth:`stop`); :meth:`read`
    returns the next block, or None after ``timeout`` seconds without one.
    """

    #: A real-time device: the live loop drops its stale audio and watches it for stalls.
    live_input = True

    def __init__(self, device: int | str | None = None, rate: int | None = None,
                 block_seconds: float = DEFAULT_BLOCK_SECONDS, queue_seconds: float = 2.0,
                 latency: str | float = "low"):
        self.device = input_device(device)
        self.rate = int(rate) if rate else supported_rate(self.device, "input")
        if not block_seconds > 0:
            raise LipmotionError(f"audio block must be positive, got {block_seconds} s")
        self.block_size = max(16, int(round(block_seconds * self.rate)))
        self.stats = StreamStats()
        self._queue = _BlockQueue(int(np.ceil(queue_seconds * self.rate / self.block_size)))
        self._latency = latency
        self._stream = None
        self._n = 0

    @property
    def block_seconds(self) -> float:
        return self.block_size / self.rate

    @property
    def device_latency_seconds(self) -> float:
        """PortAudio's input latency of the open stream, seconds (0 before start)."""
        return float(self._stream.latency) if self._stream is not None else 0.0

    def _callback(self, indata, frames, t, status) -> None:
        now = time.perf_counter()
        if status.input_overflow:
            self.stats.overflows += 1
        if status.input_underflow:
            self.stats.underflows += 1
        adc = float(getattr(t, "inputBufferAdcTime", 0.0) or 0.0)
        cur = float(getattr(t, "currentTime", 0.0) or 0.0)
        if adc > 0 and cur > 0 and 0 <= cur - adc < 1.0:
            capture = now - (cur - adc)
        else:
            capture = now - frames / self.rate
        block = AudioBlock(indata[:, 0].astype(np.float32, copy=True), self._n, capture, now)
        self._n += frames
        self.stats.blocks += 1
        self.stats.samples += frames
        if not self._queue.put(block):
            self.stats.dropped_blocks += 1

    def start(self) -> MicrophoneSource:
        sd = sounddevice()
        try:
            self._stream = sd.InputStream(
                device=self.device.index, samplerate=self.rate, channels=1, dtype="float32",
                blocksize=self.block_size, latency=self._latency, callback=self._callback)
            self._stream.start()
        except (sd.PortAudioError, ValueError) as exc:
            self._stream = None
            raise LipmotionError(
                f"could not open audio input {self.device.index} {self.device.name!r} at "
                f"{self.rate} Hz ({exc}); pick another device", parameter="device"
            ) from None
        return self

    def read(self, timeout: float | None = 0.5) -> AudioBlock | None:
        return self._queue.get(timeout)

    def stop(self) -> None:
        if self._stream is not None:
            try:
                self._stream.stop()
                self._stream.close()
            finally:
                self._stream = None
        self._queue.close()

    @property
    def running(self) -> bool:
        return self._stream is not None and bool(self._stream.active)

    @property
    def failed(self) -> bool:
        """True if PortAudio stopped the stream by itself (e.g. the device was unplugged)."""
        stream = self._stream
        return stream is not None and not stream.active and not stream.stopped

    @property
    def finished(self) -> bool:
        """True once stopped and every captured block has been read."""
        return self._queue.closed and len(self._queue) == 0

    def __enter__(self) -> MicrophoneSource:
        return self.start()

    def __exit__(self, *exc) -> None:
        self.stop()


class FileSource:
    """A file read as if it were a microphone (file-as-stream).

    Parameters
    ----------
    path : path-like
        Any file :func:`lipmotion.audio.load` reads; delivered mono at 11,025 Hz.
    block_seconds : float
        Block length, seconds.
    realtime : bool
        Pace the blocks by the wall clock (a block is released when its last
        sample would have been captured); False delivers them at once.

    :meth:`read` returns None at the end of the file.
    """

    def __init__(self, path: str | os.PathLike, block_seconds: float = DEFAULT_BLOCK_SECONDS,
                 realtime: bool = True):
        self.path = path
        self.rate = ANALYSIS_RATE
        self.block_size = max(1, int(round(block_seconds * self.rate)))
        self.realtime = bool(realtime)
        self.stats = StreamStats()
        self._blocks: Iterator[np.ndarray] | None = None
        self._pending = np.zeros(0, np.float32)
        self._n = 0
        self._t0 = 0.0
        self._eof = False

    @property
    def block_seconds(self) -> float:
        return self.block_size / self.rate

    @property
    def device_latency_seconds(self) -> float:
        return 0.0

    def start(self) -> FileSource:
        self._blocks = iter_blocks(self.path, self.rate, block_seconds=1.0)
        self._t0 = time.perf_counter()
        return self

    def read(self, timeout: float | None = None) -> AudioBlock | None:
        if self._blocks is None:
            self.start()
        while self._pending.size < self.block_size and not self._eof:
            nxt = next(self._blocks, None)
            if nxt is None:
                self._eof = True
            else:
                self._pending = np.concatenate([self._pending, nxt.astype(np.float32)])
        if self._pending.size == 0:
            return None
        x, self._pending = self._pending[: self.block_size], self._pending[self.block_size:]
        capture = self._t0 + self._n / self.rate
        if self.realtime:
            wait = capture + x.size / self.rate - time.perf_counter()
            if wait > 0:
                time.sleep(wait)
        block = AudioBlock(x, self._n, capture)
        self._n += x.size
        self.stats.blocks += 1
        self.stats.samples += x.size
        return block

    @property
    def finished(self) -> bool:
        """True at the end of the file."""
        return self._eof and self._pending.size == 0

    def stop(self) -> None:
        self._blocks = None

    def __enter__(self) -> FileSource:
        return self.start()

    def __exit__(self, *exc) -> None:
        self.stop()


__all__ = [
    "APT_PACKAGES",
    "AudioBlock",
    "DEFAULT_BLOCK_SECONDS",
    "DeviceInfo",
    "FileSource",
    "MicrophoneSource",
    "StreamStats",
    "input_device",
    "list_devices",
    "output_device",
    "supported_rate",
]
