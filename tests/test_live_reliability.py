"""Live mode under real conditions: stale audio dropped so latency stays bounded (and counted),
a warning when a device delivers nothing or only silence, a WebSocket client cap and Origin
allow-list."""

from __future__ import annotations

import logging
import threading
import time

import numpy as np
import pytest

pytest.importorskip("websockets")
from websockets.exceptions import InvalidStatus  # noqa: E402
from websockets.sync.client import connect as _connect  # noqa: E402

from lipmotion.live import loop as live_loop  # noqa: E402
from lipmotion.live.loop import LiveLoop  # noqa: E402
from lipmotion.live.sources import AudioBlock, StreamStats  # noqa: E402
from lipmotion.live.websocket import FrameServer, origin_allowed  # noqa: E402


def connect(url, origin=None):
    """An open client connection (entered, as websockets wants; close() it when done)."""
    return _connect(url, close_timeout=0.5, open_timeout=5, origin=origin).__enter__()


class FakeDevice:
    """A live source whose blocks the test schedules: ``backlog`` blocks waiting at the start
    (a process that fell behind), then ``live`` more paced by the clock, or silence/nothing."""

    live_input = True

    def __init__(self, rate=11025, block=44, backlog=0, seconds=1.0, signal="speech", stall=False):
        self.rate, self.block_size, self.stats = rate, block, StreamStats()
        self.backlog, self.seconds, self.signal, self.stall = backlog, seconds, signal, stall
        self._n, self._queue, self._t0, self.done = 0, [], 0.0, False
        rng = np.random.default_rng(0)
        self._noise = (0.1 * rng.standard_normal(int(rate * (seconds + 2)))).astype(np.float32)

    @property
    def block_seconds(self):
        return self.block_size / self.rate

    def _make(self, capture):
        x = (np.zeros(self.block_size, np.float32) if self.signal == "silence"
             else self._noise[self._n:self._n + self.block_size].copy())
        b = AudioBlock(x, self._n, capture)
        self._n += self.block_size
        return b

    def start(self):
        self._t0 = time.perf_counter()
        # blocks captured over the last backlog * block seconds, all waiting now
        for k in range(self.backlog, 0, -1):
            self._queue.append(self._make(self._t0 - k * self.block_seconds))
        return self

    def read(self, timeout=None):
        if self._queue:
            return self._queue.pop(0)
        now = time.perf_counter()
        if now - self._t0 > self.seconds:
            self.done = True
            return None
        if self.stall:
            time.sleep(min(timeout or 0, 0.2))
            return None
        due = self._t0 + (self._n / self.rate) - self.backlog * self.block_seconds
        wait = due + self.block_seconds - now
        if timeout == 0 and wait > 0:
            return None
        time.sleep(max(0.0, wait))
        return self._make(time.perf_counter() - self.block_seconds)

    @property
    def finished(self):
        return self.done

    def stop(self):
        self.done = True


@pytest.fixture(scope="module")
def face():
    from lipmotion.face.rig import load_face

    return load_face()


def test_a_backlog_of_stale_audio_is_dropped_and_counted(face):
    """2 s of audio waiting (the process fell behind): it is dropped, not queued, so every
    frame's latency stays bounded; the drop is counted and reported."""
    src = FakeDevice(backlog=500, seconds=1.0)
    loop = LiveLoop(src, face)
    loop.start()
    loop.wait(30)
    loop.stop()
    s = loop.stats
    assert s.stale_blocks >= 450, s.stale_blocks
    assert s.stale_seconds == pytest.approx(s.stale_blocks * src.block_seconds)
    assert s.latency_ms.percentile(95) < 1e3 * live_loop.MAX_LAG_SECONDS + 100, s.latency_ms.percentile(95)
    assert s.latency_ms.max < 1e3 * live_loop.MAX_LAG_SECONDS + 200 and s.frames > 50


def test_a_short_backlog_is_caught_up_without_dropping(face):
    """A few blocks behind (under max_lag): they are joined into one push, none dropped."""
    src = FakeDevice(backlog=8, seconds=0.6)
    loop = LiveLoop(src, face)
    loop.start()
    loop.wait(30)
    loop.stop()
    assert loop.stats.stale_blocks == 0
    assert loop.stats.blocks < src._n // src.block_size  # some blocks were processed together


def test_a_file_source_is_never_dropped(face, tmp_path):
    """Not a device: a file read faster than real time keeps every sample."""
    import soundfile as sf

    from lipmotion.audio import sample_path
    from lipmotion.live.sources import FileSource

    x, rate = sf.read(sample_path())
    sf.write(tmp_path / "a.wav", x[: rate], rate)
    loop = LiveLoop(FileSource(tmp_path / "a.wav", realtime=False), face)
    loop.start()
    loop.wait(60)
    loop.stop()
    assert loop.stats.stale_blocks == 0 and loop.max_lag is None


@pytest.mark.parametrize("kind", ["silence", "nothing"])
def test_a_device_that_delivers_silence_or_nothing_is_warned_about(face, caplog, kind):
    src = FakeDevice(seconds=1.5, signal="silence", stall=kind == "nothing")
    got = []
    loop = LiveLoop(src, face, on_warning=got.append, stall_seconds=0.5)
    with caplog.at_level(logging.WARNING, logger="lipmotion.live"):
        loop.start()
        loop.wait(30)
        loop.stop()
    word = "only silence" if kind == "silence" else "delivered nothing"
    assert any(word in w for w in got), got
    assert any(word in r.getMessage() for r in caplog.records)
    assert len([w for w in got if word in w]) == 1  # once per episode, not every block


def test_speech_is_not_warned_about(face):
    got = []
    loop = LiveLoop(FakeDevice(seconds=1.2), face, on_warning=got.append, stall_seconds=0.5)
    loop.start()
    loop.wait(30)
    loop.stop()
    assert got == []


def test_run_live_reports_drops_and_warnings(face):
    from lipmotion.live.app import run_live

    lines = []
    summary = run_live(face=face, window=False, duration=1.0, status=lines.append, stall_seconds=0.3,
                       source=FakeDevice(backlog=200, seconds=1.0, signal="silence"))
    assert summary.stale_blocks >= 150 and summary.warnings
    text = summary.describe()
    assert "stale blocks dropped" in text and "only silence" in text
    assert any(line.startswith("warning: ") for line in lines)


# ----------------------------------------------------------------------------- WebSocket


def test_origin_rules():
    assert origin_allowed(None, None)
    for ok in ("http://localhost", "http://localhost:8000", "https://127.0.0.1:3000", "http://[::1]:80"):
        assert origin_allowed(ok, None), ok
    for bad in ("https://evil.example", "http://localhost.evil.example", "null", "file://"):
        assert not origin_allowed(bad, None), bad
    assert origin_allowed("https://example.org", ("https://example.org/",))
    assert not origin_allowed("http://localhost:8000", ("https://example.org",))
    assert origin_allowed("https://anything.example", ("*",))


def test_websocket_refuses_a_foreign_origin():
    with FrameServer(0) as server:
        with pytest.raises(InvalidStatus, match="403"):
            connect(server.url, origin="https://evil.example")
        with connect(server.url, origin="http://localhost:8080") as c:
            time.sleep(0.2)
            server.publish("hello")
            assert c.recv(timeout=5) == "hello"
        assert server.refused == 1
    with FrameServer(0, origins=["https://app.example"]) as server:
        connect(server.url, origin="https://app.example").close()
        with pytest.raises(InvalidStatus, match="403"):
            connect(server.url, origin="http://localhost:8080")


def test_websocket_client_cap():
    with FrameServer(0, max_clients=3) as server:
        clients = [connect(server.url) for _ in range(3)]
        try:
            with pytest.raises(InvalidStatus, match="503"):
                connect(server.url)
            clients.pop().close()
            deadline = time.monotonic() + 5
            while server.clients >= 3 and time.monotonic() < deadline:
                time.sleep(0.05)
            clients.append(connect(server.url))  # a place is free again
            deadline = time.monotonic() + 5  # the server counts a client when its handler runs
            while server.clients < 3 and time.monotonic() < deadline:
                time.sleep(0.05)
            assert server.clients == 3 and server.refused == 1
        finally:
            for c in clients:
                c.close()


def test_websocket_cap_holds_under_a_rush_of_connections():
    """Many clients connecting at once: never more than the cap are served."""
    with FrameServer(0, max_clients=5) as server:
        opened, refused, lock = [], [], threading.Lock()

        def one():
            try:
                c = connect(server.url)
                with lock:
                    opened.append(c)
            except InvalidStatus:
                with lock:
                    refused.append(1)

        threads = [threading.Thread(target=one) for _ in range(20)]
        for t in threads:
            t.start()
        for t in threads:
            t.join(30)
        try:
            assert len(opened) == 5 and len(refused) == 15
            assert server.clients <= 5
        finally:
            for c in opened:
                c.close()


def test_cli_ws_options_are_checked(tmp_path):
    import subprocess
    import sys

    proc = subprocess.run([sys.executable, "-m", "lipmotion", "live", "--no-window", "--ws", "0",
                           "--ws-max-clients", "0", "--duration", "1"],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 1 and "--ws-max-clients" in proc.stderr
    assert "Traceback" not in proc.stderr
