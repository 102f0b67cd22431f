"""Live-mode latency: algorithmic, compute per audio block, end to end through a sound device,
and playback sync with the device clock.

    python benchmarks/latency.py [--seconds 20] [--bursts 12] [--sync-seconds 30] [--parts 1234]
                                 [--load N]

1. Algorithmic latency (target <= 50 ms): resampler + half the analysis window +
   the causal mapper's look-ahead + one hop of waiting + one audio block.
2. Compute per audio block (target <= 2 ms): the audio path (analysis, causal
   mapping, mouth measures from the rig's landmark vertices, ARKit weights) on
   4-ms blocks of real speech; CPU time of the thread (the work) and wall time.
3. End to end through the virtual PulseAudio device (vsink -> vmic): a PortAudio
   output stream plays vowel-like tone bursts into vsink; ``lipmotion live``'s
   loop captures vmic through PortAudio's ``pulse`` device. Reported per burst:
   from the burst's DAC time (PortAudio's outputBufferDacTime) to the first
   published frame whose mouth measure (lip gap) has left rest; split into the
   device loopback (DAC -> captured, from the captured samples' ADC times) and
   lipmotion (captured -> mouth reacts).
4. Playback sync (``lipmotion play``, target within 20 ms and no drift): a file of
   tone bursts is played through FilePlayer to vsink while vmic is recorded; for
   each burst, the moment its frame went to the sinks minus the moment the burst
   was captured back; mean over the first and the last minute (or tenth) of the
   file. ``--sync-seconds 600`` gives the 10-minute figure.

``--load N`` runs N CPU-bound busy loops (processes) beside parts 3 and 4, as on a
loaded machine (issue 29's target: with two per core, p95 of the latency each frame
reports <= 150 ms, every stale block dropped counted).

Needs PulseAudio with vsink/vmic (``source .ci/start-audio.sh``); without it,
parts 3 and 4 are skipped with a message.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np
import soundfile as sf

REPO = Path(__file__).resolve().parents[1]


def speech(seconds: float) -> np.ndarray:
    """Real speech at 11,025 Hz, tiled to ``seconds``."""
    from lipmotion.audio import load, sample_path

    files = sorted((REPO.parent / "shared" / "speech").glob("*/*.wav")) or [sample_path()]
    parts, total = [], 0
    while total < seconds * 11025:
        for f in files:
            x = load(f).samples
            parts.append(x)
            total += x.size
    return np.concatenate(parts)[: int(seconds * 11025)].astype(np.float64)


def algorithmic(face) -> None:
    from lipmotion.live.loop import LivePipeline
    from lipmotion.live.sources import DEFAULT_BLOCK_SECONDS

    p = LivePipeline(face, mode="causal")
    a, m = p.analyzer, p.mapper
    half = (a.frame_length - a.frame_length // 2) / a.rate
    look = m.lookahead_frames / m.frame_rate
    hop = 1 / m.frame_rate
    block = DEFAULT_BLOCK_SECONDS
    print("1. algorithmic latency (11,025 Hz input, 4 ms blocks)")
    print(f"   half window {half * 1e3:.1f} ms + look-ahead {look * 1e3:.1f} ms + hop wait "
          f"{hop * 1e3:.1f} ms + audio block {block * 1e3:.1f} ms = "
          f"{p.latency_seconds(block) * 1e3:.1f} ms (target <= 50)")
    for rate in (44100, 48000):
        q = LivePipeline(face, mode="causal", input_rate=rate)
        print(f"   a device at {rate} Hz adds the resampler: {q.latency_seconds(block) * 1e3:.1f} ms")


def compute(face, seconds: float) -> None:
    from lipmotion.live.loop import LivePipeline

    x = speech(seconds)
    print(f"2. compute per 4-ms audio block ({seconds:g} s of speech, one thread)")
    for rate in (11025, 44100):
        y = x
        if rate != 11025:
            from lipmotion.audio import resample

            y = resample(x, 11025, rate)
        block = int(round(0.004 * rate))
        p = LivePipeline(face, mode="causal", input_rate=rate)
        p.push(y[: rate // 2])  # warm up
        cpu, wall = [], []
        for i in range(rate // 2, y.size - block, block):
            t0, c0 = time.perf_counter(), time.thread_time()
            p.push(y[i:i + block], start=i, capture_time=t0)
            cpu.append(time.thread_time() - c0)
            wall.append(time.perf_counter() - t0)
        cpu, wall = np.array(cpu) * 1e3, np.array(wall) * 1e3
        print(f"   input {rate} Hz: CPU mean {cpu.mean():.3f} ms, p99 {np.percentile(cpu, 99):.3f} ms, "
              f"p99.9 {np.percentile(cpu, 99.9):.3f} ms, max {cpu.max():.3f} ms; wall p99 "
              f"{np.percentile(wall, 99):.3f} ms, max {wall.max():.3f} ms ({cpu.size} blocks; "
              "target <= 2 ms)")


def pulse_ready() -> bool:
    try:
        out = subprocess.run(["pactl", "list", "short", "sources"], capture_output=True, text=True,
                             timeout=5)
    except (OSError, subprocess.TimeoutExpired):
        return False
    return out.returncode == 0 and "vmic" in out.stdout


def tone_burst(rate: int, seconds: float) -> np.ndarray:
    """A vowel-like burst: 150 Hz with harmonics, 10 ms fade in."""
    t = np.arange(int(seconds * rate)) / rate
    x = sum(0.25 / k * np.sin(2 * np.pi * 150 * k * t) for k in range(1, 12))
    x *= np.minimum(1.0, t / 0.01)
    return x.astype(np.float32)


def end_to_end(face, bursts: int) -> None:
    from lipmotion.live.loop import LiveLoop
    from lipmotion.live.playback import FilePlayer
    from lipmotion.live.sources import MicrophoneSource

    rate = 48000
    period = 1.0
    burst = tone_burst(rate, 0.25)
    signal = np.zeros(int((bursts * period + 1.0) * rate), np.float32)
    starts = [int((0.7 + k * period) * rate) for k in range(bursts)]
    for s in starts:
        signal[s:s + burst.size] = burst
    frames, blocks = [], []

    def on_frame(f):
        frames.append((time.perf_counter(), f.time, f.lip_gap_norm))

    src = MicrophoneSource("pulse")
    loop = LiveLoop(src, face, on_frame=on_frame, on_block=blocks.append)
    loop.start()
    time.sleep(0.5)
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "bursts.wav"
        sf.write(path, signal, rate)
        # the player's device clock gives each burst's DAC time (outputBufferDacTime)
        player = FilePlayer(path, face, device="pulse")
        player.start()
        player.wait(signal.size / rate + 10)
        player.stop()
    time.sleep(0.2)
    loop.stop()
    clock = player.clock
    rest = frames[0][2]
    cap = np.concatenate([b.capture_time + np.arange(b.samples.size) / src.rate for b in blocks])
    y = np.concatenate([b.samples for b in blocks])
    loud = np.abs(y) > 0.02
    f_pub = np.array([f[0] for f in frames])
    f_gap = np.array([f[2] for f in frames])
    e2e, device, ours = [], [], []
    for s in starts:
        dac = clock.time_of(s)
        heard = cap[loud & (cap > dac - 0.2)]
        react = f_pub[(f_gap > rest + 0.02) & (f_pub > dac - 0.2)]
        if heard.size == 0 or react.size == 0:
            continue
        if os.environ.get("LATENCY_DEBUG"):
            print(f"   burst at {s / rate:.1f} s: captured {1e3 * (heard[0] - dac):+.1f} ms, "
                  f"mouth {1e3 * (react[0] - dac):+.1f} ms after the DAC")
        e2e.append(react[0] - dac)
        device.append(heard[0] - dac)
        ours.append(react[0] - heard[0])
    e2e, device, ours = (np.array(v) * 1e3 for v in (e2e, device, ours))
    print(f"3. end to end through the virtual device ({len(e2e)} of {bursts} bursts; "
          f"{src.stats.summary()})")
    if e2e.size:
        print(f"   sound at the DAC -> mouth reacts: median {np.median(e2e):.1f} ms, "
              f"p90 {np.percentile(e2e, 90):.1f} ms, max {e2e.max():.1f} ms")
        print(f"     device loopback (DAC -> captured): median {np.median(device):.1f} ms; "
              f"lipmotion (captured -> mouth reacts): median {np.median(ours):.1f} ms, "
              f"max {ours.max():.1f} ms")
    st = loop.stats
    print(f"   live loop: algorithmic {st.algorithmic_latency_ms:.1f} ms, measured "
          f"capture -> frame median {st.latency_ms.percentile(50):.1f} ms, "
          f"p95 {st.latency_ms.percentile(95):.1f} ms, max {st.latency_ms.max:.1f} ms "
          f"({st.frames} frames); compute CPU p99 {st.compute_cpu_ms.percentile(99):.2f} ms, "
          f"wall p99 {st.compute_ms.percentile(99):.2f} ms; stale blocks dropped "
          f"{st.stale_blocks} ({1e3 * st.stale_seconds:.0f} ms of audio)")


def playback_sync(face, seconds: float) -> None:
    from lipmotion.live.playback import FilePlayer
    from lipmotion.live.sources import MicrophoneSource

    rate = 22050
    period = 0.5
    onsets = np.arange(0.5, seconds - 0.3, period)
    n = int(0.04 * rate)
    tone = (0.5 * np.sin(2 * np.pi * 700 * np.arange(n) / rate)).astype(np.float32)
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "bursts.wav"
        with sf.SoundFile(path, "w", rate, 1, "PCM_16") as f:  # written block by block
            total = int(seconds * rate)
            for b0 in range(0, total, rate * 10):
                b1 = min(total, b0 + rate * 10)
                block = np.zeros(b1 - b0, np.float32)
                for o in onsets[(onsets * rate >= b0 - n) & (onsets * rate < b1)]:
                    i = int(o * rate) - b0
                    lo, hi = max(i, 0), min(i + n, block.size)
                    block[lo:hi] = tone[lo - i:hi - i]
                f.write(block)

        class Recorder:  # when each frame went out, and when the clock then expected its sound
            def __init__(self):
                self.sent = []
                self.player = None

            def send(self, frame, names):
                clock = self.player.clock
                self.sent.append((time.perf_counter(), frame.time,
                                  clock.time_of(frame.time * clock.rate)))

        sink = Recorder()
        mic = MicrophoneSource("pulse", queue_seconds=seconds + 5)
        rec: list = []
        stop = threading.Event()

        def drain():
            while not stop.is_set():
                b = mic.read(0.1)
                if b is not None:
                    # keep only the loud parts' timing: onset capture times
                    loud = np.flatnonzero(np.abs(b.samples) > 0.05)
                    if loud.size:
                        rec.append(b.capture_time + loud[0] / mic.rate)

        mic.start()
        th = threading.Thread(target=drain, daemon=True)
        th.start()
        player = FilePlayer(path, face, device="pulse", sinks=[sink])
        sink.player = player
        player.start()
        player.wait(seconds + 30)
        player.stop()
        stop.set()
        th.join(5)
        mic.stop()
    heard = []
    for t in rec:
        if not heard or t - heard[-1] > 0.25:
            heard.append(t)
    heard = np.array(heard)
    sent = np.array(sink.sent)
    # pair each burst with the heard onset nearest to the moment its frame went out
    errs, clock_errs, paired = [], [], 0
    for o in onsets:
        k = np.searchsorted(sent[:, 1], o)
        if k >= len(sent) or heard.size == 0:
            continue
        j = int(np.argmin(np.abs(heard - sent[k, 0])))
        if abs(heard[j] - sent[k, 0]) > 0.2:
            continue
        paired += 1
        errs.append((sent[k, 0] - heard[j]) * 1e3)
        clock_errs.append((sent[k, 2] - heard[j]) * 1e3)
    errs, clock_errs = np.array(errs), np.array(clock_errs)
    print(f"4. playback sync over {seconds:g} s ({paired} of {onsets.size} bursts paired with an "
          f"onset heard within 200 ms; {len(heard)} onsets heard; {player.stats.underflows} underflows)")
    if errs.size:
        k = max(1, min(errs.size // 10, int(60 / period)))
        print(f"   frame sent - sound heard: median {np.median(errs):+.1f} ms, "
              f"|error| p95 {np.percentile(np.abs(errs), 95):.1f} ms, max |error| {np.abs(errs).max():.1f} ms")
        print(f"     of which: device clock's estimate - sound heard: median {np.median(clock_errs):+.1f} ms, "
              f"|error| p95 {np.percentile(np.abs(clock_errs), 95):.1f} ms; frames sent after their "
              f"estimated time: median {player.sync_ms.percentile(50):.1f} ms, p95 "
              f"{player.sync_ms.percentile(95):.1f} ms")
        late = np.abs(errs) > 20
        print(f"   {int(late.sum())} of {errs.size} bursts outside 20 ms")
        print(f"   drift: first {k} bursts {errs[:k].mean():+.1f} ms, last {k} bursts "
              f"{errs[-k:].mean():+.1f} ms (target: within 20 ms throughout)")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seconds", type=float, default=20.0, help="speech for the compute figure")
    ap.add_argument("--bursts", type=int, default=12, help="tone bursts for the end-to-end figure")
    ap.add_argument("--sync-seconds", type=float, default=30.0, help="length of the playback-sync file")
    ap.add_argument("--parts", default="1234", help="which parts to run, e.g. 4 (default 1234)")
    ap.add_argument("--load", type=int, default=0, metavar="N",
                    help="CPU-bound busy loops running beside parts 3 and 4 (default 0)")
    args = ap.parse_args()
    from lipmotion.face.rig import load_face

    face = load_face()
    if "1" in args.parts:
        algorithmic(face)
    if "2" in args.parts:
        compute(face, args.seconds)
    if not ("3" in args.parts or "4" in args.parts):
        return 0
    if not pulse_ready():
        print("3./4. skipped: no PulseAudio with vsink/vmic (run: source .ci/start-audio.sh)")
        return 0
    os.environ.setdefault("PULSE_SINK", "vsink")
    os.environ.setdefault("PULSE_SOURCE", "vmic")
    busy = [subprocess.Popen([sys.executable, "-c", "while True: pass"]) for _ in range(args.load)]
    if busy:
        print(f"   ({args.load} busy loops running beside parts 3 and 4, on {os.cpu_count()} cores)")
    try:
        if "3" in args.parts:
            end_to_end(face, args.bursts)
        if "4" in args.parts:
            playback_sync(face, args.sync_seconds)
    finally:
        for p in busy:
            p.kill()
            p.wait()
    return 0


if __name__ == "__main__":
    sys.exit(main())
