"""Speech-analysis speed and memory: real-time factor and peak RSS.

Prints the real-time factor (seconds of audio analysed per CPU second of the
analysing process, one core: BLAS threads are pinned to 1, and CPU time is
robust to other load on a shared machine; the wall-clock figure is printed
too) of ``lipmotion.features.analyze_file`` on a 60-s clip and a 1-hour clip,
and the peak resident memory of a process that analyses the 1-hour clip: for
WAV files at the analysis rate (11,025 Hz: decoding + analysis) and at 16 kHz
(decoding + resampling + analysis). The 60-s clip is analysed both as the mapping needs
it (the default, with each frame's voicing) and as the paper's analysis alone
(``voicing=False``), interleaved in one run. Targets (issue 2, the paper's analysis):
>= 2,000x real time, < 300 MB.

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

from lipmotion.audio import sample_path  # noqa: E402
from lipmotion.features import analyze_file  # noqa: E402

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
    print("lipmotion speech analysis (11,025 Hz, 256-sample Hamming, 100 frames/s, LPC 12)")
    print("real-time factor = seconds of audio per CPU second, one core")
    with tempfile.TemporaryDirectory() as tmp:
        for rate, what in ((11025, "decode + analysis"), (16000, "decode + resample + analysis")):
            short, long = Path(tmp) / f"60s_{rate}.wav", Path(tmp) / f"long_{rate}.wav"
            make_clip(short, 60.0, rate)
            make_clip(long, args.hours * 3600.0, rate)
            rtfs, wall_rtfs, paper = [], [], []
            for _ in range(args.repeats):
                t0, c0 = time.perf_counter(), time.process_time()
                feats = analyze_file(short)
                rtfs.append(feats.duration / (time.process_time() - c0))
                wall_rtfs.append(feats.duration / (time.perf_counter() - t0))
                c0 = time.process_time()
                feats = analyze_file(short, voicing=False)
                paper.append(feats.duration / (time.process_time() - c0))
            dur, dt, peak, frames = run_child(long)
            long.unlink()
            print(f"{rate}-Hz WAV ({what}):")
            print(f"  60-s clip:   median {np.median(rtfs):6.0f}x over {args.repeats} runs "
                  f"(min {min(rtfs):.0f}x, max {max(rtfs):.0f}x; wall clock median "
                  f"{np.median(wall_rtfs):.0f}x); the paper's analysis alone (voicing=False): "
                  f"median {np.median(paper):.0f}x (min {min(paper):.0f}x, max {max(paper):.0f}x)")
            print(f"  {dur / 3600:.2f}-h clip: {dur / dt:6.0f}x ({dt:.1f} CPU s for {frames} frames), "
                  f"peak RSS {peak:.0f} MB (whole process)")
    print("targets (the paper's analysis): >= 2000x real time, < 300 MB")
    return 0


if __name__ == "__main__":
    sys.exit(main())
