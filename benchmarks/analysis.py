"""Speech-analysis speed and memory: real-time factor and peak RSS.

Prints the real-time factor (seconds of audio analysed per CPU second of the
analysing process, one core: BLAS threads are pinned to 1, and CPU time is
robust to other load on a shared machine; the wall-clock figure is printed too) of ``lipmotion.features.analyze_file`` on a 60-s clip and a
1-hour clip, and the peak resident memory of a process that analyses the
1-hour clip. Targets (issue 2): >= 2,000x real time, < 300 MB.

    python benchmarks/analysis.py [--repeats 5] [--hours 1]

The clips are real speech from ../shared/speech (or the bundled sample)
tiled to length, written as 16-bit WAV at 16 kHz to a temporary folder.
"""

from __future__ import annotations

import argparse
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(var, "1")

import numpy as np  # noqa: E402
import soundfile as sf  # noqa: E402

from lipmotion.audio import iter_blocks, sample_path  # noqa: E402
from lipmotion.features import StreamingAnalyzer, analyze_file  # noqa: E402

REPO = Path(__file__).resolve().parents[1]


def make_clip(path: Path, seconds: float, rate: int = 16000) -> None:
    """Tile real speech to ``seconds`` and write it block by block (bounded memory)."""
    sources = sorted((REPO.parent / "shared" / "speech").glob("*/*.wav")) or [sample_path()]
    pieces = []
    for src in sources:
        x, r = sf.read(src, dtype="float64", always_2d=True)
        x = x.mean(axis=1)
        if r != rate:
            from lipmotion.audio import resample

            x = resample(x, r, rate)
        pieces.append(x)
    speech = np.concatenate(pieces)
    total = int(seconds * rate)
    with sf.SoundFile(path, "w", rate, 1, "PCM_16") as f:
        written = 0
        while written < total:
            n = min(speech.size, total - written)
            f.write(speech[:n])
            written += n


def child(path: str) -> None:
    t0 = time.process_time()
    feats = analyze_file(path)
    dt = time.process_time() - t0
    peak_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(f"{feats.duration:.3f} {dt:.6f} {peak_mb:.1f} {feats.n_frames}")


def run_child(path: Path) -> tuple[float, float, float, int]:
    out = subprocess.run(
        [sys.executable, __file__, "--child", str(path)], capture_output=True, text=True, check=True
    ).stdout.split()
    return float(out[0]), float(out[1]), float(out[2]), int(out[3])


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--repeats", type=int, default=5, help="runs of the 60-s clip (median)")
    ap.add_argument("--hours", type=float, default=1.0, help="length of the long clip")
    ap.add_argument("--child", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.child:
        child(args.child)
        return 0
    with tempfile.TemporaryDirectory() as tmp:
        short, long = Path(tmp) / "60s.wav", Path(tmp) / "long.wav"
        make_clip(short, 60.0)
        make_clip(long, args.hours * 3600.0)
        # the paper's analysis alone, on 11,025 Hz samples already in memory (30-s blocks)
        x = np.concatenate(list(iter_blocks(short)))
        core = []
        for _ in range(args.repeats):
            c0 = time.process_time()
            analyzer = StreamingAnalyzer()
            for i in range(0, x.size, 30 * 11025):
                analyzer.push(x[i : i + 30 * 11025])
            analyzer.flush()
            core.append(x.size / 11025 / (time.process_time() - c0))
        rtfs, wall_rtfs = [], []
        for _ in range(args.repeats):
            t0, c0 = time.perf_counter(), time.process_time()
            feats = analyze_file(short)
            rtfs.append(feats.duration / (time.process_time() - c0))
            wall_rtfs.append(feats.duration / (time.perf_counter() - t0))
        dur, dt, peak, frames = run_child(long)
        print("lipmotion speech analysis (11,025 Hz, 256-sample Hamming, 100 frames/s, LPC 12)")
        print(f"  analysis of 11,025 Hz samples (framing, energy, LPC, LPCC), 60 s: median "
              f"{np.median(core):.0f}x real time over {args.repeats} runs")
        print("  end to end from a 16-kHz WAV (decode, resample_poly to 11,025 Hz, analysis):")
        print(f"  60-s clip:   median {np.median(rtfs):8.0f}x real time over {args.repeats} runs "
              f"(min {min(rtfs):.0f}x, max {max(rtfs):.0f}x; wall clock median "
              f"{np.median(wall_rtfs):.0f}x)")
        print(f"  {dur / 3600:.2f}-h clip: {dur / dt:8.0f}x real time ({dt:.1f} CPU s for {frames} frames)")
        print(f"  {dur / 3600:.2f}-h clip: peak RSS {peak:.0f} MB (whole process)")
        print("  targets: >= 2000x real time, < 300 MB")
    return 0


if __name__ == "__main__":
    sys.exit(main())
