"""Regenerate the bundled sample speech, src/lipmotion/data/sample.wav.

Uses espeak-ng from Debian (``apt-get install espeak-ng``): a few seconds of
English with open and rounded vowels, bilabial closures and pauses, so the
default job shows every part of the lip model. Run from the repo root:

    python tools/make_sample.py
"""

from __future__ import annotations

import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
import soundfile as sf

TEXT = "Hello, I am lipmotion. Watch my lips: papa, mama. Wide open, ah. Round, oo."
VOICE = "en-us+m3"
SPEED_WPM = 150
OUT = Path(__file__).resolve().parents[1] / "src" / "lipmotion" / "data" / "sample.wav"


def main() -> int:
    exe = shutil.which("espeak-ng")
    if exe is None:
        print("espeak-ng not found: apt-get install espeak-ng", file=sys.stderr)
        return 1
    with tempfile.TemporaryDirectory() as tmp:
        raw = Path(tmp) / "raw.wav"
        subprocess.run([exe, "-v", VOICE, "-s", str(SPEED_WPM), "-w", str(raw), TEXT], check=True)
        x, rate = sf.read(raw, dtype="float64")
    # half a second of silence at both ends, peak at -3 dBFS
    pad = np.zeros(int(0.5 * rate))
    x = np.concatenate([pad, x / np.max(np.abs(x)) * 10 ** (-3 / 20), pad])
    sf.write(OUT, x, rate, subtype="PCM_16")
    print(f"{OUT}: {x.size / rate:.2f} s at {rate} Hz")
    return 0


if __name__ == "__main__":
    sys.exit(main())
