"""The analysis-rate resampler: lipmotion's (libsoxr HQ) against scipy's resample_poly, its former one.

Quality, from pure tones resampled 16 kHz -> 11,025 Hz (output Nyquist 5,512 Hz): the passband
gain (min and max, dB, 100-4,000 Hz), the gain at 5,000 Hz, and the worst alias (dB re the tone)
of tones 5,700-8,000 Hz, which the output cannot hold. Speed: seconds to resample 10 minutes of
noise (median of --repeats), and the import time of each in a fresh process.

    python benchmarks/resampler.py [--repeats 3]

Rates: --from (default 16,000 Hz) -> 11,025 Hz.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import time

for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(var, "1")

import numpy as np  # noqa: E402

from lipmotion.audio import resample  # noqa: E402

FROM, TO = 16000, 11025


def tone_gain_db(fn, freq: float) -> float:
    """Output power of a unit tone at ``freq`` (middle of 2 s, Hann-windowed), dB re the input."""
    n = 2 * FROM
    x = np.sin(2 * np.pi * freq * np.arange(n) / FROM)
    y = fn(x)[TO // 2: -TO // 2]
    w = np.hanning(y.size)
    return 10 * np.log10(np.sum((y * w) ** 2) / np.sum((0.707107 * w) ** 2) + 1e-30)


def quality(fn) -> dict:
    passband = [tone_gain_db(fn, f) for f in np.linspace(100, 4000, 40)]
    alias = [tone_gain_db(fn, f) for f in np.linspace(5700, 8000, 24)]
    return {"pass_min": min(passband), "pass_max": max(passband),
            "at_5000": tone_gain_db(fn, 5000.0), "alias_worst": max(alias)}


def import_seconds(statement: str) -> float:
    code = f"import time; t = time.perf_counter(); {statement}; print(time.perf_counter() - t)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    return float(out.stdout)


def main() -> int:
    global FROM
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--from", dest="rate", type=int, default=FROM, help="input rate, Hz")
    args = ap.parse_args()
    FROM = args.rate
    import soxr
    from scipy.signal import resample_poly

    up, down = TO // np.gcd(FROM, TO), FROM // np.gcd(FROM, TO)
    candidates = {
        f"lipmotion (soxr {soxr.__version__} HQ)": (lambda x: resample(x, FROM, TO), "import lipmotion.audio"),
        f"soxr {soxr.__version__} VHQ": (lambda x: soxr.resample(x, FROM, TO, quality="VHQ"), "import soxr"),
        "scipy resample_poly (before)": (lambda x: resample_poly(x, up, down), "import scipy.signal"),
    }
    noise = np.random.default_rng(0).standard_normal(600 * FROM)
    print(f"{FROM} Hz -> {TO} Hz; gains in dB; speed on 10 min of noise, median of {args.repeats}")
    print(f"{'resampler':36s} {'pass min':>8s} {'pass max':>8s} {'5 kHz':>7s} {'alias':>7s} "
          f"{'10 min s':>8s} {'import s':>8s}")
    for name, (fn, imp) in candidates.items():
        q = quality(fn)
        times = []
        for _ in range(args.repeats):
            t0 = time.perf_counter()
            fn(noise)
            times.append(time.perf_counter() - t0)
        print(f"{name:36s} {q['pass_min']:8.3f} {q['pass_max']:8.3f} {q['at_5000']:7.1f} "
              f"{q['alias_worst']:7.1f} {np.median(times):8.2f} {import_seconds(imp):8.2f}")
    print(f"{'(scipy.signal itself)':36s} {'':8s} {'':8s} {'':7s} {'':7s} {'':8s} "
          f"{import_seconds('import scipy.signal'):8.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
