"""``lipmotion live`` and ``lipmotion play`` as library calls: set up, run, summarise.

:func:`run_live` drives the face from a microphone (or any source), :func:`run_play`
from a file being played; both optionally open the window and stream to OSC
(VMC) and WebSocket clients, run until the time is up, the file has been heard,
the window is closed or Ctrl-C, and return a summary of what they measured.
"""

from __future__ import annotations

import math
import os
import time
from collections.abc import Callable
from dataclasses import dataclass

from ..errors import LipmotionError
from ..face.rig import load_face
from ..mapping import as_model, as_profile
from .loop import STALL_SECONDS, LiveLoop
from .sources import DEFAULT_BLOCK_SECONDS, MicrophoneSource


def _fmt(x: float, digits: int = 1) -> str:
    return "n/a" if x is None or not math.isfinite(x) else f"{x:.{digits}f}"


@dataclass(frozen=True)
class LiveSummary:
    """What a live run measured (milliseconds unless named otherwise)."""

    device: str
    rate: int
    seconds: float
    blocks: int
    frames: int
    algorithmic_latency_ms: float
    latency_ms_mean: float
    latency_ms_p95: float
    latency_ms_max: float
    compute_ms_mean: float
    compute_ms_p99: float
    compute_ms_max: float
    compute_cpu_ms_mean: float
    compute_cpu_ms_p99: float
    overflows: int
    underflows: int
    dropped_blocks: int
    dropped_frames: int
    window_fps: float
    stale_blocks: int = 0
    stale_seconds: float = 0.0
    warnings: tuple[str, ...] = ()

    def describe(self) -> str:
        return (
            f"live from {self.device} at {self.rate} Hz: {self.seconds:.1f} s, {self.frames} frames; "
            f"latency {_fmt(self.algorithmic_latency_ms)} ms algorithmic, measured "
            f"{_fmt(self.latency_ms_mean)} ms mean / {_fmt(self.latency_ms_p95)} ms p95; "
            f"compute per block {_fmt(self.compute_ms_mean, 2)} ms mean / "
            f"{_fmt(self.compute_ms_p99, 2)} ms p99 / {_fmt(self.compute_ms_max, 2)} ms max wall, "
            f"{_fmt(self.compute_cpu_ms_mean, 2)} ms mean / {_fmt(self.compute_cpu_ms_p99, 2)} ms p99 CPU; "
            f"{self.overflows} overflows, {self.underflows} underflows, "
            f"{self.dropped_blocks} dropped blocks, {self.stale_blocks} stale blocks dropped "
            f"({self.stale_seconds * 1000:.0f} ms of audio, to keep up)"
            + (f"; window {self.window_fps:.1f} fps" if math.isfinite(self.window_fps) else "")
            + (f"; {len(self.warnings)} warning(s): {self.warnings[-1]}" if self.warnings else "")
        )


@dataclass(frozen=True)
class PlaySummary:
    """What a playback run measured."""

    path: str
    device: str
    rate: int
    duration: float
    heard_seconds: float
    frames: int
    underflows: int
    sync_ms_mean: float
    sync_ms_max: float
    window_fps: float

    def describe(self) -> str:
        return (
            f"played {self.path} on {self.device} at {self.rate} Hz: {self.heard_seconds:.1f} of "
            f"{self.duration:.1f} s, {self.frames} frames sent in sync with the device clock "
            f"({_fmt(self.sync_ms_mean)} ms mean, {_fmt(self.sync_ms_max)} ms max after their sound); "
            f"{self.underflows} underflows"
            + (f"; window {self.window_fps:.1f} fps" if math.isfinite(self.window_fps) else "")
        )


def make_sinks(osc: tuple[str, int] | None = None, ws: tuple[str, int] | None = None,
               report: Callable[[str], None] | None = None, ws_options: dict | None = None) -> list:
    """The OSC (VMC) sender and the WebSocket server for ``--osc`` / ``--ws``.

    ``ws_options``: the server's ``max_clients`` and ``origins`` (``--ws-max-clients``,
    ``--ws-origin``)."""
    sinks = []
    try:
        if osc is not None:
            from .osc import VmcSender

            sinks.append(VmcSender(*osc))
            if report:
                report(f"sending VMC blendshapes to {osc[0]}:{osc[1]} (OSC/UDP)")
        if ws is not None:
            from .websocket import FrameServer

            server = FrameServer(ws[1], host=ws[0], **(ws_options or {})).start()
            sinks.append(server)
            if report:
                report(f"serving frames on {server.url}")
    except BaseException:
        for s in sinks:
            s.close()
        raise
    return sinks


def _open_window(face, size, render_options, title, life: bool = True, seed: int = 0):
    from .window import LiveWindow

    return LiveWindow(face, size=size, title=title, render_options=render_options, life=life, seed=seed)


def run_live(device: int | str | None = None, face=None, profile=None, *, window: bool = True,
             osc: tuple[str, int] | None = None, ws: tuple[str, int] | None = None,
             duration: float | None = None, block_seconds: float = DEFAULT_BLOCK_SECONDS,
             size: tuple[int, int] = (640, 480), render_options=None,
             status: Callable[[str], None] | None = None, source=None, model=None,
             ws_options: dict | None = None, life: bool = True, seed: int = 0,
             stall_seconds: float = STALL_SECONDS) -> LiveSummary:
    """Animate the face from a live input until ``duration`` s, the window closes or Ctrl-C.

    Parameters
    ----------
    device : int, str or None
        Input device (see :func:`~lipmotion.live.sources.input_device`).
    face : Face, optional
        Default: the built-in head (:func:`lipmotion.face.rig.load_face`).
    profile : Profile, path or None
        Speaker profile.
    window : bool
        Show the OpenGL window (False: no display needed).
    osc, ws : (host, port), optional
        Stream to a VMC receiver / serve WebSocket clients.
    ws_options : dict, optional
        The WebSocket server's ``max_clients`` and ``origins``
        (:class:`~lipmotion.live.websocket.FrameServer`).
    duration : float, optional
        Stop after this many seconds.
    block_seconds : float
        Audio block, seconds.
    size : (int, int)
        Window size, pixels.
    render_options : lipmotion.render.RenderOptions, optional
        How the window draws the face (its view, ...); default ``RenderOptions()``.
    life, seed
        The window's blinks and head motion (:class:`lipmotion.face.life.LiveLife`), and their
        seed; False: a still head.
    status : callable, optional
        Receives a status line about once a second (and the setup messages).
    source : optional
        Another source (e.g. :class:`~lipmotion.live.sources.FileSource`) instead of a microphone.
    model : FrameModel, path or None
        The mapping's frame model (a file or a folder written by ``lipmotion train``: read here
        once with :func:`lipmotion.mapping.load_model`, the causal mode's); None: the shipped one.

    Returns
    -------
    LiveSummary
    """

    # a bad length, model or profile file fails before any window or device opens
    check_duration(duration)
    model, profile = as_model(model, "causal"), as_profile(profile)
    if face is None:

        face = load_face()
    src = source if source is not None else MicrophoneSource(device, block_seconds=block_seconds)
    win = _open_window(face, size, render_options, "lipmotion live", life, seed) if window else None
    sinks = []
    try:
        sinks = make_sinks(osc, ws, status, ws_options)
        warned: list[str] = []

        def warn(text: str) -> None:  # on screen (the status line, the window) and to stderr
            warned.append(text)
            if status is not None:
                status(f"warning: {text}")

        loop = LiveLoop(src, face, profile, "causal", sinks, model=model, on_warning=warn,
                        stall_seconds=stall_seconds)
        t0 = time.perf_counter()
        end = None if duration is None else t0 + float(duration)

        def line() -> str:
            s, st = loop.stats, src.stats
            return (f"latency {_fmt(s.latency_ms.percentile(50), 0)} ms "
                    f"(algorithmic {s.algorithmic_latency_ms:.1f}), "
                    f"compute {_fmt(s.compute_cpu_ms.percentile(99), 2)} ms/block p99, "
                    f"xruns {st.overflows + st.underflows}, dropped {st.dropped_blocks}, "
                    f"stale {s.stale_blocks}" + (f" - warning: {warned[-1]}" if warned else ""))

        def stop_now() -> bool:
            return loop.done or (end is not None and time.perf_counter() >= end)

        loop.start()
        try:
            if win is not None:
                from .window import run_window

                run_window(win, lambda: loop.latest.controls, line, stop_now)
            else:
                _wait_headless(stop_now, status, line, t0 + 1.0)
        except KeyboardInterrupt:
            pass
        finally:
            loop.stop()
        s, st = loop.stats, src.stats
        name = getattr(getattr(src, "device", None), "name", None) or os.fspath(getattr(src, "path", "input"))
        return LiveSummary(
            device=str(name), rate=int(src.rate), seconds=time.perf_counter() - t0,
            blocks=s.blocks, frames=s.frames, algorithmic_latency_ms=s.algorithmic_latency_ms,
            latency_ms_mean=s.latency_ms.mean, latency_ms_p95=s.latency_ms.percentile(95),
            latency_ms_max=s.latency_ms.max if s.latency_ms.count else float("nan"),
            compute_ms_mean=s.compute_ms.mean, compute_ms_p99=s.compute_ms.percentile(99),
            compute_ms_max=s.compute_ms.max if s.compute_ms.count else float("nan"),
            compute_cpu_ms_mean=s.compute_cpu_ms.mean,
            compute_cpu_ms_p99=s.compute_cpu_ms.percentile(99),
            overflows=st.overflows, underflows=st.underflows, dropped_blocks=st.dropped_blocks,
            dropped_frames=loop.hub.dropped,
            window_fps=win.fps if win is not None else float("nan"),
            stale_blocks=s.stale_blocks, stale_seconds=s.stale_seconds, warnings=tuple(s.warnings),
        )
    finally:
        _close_outputs(win, sinks)


def run_play(path: str | os.PathLike, face=None, profile=None, *, mode: str = "offline",
             device: int | str | None = None, window: bool = True,
             osc: tuple[str, int] | None = None, ws: tuple[str, int] | None = None,
             size: tuple[int, int] = (640, 480), render_options=None,
             status: Callable[[str], None] | None = None, model=None,
             ws_options: dict | None = None, life: bool = True, seed: int = 0,
             track=None) -> PlaySummary:
    """Play a file and animate the face on the output device's clock until it has been heard.

    Parameters are as for :func:`run_live`; ``mode`` is the mapping mode
    (offline by default: the file is read ahead of the sound); ``track``, a control track of
    the file made beforehand (with a transcript: :func:`lipmotion.pipeline.speech_to_track`),
    is played instead of mapping the sound as it is read.

    Returns
    -------
    PlaySummary
    """
    from .playback import FilePlayer

    # a bad model or profile file fails before any window or device opens
    model, profile = as_model(model, mode), as_profile(profile)
    if face is None:

        face = load_face()
    sinks = []
    win = None
    try:
        sinks = make_sinks(osc, ws, status, ws_options)
        player = FilePlayer(path, face, profile, mode, device, sinks, model=model, track=track)
        title = f"lipmotion play {os.path.basename(os.fspath(path))}"
        win = _open_window(face, size, render_options, title, life, seed) if window else None

        def line() -> str:
            return (f"{max(player.position, 0.0):6.1f} / {player.duration:.1f} s, "
                    f"underflows {player.stats.underflows}")

        player.start()
        try:
            if win is not None:
                from .window import run_window

                run_window(win, player.frame_now, line, lambda: player.finished)
            else:
                _wait_headless(lambda: player.finished, status, line, time.perf_counter() + 1.0)
        except KeyboardInterrupt:
            pass
        finally:
            heard = min(max(player.position, 0.0), player.duration)
            player.stop()
        return PlaySummary(
            path=os.fspath(path), device=player.device.name, rate=player.rate,
            duration=player.duration, heard_seconds=heard, frames=player.frames_published,
            underflows=player.stats.underflows, sync_ms_mean=player.sync_ms.mean,
            sync_ms_max=player.sync_ms.max if player.sync_ms.count else float("nan"),
            window_fps=win.fps if win is not None else float("nan"),
        )
    finally:
        _close_outputs(win, sinks)


def _wait_headless(done, status, line, next_status: float) -> None:
    """Without a window: wait until ``done()``, printing ``line()`` through ``status`` each second."""
    while not done():
        time.sleep(0.05)
        if status and time.perf_counter() >= next_status:
            status(line())
            next_status += 1.0


def _close_outputs(win, sinks) -> None:
    """Close the window and every sink; a sink that fails to close does not stop the others."""
    if win is not None:
        win.close()
    for sink in sinks:
        try:
            sink.close()
        except Exception:
            pass


def check_duration(value: float | None) -> float | None:
    """A run's length in seconds: positive, or None (until stopped)."""
    if value is not None and not value > 0:
        raise LipmotionError(f"duration {value:g}: use a positive number of seconds",
                             parameter="duration")
    return value


__all__ = ["LiveSummary", "PlaySummary", "check_duration", "make_sinks", "run_live", "run_play"]
