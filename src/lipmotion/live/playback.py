"""``play``: a file played on an output device, the face animated on the device's clock.

Three threads and the device's callback:

* the reader reads the file block by block, queues the samples for the device
  (at most ``lead_seconds`` ahead of what has been played, so memory is bounded
  for any length) and runs the same samples through the analysis and the
  mapping; the control frames wait in a queue until they are heard;
* PortAudio's callback copies queued samples to the device and anchors the
  :class:`~lipmotion.live.clock.DeviceClock`: the stream position of its first
  sample and PortAudio's ``outputBufferDacTime`` for it;
* a presenter thread releases each frame to the sinks (OSC, WebSocket) when
  the clock says its sound is being heard;
* the display (the caller's thread, :meth:`FilePlayer.frame_now`) shows the
  frame of the sound heard at this instant, interpolated between frames.

So what is shown and sent follows the samples the device has actually played,
not the wall clock: a device that starts late, underruns or runs a little
fast or slow moves the animation with it, and nothing accumulates over a long
file. The mapping runs ahead of the sound, so ``play`` uses the offline
mapping by default (the mouth anticipates the sound, as real mouths do).
"""

from __future__ import annotations

import os
import threading
import time
from collections import deque
from collections.abc import Iterable

import numpy as np
import soundfile as sf

from ..audio import StreamingResampler
from ..audio import info as audio_info
from ..controls import ControlTrack, ControlVector
from ..errors import LipmotionError
from ..export.arkit import ARKIT_NAMES
from ..features import analyze_file
from ..mapping import speech_frames
from .clock import DeviceClock
from .loop import FrameHub, LiveFrame, LivePipeline, RunningStats, frames_from_track, rest_frame
from .sources import StreamStats, output_device, sounddevice, supported_rate


class _SampleQueue:
    """Bounded FIFO of playback samples [n, channels]; the writer waits while it is full."""

    def __init__(self, capacity: int, channels: int):
        self.capacity = int(capacity)
        self.channels = int(channels)
        self._chunks: deque[np.ndarray] = deque()
        self._head = 0  # samples already taken from the first chunk
        self.size = 0
        self.eof = False
        self._cv = threading.Condition()

    def put(self, x: np.ndarray, stop: threading.Event) -> None:
        with self._cv:
            while self.size >= self.capacity and not stop.is_set():
                self._cv.wait(0.1)
            if stop.is_set():
                return
            self._chunks.append(x)
            self.size += x.shape[0]

    def finish(self) -> None:
        with self._cv:
            self.eof = True

    def take_into(self, out: np.ndarray) -> int:
        """Fill ``out`` [n, channels] from the queue (no waiting); returns samples copied."""
        n, filled = out.shape[0], 0
        with self._cv:
            while filled < n and self._chunks:
                c = self._chunks[0]
                k = min(n - filled, c.shape[0] - self._head)
                out[filled:filled + k] = c[self._head:self._head + k]
                filled += k
                self._head += k
                if self._head >= c.shape[0]:
                    self._chunks.popleft()
                    self._head = 0
            self.size -= filled
            self._cv.notify_all()
        return filled


def _speech_frames(path) -> tuple[int, int]:
    """:func:`lipmotion.mapping.speech_frames` of a whole file (analysed once, block by block)."""
    return speech_frames(analyze_file(path, voicing=False))  # it reads level and LPC only


class FilePlayer:
    """Play an audio file and animate the face in sync with what the device plays.

    Parameters
    ----------
    path : path-like
        Any file :func:`lipmotion.audio.load` reads.
    face : lipmotion.face.rig.Face
    profile : Profile or None
    mode : {"offline", "causal"}
        Mapping mode (default offline: the file is known ahead of the sound, and a breath
        before its first word leaves the mouth at rest, as in the offline mapping of the file).
    device : int, str or None
        Output device (see :func:`~lipmotion.live.sources.output_device`).
    sinks : iterable
        OSC / WebSocket senders, fed when each frame is heard.
    latency : float
        Output buffering asked of PortAudio, seconds (the sync does not depend
        on it; larger is safer against underruns).
    lead_seconds : float
        How far the reader may run ahead of the sound.
    block_seconds : float
        Reader block length, seconds.
    display_lead : float
        Seconds to look ahead when choosing the frame to draw (a display's own
        latency; 0 for none).
    model : FrameModel or None
        The mapping's frame model (:func:`lipmotion.mapping.load_model`); None: the shipped
        one of ``mode``.
    track : ControlTrack, optional
        The file's control track, made beforehand (e.g. with a transcript:
        :func:`lipmotion.pipeline.speech_to_track`): it is played instead of mapping the
        sound as it is read.
    """

    def __init__(self, path: str | os.PathLike, face, profile=None, mode: str = "offline",
                 device: int | str | None = None, sinks: Iterable = (), latency: float = 0.2,
                 lead_seconds: float = 1.0, block_seconds: float = 0.02, display_lead: float = 0.0,
                 model=None, track: ControlTrack | None = None):
        # checks the file with the same one-line errors as load()
        self.file_rate, self.file_channels, self.n_samples = audio_info(path)
        self.path = path
        self.face = face
        self.device = output_device(device)
        self.channels = self.file_channels if self.file_channels <= self.device.max_output_channels else 1
        self.rate = supported_rate(self.device, "output", self.channels, rates=(self.file_rate,))
        if self.rate != self.file_rate:
            self.channels = 1  # resampled playback is mono
        self._resampler = (StreamingResampler(self.file_rate, self.rate)
                           if self.rate != self.file_rate else None)
        self.duration = self.n_samples / self.file_rate
        self.clock = DeviceClock(self.rate)
        # offline, the file is known ahead: a breath before its first word and the room after
        # its last leave the mouth at rest, as in the offline mapping of the whole file
        start, end = _speech_frames(path) if mode == "offline" and track is None else (0, None)
        self.pipeline = LivePipeline(face, profile, mode, input_rate=self.file_rate, low_latency=False,
                                     speech_start_frame=start, speech_end_frame=end, model=model)
        self._given: list[LiveFrame] = []  # a track made beforehand: all its frames, at once
        self.track = track
        if track is not None:
            self.pipeline.arkit_names, self._given = frames_from_track(face, track)
        self.hub = FrameHub(sinks)
        self.stats = StreamStats()
        self.sync_ms = RunningStats()  # how late each frame reached the sinks, vs its sound
        self.latency = float(latency)
        self.block_seconds = float(block_seconds)
        self.display_lead = float(display_lead)
        self._queue = _SampleQueue(int(lead_seconds * self.rate), self.channels)
        self._frames: deque[LiveFrame] = deque()
        self._frames_lock = threading.Lock()
        self._current: LiveFrame = rest_frame(face)
        self._played = 0
        self._stream = None
        self._stop = threading.Event()
        self._reader_done = threading.Event()
        self.error: BaseException | None = None
        self.frames_published = 0
        self._threads: list[threading.Thread] = []

    # ------------------------------------------------------------------ reader

    def _read(self) -> None:
        try:
            block = max(256, int(self.block_seconds * self.file_rate))
            self._add_frames(self._given)
            mapping = self.track is None
            with sf.SoundFile(str(self.path)) as f:
                for data in f.blocks(blocksize=block, dtype="float32", always_2d=True):
                    if self._stop.is_set():
                        return
                    if not np.all(np.isfinite(data)):
                        raise LipmotionError(
                            f"{self.path}: the audio contains NaN or infinite samples; re-export it as PCM")
                    mono = data.mean(axis=1)
                    if mapping:
                        self._add_frames(self.pipeline.push(mono))
                    self._queue_play(data, mono)
                if mapping:
                    self._add_frames(self.pipeline.flush())
                if self._resampler is not None:
                    tail = self._resampler.flush().astype(np.float32)
                    if tail.size:
                        self._queue.put(tail[:, None], self._stop)
        except BaseException as exc:
            self.error = exc
            self._stop.set()
        finally:
            self._queue.finish()
            self._reader_done.set()

    def _queue_play(self, data: np.ndarray, mono: np.ndarray) -> None:
        if self._resampler is not None:
            out = self._resampler.push(mono).astype(np.float32)[:, None]
        elif self.channels == data.shape[1]:
            out = np.ascontiguousarray(data)
        else:
            out = mono[:, None]
        if out.shape[0]:
            self._queue.put(out, self._stop)

    def _add_frames(self, frames: list[LiveFrame]) -> None:
        if frames:
            with self._frames_lock:
                self._frames.extend(frames)

    # ------------------------------------------------------------------ device

    def _callback(self, outdata, frames, time_info, status) -> None:
        now = time.perf_counter()
        if status.output_underflow:
            self.stats.underflows += 1
        if not status.priming_output:
            # the first sample of this buffer is stream position self._played
            self.clock.anchor_from_callback(self._played, time_info, now,
                                            fallback_latency=self.latency)
        n = self._queue.take_into(outdata)
        if n < frames:
            outdata[n:] = 0
            if self._queue.eof:
                n = frames  # past the end: the silence after the file counts as played
            else:
                self.stats.underflows += 1  # the reader fell behind: silence, not a crash
        self._played += n
        self.stats.blocks += 1
        self.stats.samples += n

    # ------------------------------------------------------------------ frames

    def _advance(self, t: float) -> list[LiveFrame]:
        """Pop the frames heard by stream time ``t`` (s); the newest becomes current."""
        out = []
        with self._frames_lock:
            while self._frames and self._frames[0].time <= t:
                out.append(self._frames.popleft())
            if out:
                self._current = out[-1]
        return out

    def _present(self) -> None:

        while not self._stop.is_set():
            wait = 0.005
            if self.clock.started:
                now = time.perf_counter()
                names = self.pipeline.arkit_names or ARKIT_NAMES
                for f in self._advance(self.clock.seconds(now)):
                    # how late the frame leaves, relative to the moment its sound is heard
                    self.sync_ms.add(1e3 * (now - self.clock.time_of(f.time * self.rate)))
                    self.hub.publish(f, names)
                    self.frames_published += 1
                with self._frames_lock:
                    nxt = self._frames[0].time if self._frames else None
                if nxt is not None:  # sleep until the next frame is due
                    wait = self.clock.time_of(nxt * self.rate) - time.perf_counter()
            time.sleep(min(max(wait, 0.0002), 0.005))

    def frame_now(self) -> ControlVector:
        """The controls of the sound being heard now (interpolated between frames)."""
        if not self.clock.started:
            return self._current.controls
        t = self.clock.display_position() / self.rate + self.display_lead
        self._advance(t)  # frames passed here reach the sinks through the presenter
        with self._frames_lock:
            cur = self._current
            nxt = self._frames[0] if self._frames else None
        if nxt is None or nxt.time <= cur.time or t <= cur.time:
            return cur.controls
        a = min(1.0, (t - cur.time) / (nxt.time - cur.time))
        return ControlVector((1 - a) * cur.contractions + a * nxt.contractions,
                             (1 - a) * cur.jaw_angle + a * nxt.jaw_angle)

    @property
    def current(self) -> LiveFrame:
        """The newest frame whose sound has been heard."""
        return self._current

    # ------------------------------------------------------------------ lifetime

    def start(self, prebuffer_seconds: float = 0.3) -> FilePlayer:
        sd = sounddevice()
        reader = threading.Thread(target=self._read, name="lipmotion-reader", daemon=True)
        reader.start()
        self._threads.append(reader)
        need = min(int(prebuffer_seconds * self.rate), self._queue.capacity)
        t0 = time.perf_counter()
        while (self._queue.size < need and not self._reader_done.is_set()
               and time.perf_counter() - t0 < 10.0):
            time.sleep(0.005)
        if self.error is not None:
            self.stop()
        try:
            self._stream = sd.OutputStream(
                device=self.device.index, samplerate=self.rate, channels=self.channels,
                dtype="float32", latency=self.latency, callback=self._callback)
            self._stream.start()
        except (sd.PortAudioError, ValueError) as exc:
            self._stream = None
            self.stop()
            raise LipmotionError(
                f"could not open audio output {self.device.index} {self.device.name!r} at "
                f"{self.rate} Hz ({exc}); pick another device", parameter="device"
            ) from None
        presenter = threading.Thread(target=self._present, name="lipmotion-present", daemon=True)
        presenter.start()
        self._threads.append(presenter)
        return self

    @property
    def position(self) -> float:
        """Seconds of the file heard so far (negative before the sound starts)."""
        return self.clock.seconds() if self.clock.started else float("-inf")

    @property
    def finished(self) -> bool:
        """True once the whole file has been heard (or playback stopped)."""
        if self._stop.is_set():
            return True
        return (self._reader_done.is_set() and self._queue.size == 0
                and self.clock.started and self.clock.seconds() >= self.duration + 0.02)

    def wait(self, timeout: float | None = None) -> bool:
        """Block until the file has been heard; False on timeout."""
        end = None if timeout is None else time.perf_counter() + timeout
        while not self.finished:
            if end is not None and time.perf_counter() >= end:
                return False
            time.sleep(0.01)
        return True

    def stop(self) -> None:
        """Stop playback and the threads; re-raises an error of the reader."""
        self._stop.set()
        if self._stream is not None:
            try:
                self._stream.stop()
                self._stream.close()
            except Exception:
                pass
            self._stream = None
        for t in self._threads:
            if t.is_alive():
                t.join(5.0)
        self.hub.close()
        if self.error is not None:
            err, self.error = self.error, None
            raise err

    def __enter__(self) -> FilePlayer:
        return self.start()

    def __exit__(self, *exc) -> None:
        self.stop()


__all__ = ["FilePlayer"]
