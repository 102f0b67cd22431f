"""The live loop: audio blocks -> streaming analysis -> causal mapping -> mouth -> sinks.

Two halves, on separate threads, so the audio path never waits for drawing:

* the audio path (:class:`LivePipeline`, run by :class:`LiveLoop` on its own
  thread): each block goes through the resampler (if the device is not at
  11,025 Hz), :class:`~lipmotion.features.StreamingAnalyzer` and the causal
  :class:`~lipmotion.mapping.Mapper`; every control frame that becomes final
  gets its mouth measures (from the rig's landmark vertices only, not the
  whole mesh) and ARKit weights and is published as a :class:`LiveFrame`;
* the consumers: a :class:`FrameHub` thread hands frames to the sinks (VMC over
  OSC, WebSocket) through a bounded queue, and the window (its own loop, see
  :mod:`lipmotion.live.window`) deforms the full mesh for the latest frame when
  it draws.

Latency
-------
``algorithmic_latency`` = resampler delay + half the analysis window + the
mapper's look-ahead + one hop of waiting + one audio block: 45.6 ms at
11,025 Hz with 4 ms blocks (``Mapper.latency_seconds`` gives the middle three).
Each frame also carries its measured latency: from the capture of the sample
at the frame's centre (PortAudio's ADC time) to the frame's publication.
"""

from __future__ import annotations

import json
import threading
import time
from collections import deque
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field

import numpy as np

from ..audio import ANALYSIS_RATE, StreamingResampler
from ..controls import MUSCLE_NAMES, ControlTrack, ControlVector
from ..errors import LipmotionError
from ..export.arkit import ARKIT_NAMES, arkit_weights
from ..features import StreamingAnalyzer
from ..mapping.mapper import DEFAULT_GATE, Mapper
from .resample import LowLatencyResampler

# --------------------------------------------------------------------------- frames


@dataclass(frozen=True, eq=False)
class LiveFrame:
    """One frame of the live animation, as every sink receives it.

    Attributes
    ----------
    time : float
        Stream time of the audio the frame belongs to (the analysis frame's
        centre), seconds from the start of the stream.
    contractions : ndarray (11,)
        Muscle contractions in :data:`~lipmotion.controls.MUSCLE_NAMES` order.
    jaw_angle : float
        Degrees.
    lip_gap, mouth_width, lip_protrusion : float
        Mouth measures in mesh units (see :class:`~lipmotion.face.measures.MouthTrack`).
    lip_gap_norm, mouth_width_norm, lip_protrusion_norm : float
        The same, normalised by the face size (width: relative to rest).
    arkit : ndarray (52,)
        ARKit blendshape weights in :data:`~lipmotion.export.arkit.ARKIT_NAMES` order.
    latency : float
        Seconds from the capture of the sample at ``time`` to publication
        (nan when the source gives no capture time).
    """

    time: float
    contractions: np.ndarray
    jaw_angle: float
    lip_gap: float
    mouth_width: float
    lip_protrusion: float
    lip_gap_norm: float
    mouth_width_norm: float
    lip_protrusion_norm: float
    arkit: np.ndarray
    latency: float = float("nan")

    @property
    def controls(self) -> ControlVector:
        return ControlVector(self.contractions, self.jaw_angle)

    def to_dict(self, arkit_names: Iterable[str]) -> dict:
        """Plain JSON-ready dict: time, contractions by name, jaw angle, mouth, ARKit."""
        return {
            "time": round(self.time, 6),
            "contractions": {n: round(float(c), 6)
                             for n, c in zip(MUSCLE_NAMES, self.contractions, strict=True)},
            "jaw_angle": round(float(self.jaw_angle), 6),
            "mouth": {
                "lip_gap": round(self.lip_gap, 6),
                "mouth_width": round(self.mouth_width, 6),
                "lip_protrusion": round(self.lip_protrusion, 6),
                "lip_gap_norm": round(self.lip_gap_norm, 6),
                "mouth_width_norm": round(self.mouth_width_norm, 6),
                "lip_protrusion_norm": round(self.lip_protrusion_norm, 6),
            },
            "arkit": {n: round(float(w), 6) for n, w in zip(arkit_names, self.arkit, strict=True)},
            "latency": None if not np.isfinite(self.latency) else round(self.latency, 6),
        }

    def to_json(self, arkit_names: Iterable[str]) -> str:
        return json.dumps(self.to_dict(arkit_names), separators=(",", ":"))


def frames_from_track(face, track: ControlTrack, latencies: np.ndarray | None = None
                      ) -> tuple[tuple[str, ...], list[LiveFrame]]:
    """Mouth measures and ARKit weights for the frames of a track -> LiveFrames.

    The mouth measures come from the rig's landmark vertices only
    (:meth:`~lipmotion.face.rig.Rig.mouth_track`), so this costs microseconds
    per frame whatever the mesh size.
    """

    if track.n_frames == 0:
        return (), []
    mouth = face.rig.mouth_track(track)
    names, weights = arkit_weights(track, mouth)
    lat = np.full(track.n_frames, np.nan) if latencies is None else latencies
    gap, width, prot = mouth.lip_gap_norm, mouth.mouth_width_norm, mouth.lip_protrusion_norm
    frames = [
        LiveFrame(float(track.times[i]), track.contractions[i].copy(), float(track.jaw_angle[i]),
                  float(mouth.lip_gap[i]), float(mouth.mouth_width[i]),
                  float(mouth.lip_protrusion[i]), float(gap[i]), float(width[i]), float(prot[i]),
                  weights[i].copy(), float(lat[i]))
        for i in range(track.n_frames)
    ]
    return tuple(names), frames


def rest_frame(face, time_s: float = 0.0) -> LiveFrame:
    """The frame of the face at rest (V = 0)."""
    track = ControlTrack.rest(np.array([float(time_s)]), float(time_s))
    return frames_from_track(face, track)[1][0]


# --------------------------------------------------------------------------- statistics


class RunningStats:
    """Count, mean, max and recent percentiles of a stream of numbers (bounded memory)."""

    def __init__(self, window: int = 4096):
        self.count = 0
        self.total = 0.0
        self.max = float("-inf")
        self._recent: deque[float] = deque(maxlen=window)

    def add(self, value: float) -> None:
        if not np.isfinite(value):
            return
        self.count += 1
        self.total += value
        self.max = max(self.max, value)
        self._recent.append(value)

    @property
    def mean(self) -> float:
        return self.total / self.count if self.count else float("nan")

    def percentile(self, q: float) -> float:
        """Percentile ``q`` (0-100) of the recent values (nan when empty)."""
        return float(np.percentile(np.fromiter(self._recent, float), q)) if self._recent else float("nan")

    def last(self) -> float:
        return self._recent[-1] if self._recent else float("nan")


# --------------------------------------------------------------------------- the audio path


class LivePipeline:
    """The audio path as a state machine: samples in, :class:`LiveFrame` objects out.

    Parameters
    ----------
    face : lipmotion.face.rig.Face
        The face (its rig gives the mouth measures).
    profile : Profile or None
        Speaker profile for the mapping.
    mode : {"causal", "offline"}
        Mapping mode (``causal`` for live input).
    input_rate : int
        Rate of the samples pushed, Hz (resampled to 11,025 Hz when different).
    low_latency : bool
        Resample with :class:`~lipmotion.live.resample.LowLatencyResampler` (2 ms
        delay at 48 kHz; for live input) instead of the exact
        :class:`~lipmotion.audio.StreamingResampler` (the offline analysis's
        samples; 27 ms delay at 48 kHz; for files).
    speech_start_frame : int
        Frames before this one leave the mouth at rest (a file known ahead: its
        :func:`~lipmotion.mapping.first_speech_frame`, as the offline mapping of a file takes it);
        0 for live input.
    speech_end_frame : int or None
        Frames from this one on leave the mouth at rest (a file known ahead: its
        :func:`~lipmotion.mapping.last_speech_frame`); None for live input.
    model : FrameModel or None
        The mapping's frame model (:func:`lipmotion.mapping.load_model`); None: the shipped
        one of ``mode``.
    gate : SpeechGate, optional
        The mapping's click and breath rules (:class:`lipmotion.mapping.mapper.SpeechGate`;
        None: its defaults).
    """

    def __init__(self, face, profile=None, mode: str = "causal", input_rate: int = ANALYSIS_RATE,
                 low_latency: bool = True, speech_start_frame: int = 0, model=None, gate=None,
                 speech_end_frame: int | None = None):

        self.face = face
        self.input_rate = int(input_rate)
        if self.input_rate == ANALYSIS_RATE:
            self.resampler = None
        elif low_latency:
            self.resampler = LowLatencyResampler(self.input_rate, ANALYSIS_RATE)
        else:
            self.resampler = StreamingResampler(self.input_rate, ANALYSIS_RATE)
        self.analyzer = StreamingAnalyzer(ANALYSIS_RATE)
        self.mapper = Mapper(profile, mode, model, speech_start_frame=speech_start_frame,
                             speech_end_frame=speech_end_frame, gate=gate or DEFAULT_GATE)
        self.arkit_names: tuple[str, ...] = ()
        self._anchor: tuple[int, float] | None = None  # (input sample index, capture perf time)
        self._skipped = 0  # input samples dropped (stale audio) before the current block

    def skip(self, n_samples: int) -> None:
        """Note ``n_samples`` of input dropped (not pushed), so measured latencies stay right."""
        self._skipped += int(n_samples)

    def latency_seconds(self, block_seconds: float = 0.0) -> float:
        """Algorithmic latency: resampler + window + look-ahead + hop wait + one block, s."""
        res = self.resampler.latency_samples / self.input_rate if self.resampler else 0.0
        a = self.analyzer
        return res + self.mapper.latency_seconds(a.frame_length, a.rate) + float(block_seconds)

    def _capture_time(self, t: np.ndarray) -> np.ndarray:
        if self._anchor is None:
            return np.full(np.shape(t), np.nan)
        start, cap = self._anchor
        return cap + (np.asarray(t) * self.input_rate + self._skipped - start) / self.input_rate

    def _frames(self, track: ControlTrack, now: float | None) -> list[LiveFrame]:
        if track.n_frames == 0:
            return []
        lat = None
        if now is not None:
            lat = now - self._capture_time(track.times)
        names, frames = frames_from_track(self.face, track, lat)
        if not self.arkit_names:
            self.arkit_names = names
        return frames

    def push(self, samples: np.ndarray, start: int | None = None,
             capture_time: float | None = None) -> list[LiveFrame]:
        """Feed a block (mono, at ``input_rate``); return the frames now final.

        ``start`` (stream index of the first sample) and ``capture_time``
        (perf seconds it was captured) give each frame its measured latency.
        """
        if capture_time is not None and start is not None:
            self._anchor = (int(start), float(capture_time))
        x = np.asarray(samples, dtype=np.float64)
        if self.resampler is not None:
            x = self.resampler.push(x)
        track = self.mapper.push(self.analyzer.push(x))
        return self._frames(track, time.perf_counter() if capture_time is not None else None)

    def flush(self) -> list[LiveFrame]:
        """End of the stream: the remaining frames."""
        x = self.resampler.flush() if self.resampler is not None else np.zeros(0)
        parts = [self.mapper.push(self.analyzer.push(x)), self.mapper.push(self.analyzer.flush()),
                 self.mapper.flush()]
        out: list[LiveFrame] = []
        for p in parts:
            out += self._frames(p, None)
        return out


#: A device's audio that has waited longer than this when the loop reads it is dropped: when
#: the process falls behind (a loaded machine) it catches up instead of queueing seconds.
MAX_LAG_SECONDS: float = 0.05
#: Seconds of nothing, or of digital silence, from a device before a warning.
STALL_SECONDS: float = 3.0
#: Peak below which a block is digital silence (-100 dBFS; a real microphone's noise is above).
SILENCE_PEAK: float = 1e-5


# --------------------------------------------------------------------------- fan-out


class FrameHub:
    """Hands frames to sinks on its own thread, through a bounded queue.

    A sink is any object with ``send(frame, arkit_names)``. A slow sink delays only this thread; when the queue is full
    the oldest frames are dropped (counted in ``dropped``), so the audio path
    never waits and memory stays bounded.
    """

    def __init__(self, sinks: Iterable, max_queue: int = 64):
        self.sinks = list(sinks)
        self._q: deque = deque()
        self._max = int(max_queue)
        self._cv = threading.Condition()
        self._stop = False
        self.dropped = 0
        self.sent = 0
        self.errors: dict[str, str] = {}
        self._thread = threading.Thread(target=self._run, name="lipmotion-sinks", daemon=True)
        if self.sinks:
            self._thread.start()

    def publish(self, frame: LiveFrame, arkit_names: tuple[str, ...]) -> None:
        if not self.sinks:
            return
        with self._cv:
            if len(self._q) >= self._max:
                self._q.popleft()
                self.dropped += 1
            self._q.append((frame, arkit_names))
            self._cv.notify()

    def _run(self) -> None:
        while True:
            with self._cv:
                while not self._q and not self._stop:
                    self._cv.wait(0.5)
                if not self._q and self._stop:
                    return
                frame, names = self._q.popleft()
            for sink in self.sinks:
                try:
                    sink.send(frame, names)
                except Exception as exc:  # a failing sink must not stop the others
                    self.errors[type(sink).__name__] = f"{type(exc).__name__}: {exc}"
            self.sent += 1

    def close(self, timeout: float = 2.0) -> None:
        """Send what is queued and stop the thread (the sinks stay open: their owner closes them)."""
        with self._cv:
            self._stop = True
            self._cv.notify_all()
        if self._thread.is_alive():
            self._thread.join(timeout)


# --------------------------------------------------------------------------- the live loop


@dataclass
class LoopStats:
    """What a live run measured.

    Attributes
    ----------
    blocks, frames : int
        Audio blocks processed, frames published.
    compute_ms : RunningStats
        Audio-path compute per block (resample + analysis + mapping + mouth + ARKit),
        wall-clock ms (includes time the thread was preempted or waited for the GIL).
    compute_cpu_ms : RunningStats
        The same in CPU time of the audio thread, ms (the work itself).
    latency_ms : RunningStats
        Measured capture-to-publication latency per frame, ms.
    algorithmic_latency_ms : float
    stale_blocks, stale_seconds : int, float
        Audio dropped because it had waited longer than the loop's ``max_lag``
        (the process fell behind): blocks and seconds of audio.
    warnings : list of str
        What went wrong with the input while it ran (nothing or only silence for seconds).
    """

    blocks: int = 0
    frames: int = 0
    compute_ms: RunningStats = field(default_factory=RunningStats)
    compute_cpu_ms: RunningStats = field(default_factory=RunningStats)
    latency_ms: RunningStats = field(default_factory=RunningStats)
    algorithmic_latency_ms: float = float("nan")
    stale_blocks: int = 0
    stale_seconds: float = 0.0
    warnings: list = field(default_factory=list)


class LiveLoop:
    """Runs a source through a :class:`LivePipeline` on a thread; frames go to sinks.

    Parameters
    ----------
    source : MicrophoneSource or FileSource
        Anything with ``rate``, ``block_seconds``, ``stats``, ``start()``,
        ``read(timeout)``, ``finished`` and ``stop()``.
    face : Face
    profile : Profile or None
    mode : {"causal", "offline"}
    sinks : iterable
        Objects with ``send(frame, arkit_names)``, fed by a :class:`FrameHub`.
    on_frame : callable, optional
        Called on the audio thread with each frame (keep it cheap).
    on_block : callable, optional
        Called on the audio thread with each :class:`~lipmotion.live.sources.AudioBlock`
        before it is processed (e.g. to record what was captured).
    model : FrameModel or None
        The mapping's frame model (:func:`lipmotion.mapping.load_model`); None: the shipped one
        of ``mode``.
    max_lag : float, optional
        Seconds a block may have waited when it is read; older audio is dropped
        and counted (:attr:`LoopStats.stale_blocks`). Default: :data:`MAX_LAG_SECONDS`
        for a device source (``live_input``), none for a file.
    on_warning : callable, optional
        Called with a line when a device delivers nothing, or only silence, for
        ``stall_seconds`` (also logged to the ``lipmotion.live`` logger).
    stall_seconds : float
        How long nothing or silence from a device is a stall (default :data:`STALL_SECONDS`).

    :attr:`latest` is the newest frame (for a window); :attr:`stats` the figures.
    """

    def __init__(self, source, face, profile=None, mode: str = "causal", sinks: Iterable = (),
                 on_frame: Callable[[LiveFrame], None] | None = None,
                 on_block: Callable | None = None, model=None, max_lag: float | None = None,
                 on_warning: Callable[[str], None] | None = None,
                 stall_seconds: float = STALL_SECONDS):
        self.source = source
        self.stall_seconds = float(stall_seconds)
        live = bool(getattr(source, "live_input", False))
        #: Audio older than this when read is dropped (a device source only): latency stays bounded.
        self.max_lag = max_lag if max_lag is not None else (MAX_LAG_SECONDS if live else None)
        self._watch = live  # warn when a device delivers nothing or only silence for seconds
        self._held = None  # a block read ahead by _gather, processed next
        self.on_warning = on_warning
        self.on_block = on_block
        self.face = face
        self.pipeline = LivePipeline(face, profile, mode, source.rate, model=model)
        self.hub = FrameHub(sinks)
        self.on_frame = on_frame
        self.stats = LoopStats()
        self.stats.algorithmic_latency_ms = 1e3 * self.pipeline.latency_seconds(source.block_seconds)
        self.latest: LiveFrame = rest_frame(face)
        self.error: BaseException | None = None
        self._stop = threading.Event()
        self._done = threading.Event()
        self._thread = threading.Thread(target=self._run, name="lipmotion-audio", daemon=True)

    @property
    def arkit_names(self) -> tuple[str, ...]:

        return self.pipeline.arkit_names or ARKIT_NAMES

    @property
    def algorithmic_latency_seconds(self) -> float:
        return self.stats.algorithmic_latency_ms / 1e3

    def start(self) -> LiveLoop:
        self.source.start()
        self._thread.start()
        return self

    def _publish(self, frames: list[LiveFrame]) -> None:
        names = self.arkit_names
        for f in frames:
            self.stats.frames += 1
            self.stats.latency_ms.add(1e3 * f.latency)
            self.latest = f
            self.hub.publish(f, names)
            if self.on_frame is not None:
                self.on_frame(f)

    def _warn(self, text: str) -> None:
        import logging

        self.stats.warnings.append(text)
        logging.getLogger("lipmotion.live").warning(text)
        if self.on_warning is not None:
            self.on_warning(text)

    def _fresh(self, block):
        """``block``, or the first queued one that has not waited over ``max_lag`` since it
        reached lipmotion (the newest if none): the stale ones are dropped and counted, so the
        loop catches up. (The device's own buffering, before its callback, cannot be caught up.)"""
        rate = float(self.source.rate)
        while True:
            received = getattr(block, "received", float("nan"))
            if not np.isfinite(received):
                received = block.capture_time + block.samples.size / rate
            if time.perf_counter() - received <= self.max_lag:
                return block
            newer = self.source.read(timeout=0)
            if newer is None:
                return block
            self.stats.stale_blocks += 1
            self.stats.stale_seconds += block.samples.size / rate
            self.pipeline.skip(block.samples.size)
            block = newer

    def _gather(self, block):
        """``block`` joined with the blocks queued behind it (up to ``max_lag`` of audio), so a
        loop that fell behind pays its per-block cost once: it catches up without dropping."""
        from .sources import AudioBlock

        parts, n = [block], block.samples.size
        limit = self.max_lag * float(self.source.rate)
        while n < limit:
            nxt = self.source.read(timeout=0)
            if nxt is None:
                break
            if nxt.start != parts[-1].start + parts[-1].samples.size:  # not contiguous: stop here
                self._held = nxt
                break
            parts.append(nxt)
            n += nxt.samples.size
        if len(parts) == 1:
            return block
        return AudioBlock(np.concatenate([b.samples for b in parts]), block.start,
                          block.capture_time, getattr(parts[-1], "received", float("nan")))

    def _watch_input(self, block) -> None:
        """Warn once per episode when nothing, or only digital silence, arrives for seconds."""
        now = time.perf_counter()
        if block is not None:
            self._last_block = now
            if block.samples.size and float(np.max(np.abs(block.samples))) > SILENCE_PEAK:
                self._last_sound, self._warned_silence = now, False
        if not self._warned_nothing and now - self._last_block > self.stall_seconds:
            self._warned_nothing = True
            self._warn(f"the audio input has delivered nothing for {self.stall_seconds:g} s although "
                       "its stream runs: the device (or virtual sink) has stalled; check it with "
                       "'lipmotion devices' or restart it")
        elif block is not None:
            self._warned_nothing = False
        if not self._warned_silence and now - self._last_sound > self.stall_seconds:
            self._warned_silence = True
            self._warn(f"the audio input has delivered only silence for {self.stall_seconds:g} s: "
                       "check that the right input device is chosen, that it is not muted, "
                       "and, with a virtual microphone, that something plays into its sink")

    def _run(self) -> None:
        start = time.perf_counter()
        self._last_block = self._last_sound = start
        self._warned_nothing = self._warned_silence = False
        try:
            while not self._stop.is_set():
                block, self._held = (self._held, None) if self._held is not None else (
                    self.source.read(timeout=0.2), None)
                if self._watch:
                    self._watch_input(block)
                if block is None:
                    if getattr(self.source, "finished", False):
                        self._publish(self.pipeline.flush())
                        break
                    if getattr(self.source, "failed", False):
                        raise LipmotionError(
                            "the audio input stopped (device unplugged or failed); "
                            "check it with 'lipmotion devices' and start again")
                    continue
                if self.max_lag is not None:
                    block = self._gather(self._fresh(block))
                if self.on_block is not None:
                    self.on_block(block)
                t0, c0 = time.perf_counter(), time.thread_time()
                frames = self.pipeline.push(block.samples, block.start, block.capture_time)
                self.stats.compute_ms.add(1e3 * (time.perf_counter() - t0))
                self.stats.compute_cpu_ms.add(1e3 * (time.thread_time() - c0))
                self.stats.blocks += 1
                self._publish(frames)
        except BaseException as exc:  # reported by wait()/stop() on the caller's thread
            self.error = exc
        finally:
            self._done.set()

    @property
    def done(self) -> bool:
        """Whether the loop has ended (end of a file source, stop, or an error)."""
        return self._done.is_set()

    def wait(self, timeout: float | None = None) -> bool:
        """Block until the loop ends (True) or ``timeout`` seconds pass (False)."""
        return self._done.wait(timeout)

    def stop(self) -> None:
        """Stop the source and the loop, flush the sinks; re-raises an error of the audio thread."""
        self._stop.set()
        try:
            self.source.stop()
        finally:
            if self._thread.is_alive():
                self._thread.join(5.0)
            self.hub.close()
        if self.error is not None:
            err, self.error = self.error, None
            raise err

    def __enter__(self) -> LiveLoop:
        return self.start()

    def __exit__(self, *exc) -> None:
        self.stop()


__all__ = [
    "FrameHub",
    "LiveFrame",
    "LiveLoop",
    "LivePipeline",
    "LoopStats",
    "RunningStats",
    "frames_from_track",
    "rest_frame",
]
