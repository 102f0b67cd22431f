"""Streaming out: VMC over OSC to a python-osc server, WebSocket frames to several clients,
and the command line's device errors; all on 127.0.0.1."""

from __future__ import annotations

import json
import os
import socket
import subprocess
import sys
import threading
import time

import numpy as np
import pytest
from pythonosc.dispatcher import Dispatcher
from pythonosc.osc_server import BlockingOSCUDPServer
from websockets.exceptions import ConnectionClosed
from websockets.sync.client import connect as _connect

from lipmotion.export.arkit import ARKIT_NAMES
from lipmotion.live.loop import LiveLoop
from lipmotion.live.osc import VmcSender
from lipmotion.live.sources import FileSource
from lipmotion.live.websocket import FrameServer

from .conftest import write_speech_clip


@pytest.fixture(scope="module")
def clip(tmp_path_factory):
    """0.3 s of silence, 2 s of the bundled speech, 0.3 s of silence (22,050 Hz WAV)."""
    return write_speech_clip(tmp_path_factory.mktemp("live") / "clip.wav", 0.3, 0.3, 2.3, 0.3)


def connect(url):
    """A client that does not wait long for a close handshake (the stuck one never answers)."""
    return _connect(url, close_timeout=0.5, open_timeout=5)


def _run_file(face, sinks, path, realtime=True, seconds=None):
    loop = LiveLoop(FileSource(path, realtime=realtime), face, sinks=sinks)
    loop.start()
    loop.wait(seconds if seconds else 60)
    loop.stop()
    return loop


def test_vmc_messages_reach_an_osc_server(face, clip):
    frames: list[dict] = []
    current: dict = {}
    lock = threading.Lock()

    def on_val(address, name, value):
        with lock:
            current[name] = value

    def on_apply(address, *args):
        with lock:
            frames.append(dict(current))
            current.clear()

    d = Dispatcher()
    d.map("/VMC/Ext/Blend/Val", on_val)
    d.map("/VMC/Ext/Blend/Apply", on_apply)
    server = BlockingOSCUDPServer(("127.0.0.1", 0), d)  # one thread: frames in order
    server.socket.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4 << 20)
    port = server.server_address[1]
    th = threading.Thread(target=server.serve_forever, daemon=True)
    th.start()
    try:
        sender = VmcSender("127.0.0.1", port)
        loop = _run_file(face, [sender], clip)
        sender.close()
        deadline = time.time() + 5
        while time.time() < deadline and len(frames) < loop.stats.frames * 0.9:
            time.sleep(0.05)
    finally:
        server.shutdown()
        server.server_close()
    assert loop.stats.frames > 200
    assert len(frames) >= 0.95 * loop.stats.frames  # UDP on loopback: (almost) all arrive
    for f in frames[:50]:
        assert list(f) == list(ARKIT_NAMES)  # every shape, in order, then Apply
    jaw = np.array([f["jawOpen"] for f in frames])
    allw = np.array([[f[n] for n in ARKIT_NAMES] for f in frames])
    assert np.all((allw >= 0) & (allw <= 1))
    assert jaw.max() > 0.1 and jaw.min() == 0.0  # speech opens the jaw, silence closes it


def test_websocket_frames_reach_two_clients_and_a_stuck_one_blocks_nobody(face, clip):
    server = FrameServer(0, max_queue=16).start()
    assert server.url.startswith("ws://127.0.0.1:")
    got = {0: [], 1: []}
    errors = []

    def reader(k, ws):
        try:
            while True:
                got[k].append(json.loads(ws.recv(timeout=1.5)))
        except TimeoutError:
            pass
        except Exception as exc:  # connection closed at the end
            errors.append(exc)

    with connect(server.url) as a, connect(server.url) as b, connect(server.url) as _stuck:
        # garbage from a client is ignored; the connection stays up
        a.send("{not json")
        a.send(b"\x00\xff\x10")
        deadline = time.time() + 5
        while server.clients < 3 and time.time() < deadline:
            time.sleep(0.01)
        assert server.clients == 3
        threads = [threading.Thread(target=reader, args=(k, ws)) for k, ws in ((0, a), (1, b))]
        for t in threads:
            t.start()
        # real time: 100 frames/s for 2.6 s; the stuck client never reads
        loop = _run_file(face, [server], clip)
        for t in threads:
            t.join(10)
        assert server.clients == 3, (len(got[0]), len(got[1]), loop.stats.frames, errors)
        stuck_queue = max(len(c.queue) for c in server._clients)
        server.close()
    n = loop.stats.frames
    assert n > 200
    for k in (0, 1):
        assert len(got[k]) == n, f"client {k} got {len(got[k])} of {n} frames"
        times = [m["time"] for m in got[k]]
        assert times == sorted(times)
    m = max(got[0], key=lambda m: m["jaw_angle"])
    assert set(m) >= {"time", "contractions", "jaw_angle", "mouth", "arkit"}
    assert m["arkit"]["jawOpen"] > 0 and len(m["arkit"]) == 52 and len(m["contractions"]) == 11
    assert stuck_queue <= 16  # the stuck client's backlog is bounded


def test_websocket_drops_only_an_oversized_client(face):
    with FrameServer(0, max_message=1024) as server, connect(server.url) as good, \
            connect(server.url) as bad:
        bad.send("x" * 5000)
        with pytest.raises(ConnectionClosed):  # the server closes that connection (1009)
            bad.recv(timeout=3)
        server.publish('{"time": 1.0}')
        assert json.loads(good.recv(timeout=3)) == {"time": 1.0}


def test_websocket_port_in_use_is_a_clear_error():
    from lipmotion.errors import LipmotionError

    with FrameServer(0) as first:
        with pytest.raises(LipmotionError, match="pick another port"):
            FrameServer(first.port).start()


def _cli(args, env_extra=None, timeout=60):
    env = dict(os.environ)
    env.update(env_extra or {})
    return subprocess.run([sys.executable, "-m", "lipmotion", *args], capture_output=True,
                          text=True, env=env, timeout=timeout)


def test_no_input_device_is_a_one_line_error(tmp_path):
    # no PulseAudio server reachable and no JACK: on a machine without a sound card,
    # PortAudio then sees no device at all
    runtime = tmp_path / "run"
    runtime.mkdir(mode=0o700)
    env = {"XDG_RUNTIME_DIR": str(runtime), "PULSE_SERVER": f"unix:{runtime}/none",
           "JACK_NO_START_SERVER": "1"}
    probe = subprocess.run(
        [sys.executable, "-c", "import sounddevice as sd; "
         "print(sum(d['max_input_channels'] > 0 for d in sd.query_devices()))"],
        capture_output=True, text=True, env={**os.environ, **env}, timeout=60)
    if probe.returncode == 0 and probe.stdout.strip() != "0":
        pytest.skip("this machine has a real audio input device, so 'no device' cannot be made")
    r = _cli(["live", "--no-window", "--duration", "1"], env)
    assert r.returncode == 1, r.stderr
    lines = [ln for ln in r.stderr.splitlines() if ln.startswith("lipmotion")]
    assert lines == ["lipmotion live: error: no audio input device found; connect a microphone, "
                     "or start a virtual one (PulseAudio null sink, see the README)"]
    r = _cli(["devices"], env)
    assert r.returncode == 1 and "no audio devices found" in r.stderr


def test_unknown_device_and_bad_options_are_one_line_errors():
    r = _cli(["live", "--no-window", "--device", "no-such-device-xyz", "--duration", "1"])
    assert r.returncode == 1
    assert "lipmotion live: error:" in r.stderr
    assert ("lipmotion devices" in r.stderr) or ("no audio input device found" in r.stderr)
    assert "Traceback" not in r.stderr
    r = _cli(["live", "--no-window", "--osc", "localhost:notaport"])
    assert r.returncode == 1 and "HOST:PORT" in r.stderr
    r = _cli(["play", "/no/such/file.wav", "--no-window"])
    assert r.returncode == 1 and "no such audio file" in r.stderr
