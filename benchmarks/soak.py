"""Soak: live mode for a long stretch, reporting memory growth (target: none beyond noise).

    source .ci/start-audio.sh
    python benchmarks/soak.py [--seconds 600] [--window] [--every 10]

Runs ``lipmotion live`` (:func:`lipmotion.live.app.run_live`) on the virtual
microphone (PulseAudio vsink -> vmic, PortAudio's ``pulse`` device) while
speech is played into vsink over and over, with both sinks busy: VMC (OSC) to a
local UDP receiver and a WebSocket server with one client that reads every
frame and one that never reads. ``--window`` adds the OpenGL window (needs
DISPLAY, e.g. Xvfb).

Every ``--every`` seconds it samples the resident memory (VmRSS) and the Python
heap (``sys.getallocatedblocks``). After a warm-up (the first 10 % of the run,
at least 30 s) it reports the first and last samples and the least-squares
slope (MB per hour, blocks per hour); and the run's latency, compute and xrun
figures. Not part of CI (it takes minutes by design).
"""

from __future__ import annotations

import argparse
import os
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]


def rss_mb() -> float:
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024.0
    return float("nan")


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seconds", type=float, default=600.0, help="length of the run (default 600)")
    ap.add_argument("--every", type=float, default=10.0, help="memory sample period, s")
    ap.add_argument("--window", action="store_true", help="also draw the window")
    args = ap.parse_args()

    out = subprocess.run(["pactl", "list", "short", "sources"], capture_output=True, text=True)
    if out.returncode != 0 or "vmic" not in out.stdout:
        print("no PulseAudio with vsink/vmic; run: source .ci/start-audio.sh", file=sys.stderr)
        return 2
    os.environ.setdefault("PULSE_SINK", "vsink")
    os.environ.setdefault("PULSE_SOURCE", "vmic")

    from websockets.sync.client import connect

    from lipmotion.audio import sample_path
    from lipmotion.face.rig import load_face
    from lipmotion.live.app import run_live

    face = load_face()
    speech = sorted((REPO.parent / "shared" / "speech").glob("*/*.wav")) or [sample_path()]
    stop = threading.Event()

    def feed():  # speech into the virtual microphone, over and over
        k = 0
        while not stop.is_set():
            subprocess.run(["paplay", "--device=vsink", str(speech[k % len(speech)])],
                           capture_output=True, timeout=120)
            k += 1

    # VMC receiver: counts datagrams
    udp = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    udp.bind(("127.0.0.1", 0))
    udp.settimeout(0.5)
    osc_got = [0]

    def receive():
        while not stop.is_set():
            try:
                udp.recv(65536)
                osc_got[0] += 1
            except OSError:
                pass

    ws_port = free_port()
    ws_got = [0]

    def ws_clients():
        deadline = time.time() + 30
        while not stop.is_set() and time.time() < deadline:
            try:
                with connect(f"ws://127.0.0.1:{ws_port}", close_timeout=0.5, ping_interval=None) as reader, \
                        connect(f"ws://127.0.0.1:{ws_port}", close_timeout=0.5, ping_interval=None):  # never reads
                    while not stop.is_set():
                        try:
                            reader.recv(timeout=1)
                            ws_got[0] += 1
                        except TimeoutError:
                            pass
                return
            except OSError:
                time.sleep(0.2)  # the server is not up yet
            except Exception:
                return

    samples: list[tuple[float, float, int]] = []
    t0 = time.perf_counter()

    def sample():
        while not stop.is_set():
            samples.append((time.perf_counter() - t0, rss_mb(), sys.getallocatedblocks()))
            stop.wait(args.every)

    threads = [threading.Thread(target=f, daemon=True) for f in (feed, receive, ws_clients, sample)]
    for t in threads:
        t.start()
    try:
        summary = run_live("pulse", face, None, window=args.window,
                           osc=("127.0.0.1", udp.getsockname()[1]), ws=("127.0.0.1", ws_port),
                           duration=args.seconds, size=(480, 360))
    finally:
        stop.set()
        samples.append((time.perf_counter() - t0, rss_mb(), sys.getallocatedblocks()))
        for t in threads:
            t.join(15)
        udp.close()

    s = np.array(samples)
    warm = max(30.0, 0.1 * args.seconds)
    after = s[s[:, 0] >= warm]
    print(f"soak: {summary.seconds:.0f} s of live mode"
          + (" with the window" if args.window else " without a window"))
    print(f"  {summary.describe()}")
    print(f"  VMC datagrams received {osc_got[0]}, WebSocket frames to the reading client {ws_got[0]} "
          f"(the other client never read)")
    if len(after) >= 2:
        tt = after[:, 0] / 3600.0
        slope_mb = np.polyfit(tt, after[:, 1], 1)[0]
        slope_blocks = np.polyfit(tt, after[:, 2], 1)[0]
        print(f"  RSS after {warm:.0f} s warm-up {after[0, 1]:.1f} MB -> end {after[-1, 1]:.1f} MB "
              f"(growth {after[-1, 1] - after[0, 1]:+.1f} MB, slope {slope_mb:+.1f} MB/h; "
              f"min {after[:, 1].min():.1f}, max {after[:, 1].max():.1f})")
        third = max(1, len(after) // 3)
        print(f"  RSS median of the first third {np.median(after[:third, 1]):.1f} MB, of the last "
              f"third {np.median(after[-third:, 1]):.1f} MB")
        print(f"  Python heap blocks {int(after[0, 2])} -> {int(after[-1, 2])} "
              f"({int(after[-1, 2] - after[0, 2]):+d}, slope {slope_blocks:+.0f} blocks/h)")
    else:
        print("  too short for a memory trend; use --seconds >= 60")
    return 0


if __name__ == "__main__":
    sys.exit(main())
