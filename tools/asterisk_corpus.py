"""Aligned natural English speech: Asterisk's voice prompts (Allison Smith), aligned by pocketsphinx.

What: Debian's ``asterisk-core-sounds-en-g722`` package holds the English
prompts of the Asterisk telephone exchange ("Please enter your password
followed by the pound key."): 568 recordings by one woman, Allison Smith, a
US English voice talent, coded as G.722 (16,000 Hz, 50-7000 Hz wideband
speech). ``asterisk-core-sounds-en`` holds their transcripts
(``core-sounds-en.txt.gz``). Each prompt is decoded by ffmpeg (imageio-ffmpeg's) and
force-aligned to its transcript by pocketsphinx (PyPI ``pocketsphinx``, with
its own US English acoustic model and CMUdict; :class:`lipmotion.train.corpus.CorpusAligner`,
as a user's transcripts are aligned): ARPAbet phones on 10-ms frames, its ``SIL`` as ``sil``. That is natural speech (a real voice,
coarticulation, the liquids and reduced vowels of connected English), which
the formant, diphone and MBROLA sets lack, with automatic boundaries (expect
10-20 ms, as for the benchmark's real speech).

Left out: prompts whose transcript has a word missing from pocketsphinx's
dictionary, or a digit, a symbol or a bracketed note
(:data:`lipmotion.train.corpus.UNSPELT`: the prompt says "nine" or "pound" where the
transcript writes 9 or #), or that
pocketsphinx cannot align (each named by :func:`load_set`'s ``skipped``).

Nothing here reads ``../shared/speech`` (the benchmark's held-out real speech);
none of its speakers is this one.

Licence: the Asterisk core sound prompts are Creative Commons
Attribution-ShareAlike 3.0 (Digium, Inc.; voice: Allison Smith;
``/usr/share/doc/asterisk-core-sounds-en-g722/copyright``). They are only read as
``benchmarks/accuracy.py``'s dev set ``dev-en`` (on which the mapping's settings are chosen; the
shipped model is not trained on them: ``docs/experiments.md`` records why); no audio is
shipped. pocketsphinx and its models: BSD-2 (CMU).

Command line::

    python tools/asterisk_corpus.py            # what is installed: prompts aligned, seconds, phones
"""

from __future__ import annotations

import argparse
import gzip
import subprocess
import sys
from pathlib import Path

import imageio_ffmpeg
import numpy as np

# not PocketsphinxAligner.align: it ends on a 5-16-ms pause where these phones reach the end
from lipmotion.train.corpus import CorpusAligner, Utterance, spelt_words

#: Where Debian puts the G.722 prompts and the transcripts.
SOUNDS_DIR = Path("/usr/share/asterisk/sounds/en_US_f_Allison")
TRANSCRIPTS = Path("/usr/share/doc/asterisk-core-sounds-en/core-sounds-en.txt.gz")
#: The Debian packages to install.
PACKAGES = ("asterisk-core-sounds-en-g722", "asterisk-core-sounds-en")
RATE = 16000
NAME_PREFIX = "asterisk_allison:"


def available() -> bool:
    """True when the prompts, their transcripts and pocketsphinx are installed."""
    try:
        import pocketsphinx  # noqa: F401
    except ImportError:
        return False
    return SOUNDS_DIR.is_dir() and TRANSCRIPTS.is_file()


def transcripts() -> dict[str, str]:
    """Prompt name (``agent-pass``, ``digits/1``) -> its text, as the package lists them."""
    out = {}
    with gzip.open(TRANSCRIPTS, "rt", encoding="utf-8", errors="replace") as fh:
        for line in fh:
            if line.startswith(";") or ":" not in line:
                continue
            key, text = line.split(":", 1)
            if key.strip() and text.strip():
                out[key.strip()] = text.strip()
    return out


def decode(name: str) -> np.ndarray:
    """The prompt's samples (float32, -1..1, 16,000 Hz) via ffmpeg's G.722 decoder
    (imageio-ffmpeg's binary, as :mod:`lipmotion.render.video` uses)."""
    path = SOUNDS_DIR / f"{name}.g722"
    proc = subprocess.run([imageio_ffmpeg.get_ffmpeg_exe(), "-v", "error", "-f", "g722", "-i", str(path),
                           "-ar", str(RATE), "-ac", "1", "-f", "s16le", "-"],
                          capture_output=True, check=True)
    return np.frombuffer(proc.stdout, np.int16).astype(np.float32) / 32768.0


def load_set(limit: int | None = None, skipped: list | None = None) -> list[Utterance]:
    """The aligned prompts, in name order (``skipped`` collects the names left out and why)."""
    if not available():
        raise RuntimeError(
            f"the Asterisk prompts need apt-get install {' '.join(PACKAGES)} and "
            "pip install pocketsphinx")
    aligner = CorpusAligner()
    out = []
    for name, text in sorted(transcripts().items()):
        if limit is not None and len(out) >= limit:
            break
        if not (SOUNDS_DIR / f"{name}.g722").is_file():
            continue
        words = spelt_words(text)
        if words is None:
            if skipped is not None:
                skipped.append((name, "no words"))
            continue
        x = decode(name)
        phones = aligner.align(x, words)
        if phones is None:
            if skipped is not None:
                skipped.append((name, "not aligned"))
            continue
        out.append(Utterance(name=NAME_PREFIX + name, samples=x, rate=RATE, phones=phones,
                             voice="asterisk:allison", text=text))
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--limit", type=int, default=None)
    args = ap.parse_args(argv)
    skipped: list = []
    try:
        utts = load_set(args.limit, skipped)
    except RuntimeError as e:
        print(f"error: {e}", file=sys.stderr)
        return 1
    seconds = sum(u.samples.size / u.rate for u in utts)
    n_phones = sum(len(u.phones) for u in utts)
    print(f"{len(utts)} prompts aligned ({seconds:.0f} s, {n_phones} phones), {len(skipped)} left out")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
