"""Aligned natural speech: the recordings of Festival's Russian unit-selection voice.

What: Debian's ``festvox-ru`` package (the ``msu_ru_nsh_clunits`` voice of
Festival) ships the database its unit-selection voice was built from: 620
sentences of read Russian literary prose (``etc/txt.done.data``) spoken by
one adult male speaker, recorded at 16,000 Hz (``wav/ru_NNNN.wav``, 99.5
minutes in all), each with a phone alignment (``lab/ru_NNNN.lab``: the end
time of every phone, as festvox labels them when it builds a voice; the
labels cover the audio to within 14 ms). That is natural human speech (real
glottal source, coarticulation, speaking rate and recording conditions),
which neither the formant speech of ``tools/espeak_corpus.py`` nor the
diphone speech of ``tools/festival_corpus.py`` has, with boundaries from an
automatic alignment (expect 10-20 ms, as for the benchmark's real speech).

The phone set (``festvox/msu_ru_nsh_phoneset.scm``) is mapped to
ARPAbet-39 (``sil`` for pauses) by :data:`MSU_RU_TO_ARPABET`, by what the
lips and jaw do; an unknown phone is an error, never a guess.

Sets, fixed by the utterance number (nothing random):

* ``"dev"``: the utterances whose number is a multiple of :data:`DEV_EVERY`
  (63 utterances, 604 s): never trained on; with Festival's Italian
  speakers and its own noisy and re-channelled copies (``dev-ru-noisy``,
  ``dev-ru-channel``) it is the dev set on which ``tools/train_mapping.py``'s settings
  are chosen (``python benchmarks/accuracy.py --no-peers --dev``): natural
  speech like the benchmark's real set, which no choice ever looks at.
* ``"train"``: the other 557 utterances. The shipped model is not
  trained on them (``docs/experiments.md``): trained
  on all of them, the held-out Russian sentences scored far better (dev
  score 0.57 -> 0.79) but Festival's new Italian speakers worse (0.79 ->
  0.75), as did the benchmark's held-out voices and real speech: one
  speaker's hundred minutes fit that speaker. So the Russian dev speaker is
  a speaker the shipped model has never heard.

Nothing here reads ``../shared/speech`` (the benchmark's held-out real speech).

Licence: BSD-like (Nickolay V. Shmyrev 2005, "use and distribute without
restriction", keep the notice; ``/usr/share/doc/festvox-ru/copyright``). The
recordings are only read to train and choose the mapping; none is shipped.

Command line::

    python tools/russian_corpus.py            # what is installed: utterances, seconds, phones
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
import soundfile as sf

from lipmotion.train.corpus import Utterance

#: Where Debian's festvox-ru puts the voice database.
VOICE_DIR = Path("/usr/share/festival/voices/russian/msu_ru_nsh_clunits")
#: The Debian package to install.
PACKAGE = "festvox-ru"
#: Every DEV_EVERY-th utterance (by number) is in the dev set.
DEV_EVERY = 10

#: msu_ru phones -> ARPAbet-39. Palatalised ("soft") consonants (``pp``, ``tt``, ``mm``, ...)
#: as their plain ones: the lips do the same. Vowels: stressed ``ii`` [i] -> IY; ``yy``/``y``
#: [ɨ] (close central unrounded) -> IH; ``uu``/``u`` [u] -> UW; reduced ``ur`` -> UH (still
#: rounded); stressed ``ee`` [e]/[ɛ] and unstressed ``e`` -> EH; stressed ``oo`` [o] (rounded,
#: close-mid, a monophthong ARPAbet lacks) -> OW, as the Italian [o] of festival_corpus; ``aa``
#: -> AA; first-degree reduced ``a`` [ɐ] -> AH; second-degree reduced ``ae`` [ə] (after a hard
#: consonant) -> AX (the schwa) and ``ay`` [ɪ] (after a soft one) -> IH; ``i`` [ɪ] -> IH.
#: Affricate ``c`` [ts] -> S (the sibilant's mouth, as in festival_corpus), ``ch`` [tɕ] -> CH;
#: ``sch`` [ɕː] -> SH; velar fricative ``h``/``hh`` [x] -> HH (no lip or jaw gesture of its
#: own); trilled ``r`` -> R; ``j`` -> Y; ``pau`` -> sil.
MSU_RU_TO_ARPABET: dict[str, str] = {
    "ii": "IY", "yy": "IH", "uu": "UW", "ee": "EH", "oo": "OW", "aa": "AA",
    "a": "AH", "e": "EH", "i": "IH", "y": "IH", "u": "UW", "ae": "AX", "ay": "IH", "ur": "UH",
    "p": "P", "pp": "P", "b": "B", "bb": "B", "t": "T", "tt": "T", "d": "D", "dd": "D",
    "k": "K", "kk": "K", "g": "G", "gg": "G", "c": "S", "ch": "CH",
    "f": "F", "ff": "F", "v": "V", "vv": "V", "s": "S", "ss": "S", "z": "Z", "zz": "Z",
    "sh": "SH", "sch": "SH", "zh": "ZH", "h": "HH", "hh": "HH",
    "m": "M", "mm": "M", "n": "N", "nn": "N", "l": "L", "ll": "L", "r": "R", "rr": "R",
    "j": "Y", "pau": "sil",
}

SETS = ("train", "dev")
#: Utterance names are NAME_PREFIX + the file stem.
NAME_PREFIX = "ru_nsh_"


def available() -> bool:
    """True when the voice database (wav/ and lab/) is installed."""
    return (VOICE_DIR / "wav").is_dir() and (VOICE_DIR / "lab").is_dir()


def read_lab(path: Path, duration: float) -> list[tuple[float, float, str]]:
    """A festvox label file (``end_s 125 phone`` lines after a ``#``) -> ARPAbet phone segments.

    Segments are contiguous from 0; the last one is stretched to ``duration``
    (the labels end up to 14 ms early). Neighbouring pauses are merged.
    Raises ``ValueError`` on a phone missing from :data:`MSU_RU_TO_ARPABET`.
    """
    phones: list[tuple[float, float, str]] = []
    start = 0.0
    for line in path.read_text(encoding="ascii").splitlines():
        parts = line.split()
        if len(parts) != 3:
            continue
        end, label = float(parts[0]), parts[2]
        if label not in MSU_RU_TO_ARPABET:
            raise ValueError(f"{path}: phone {label!r} is not in MSU_RU_TO_ARPABET")
        arpa = MSU_RU_TO_ARPABET[label]
        if end <= start:
            continue
        if phones and arpa == "sil" and phones[-1][2] == "sil":
            phones[-1] = (phones[-1][0], end, "sil")
        else:
            phones.append((start, end, arpa))
        start = end
    if not phones:
        raise ValueError(f"{path}: no phones")
    s, e, lab = phones[-1]
    phones[-1] = (s, max(e, duration), lab)
    return phones


def utterance_ids(which: str = "train") -> list[str]:
    """The utterance stems of a set (``"train"`` or ``"dev"``), in order."""
    if which not in SETS:
        raise ValueError(f"unknown set {which!r}; use train or dev")
    stems = sorted(p.stem for p in (VOICE_DIR / "lab").glob("ru_*.lab"))
    is_dev = [int(s.split("_")[1]) % DEV_EVERY == 0 for s in stems]
    return [s for s, d in zip(stems, is_dev, strict=True) if d == (which == "dev")]


def wav_path(name: str) -> Path:
    """The recording of an utterance, by stem (``ru_0010``) or :func:`load_set` name (``ru_nsh_ru_0010``)."""
    return VOICE_DIR / "wav" / f"{name.removeprefix(NAME_PREFIX)}.wav"


def alignments(which: str = "train", limit: int | None = None) -> list[tuple[str, Path, list]]:
    """``(name, wav path, phones)`` of a set's utterances, without reading the audio.

    ``limit`` takes every k-th utterance so that at most ``limit`` are listed
    (spread over the whole set).
    """
    if not available():
        raise RuntimeError(f"{VOICE_DIR} not found; install the Debian package {PACKAGE}")
    ids = utterance_ids(which)
    if limit is not None and limit < len(ids):
        ids = ids[:: int(np.ceil(len(ids) / limit))][:limit]
    return [(NAME_PREFIX + stem, wav_path(stem),
             read_lab(VOICE_DIR / "lab" / f"{stem}.lab", sf.info(wav_path(stem)).duration))
            for stem in ids]


def load_set(which: str = "train", limit: int | None = None) -> list[Utterance]:
    """The recordings and phone alignments of a set (:func:`alignments`), as
    :class:`lipmotion.train.corpus.Utterance`. Samples are float32 in [-1, 1] at 16,000 Hz.
    """
    texts = _texts()
    out = []
    for name, wav, phones in alignments(which, limit):
        x, rate = sf.read(wav, dtype="float32", always_2d=False)
        out.append(Utterance(name, x, int(rate), phones, "ru:nsh",
                             texts.get(name.removeprefix(NAME_PREFIX), "")))
    return out


def _texts() -> dict[str, str]:
    path = VOICE_DIR / "etc" / "txt.done.data"
    out = {}
    if path.exists():
        for line in path.read_text(encoding="utf-8").splitlines():
            parts = line.strip().strip("()").strip().split(" ", 1)
            if len(parts) == 2:
                out[parts[0]] = parts[1].strip().strip('"')
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.parse_args(argv)
    if not available():
        print(f"not installed: apt-get install {PACKAGE}", file=sys.stderr)
        return 1
    for which in SETS:
        utts = alignments(which)  # the phones cover each recording to its end: no audio read
        secs = sum(phones[-1][1] for _, _, phones in utts)
        closures = sum(1 for _, _, phones in utts for _, _, lab in phones if lab in ("P", "B", "M"))
        print(f"{which}: {len(utts)} utterances, {secs:.0f} s, {closures} p/b/m")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
