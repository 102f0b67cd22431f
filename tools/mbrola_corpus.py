"""Aligned speech of MBROLA voices (recorded human diphones), spoken through espeak-ng.

What: MBROLA voices are diphone databases cut from one person's recordings and
resynthesised by MBR-PSOLA at the prosody espeak-ng asks for (its ``mb-*``
voices: espeak-ng does the text analysis, durations and pitch; MBROLA the
waveform). libespeak-ng reports their phonemes with audio positions like its
own voices, but late; :meth:`espeak_corpus.Espeak.synthesize` puts them on the
audio's timeline (espeak-ng's ``--pho`` input to MBROLA, which the audio follows,
checked per utterance). Labels are espeak-ng phoneme mnemonics, as in
``tools/espeak_corpus.py``.

Why: recorded diphones carry the spectra of real voices (glottal source,
breathiness, natural liquids and glides) that espeak-ng's formant synthesis
lacks, with synthesizer-known boundaries, like the Festival voices of
``tools/festival_corpus.py``; and they add speakers the Festival voices lack,
women above all: an American English woman (us1), a German (de1), a French
(fr4), a Swedish (sw2) and a Hungarian (hu1) one.
Training material only (``tools/train_mapping.py``): nothing here is shipped.

Voices (Debian bookworm: ``mbrola`` from ``contrib``, ``mbrola-<voice>`` from ``non-free``, e.g.
``apt-get install mbrola mbrola-us1``; espeak-ng's ``mb-*`` voice files come with
``espeak-ng-data``). Left out: the Spanish es1/es3 (espeak-ng's Spanish asks them
for diphones they lack, ``e/-n unknown, replaced with _-_``, so they speak with
gaps); the Italian ones (Italian is the dev set's language); the Dutch ones (Dutch
is the synthetic test set's unseen language); the Portuguese and Romanian ones
(espeak-ng's ``y`` is their unrounded central vowel, a rounded [y] in the phone
table); Polish (its events carry a bare ``;``); Turkish (espeak-ng asks tr1 and tr2 for
diphones they lack, ``n-&``, ``L/-d``, in 8 of 12 sentences). Where a voice lacks a diphone
of one sentence (us3 has no ``d-O2``), that sentence is left out (:func:`synthesize_set`).

=========  ========  ==========  =========================================
voice      language  speaker     texts
=========  ========  ==========  =========================================
``us1``    en-us     woman       :func:`festival_corpus.english_texts` (56)
``us2``    en-us     man         the same
``us3``    en-us     man         the same
``en1``    en (GB)   man         the same
``de1``    de        woman       ``espeak_corpus.TRAIN_TEXTS["de"]`` (6), twice
``de2``    de        man         the same
``fr1``    fr        man         ``TRAIN_TEXTS["fr"]`` (5), twice
``fr4``    fr        woman       the same
``cz2``    cs        man         :data:`festival_corpus.CZECH_TEXTS` (40)
``sw1``    sv        man         :data:`SWEDISH_TEXTS` (6), twice
``sw2``    sv        woman       the same
``hu1``    hu        woman       :data:`HUNGARIAN_TEXTS` (6), twice
``gr2``    el        man         :data:`GREEK_TEXTS` (6), twice
=========  ========  ==========  =========================================

Rates and pitches are taken in turn from espeak_corpus's ``EXTRA_RATES`` and
``EXTRA_PITCHES``; then :func:`espeak_corpus.recording_conditions` (pauses, level,
noise floor), as for the other corpora. Deterministic: a rerun makes the same set.

Licences: MBROLA (the synthesizer) is AGPL-3+. The voice databases may be used only
to synthesize speech with the MBROLA program, and may not be sold or incorporated into
a product that is sold without their owner's permission (us1's terms; each voice's in
``/usr/share/doc/mbrola-<voice>/copyright``). Neither a database nor audio made from
one is shipped: the audio trains the mapping, and only the trained network's weights
ship.

Command line::

    python tools/mbrola_corpus.py --out /tmp/mbrola_train
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import espeak_corpus
import festival_corpus

from lipmotion.train.corpus import Utterance

SWEDISH_TEXTS: tuple[str, ...] = (
    "Mamma och pappa bor i ett rött hus vid sjön.",
    "Båten flyter långsamt över det blå vattnet.",
    "Bobby köper bröd och mjölk på morgonen.",
    "Vi plockar blåbär i skogen bakom byn.",
    "Mormor bakar en stor kaka till kalaset.",
    "Pojken sparkar bollen mot muren.",
)
HUNGARIAN_TEXTS: tuple[str, ...] = (
    "A macska a puha párnán alszik.",
    "Péter minden reggel kávét iszik.",
    "Anya meleg levest főz ebédre.",
    "A piros labda a bokor mögé gurult.",
    "Holnap busszal megyünk a múzeumba.",
    "Bori bácsi almát és körtét vett a piacon.",
)
GREEK_TEXTS: tuple[str, ...] = (
    "Η μητέρα μου φτιάχνει ψωμί κάθε πρωί.",
    "Το μπλε καράβι πλέει αργά στη θάλασσα.",
    "Ο παππούς πίνει καφέ στο μπαλκόνι.",
    "Τα παιδιά παίζουν μπάλα στο πάρκο.",
    "Θέλω ένα ποτήρι νερό, παρακαλώ.",
    "Η Μαρία αγόρασε μήλα και πορτοκάλια.",
)


def _twice(texts: tuple[str, ...]):
    return lambda: texts + texts


#: (espeak-ng language, voices, texts) groups, spoken in this order.
GROUPS: tuple[tuple[str, tuple[str, ...], object], ...] = (
    ("en-us", ("us1", "us2", "us3"), festival_corpus.english_texts),
    ("en", ("en1",), festival_corpus.english_texts),
    ("de", ("de1", "de2"), _twice(espeak_corpus.TRAIN_TEXTS["de"])),
    ("fr", ("fr1", "fr4"), _twice(espeak_corpus.TRAIN_TEXTS["fr"])),
    ("cs", ("cz2",), festival_corpus.czech_texts),
    ("sv", ("sw1", "sw2"), _twice(SWEDISH_TEXTS)),
    ("hu", ("hu1",), _twice(HUNGARIAN_TEXTS)),
    ("el", ("gr2",), _twice(GREEK_TEXTS)),
)
VOICES: tuple[str, ...] = tuple(v for _, voices, _ in GROUPS for v in voices)
#: Where the voice databases live (Debian's mbrola-<voice> packages).
VOICE_DIR = Path(espeak_corpus.MBROLA_DIR)


def installed() -> tuple[str, ...]:
    """The voices of :data:`VOICES` whose MBROLA database is installed."""
    return tuple(v for v in VOICES if (VOICE_DIR / v / v).is_file())


def corpus() -> list[tuple[str, str, str, int, int]]:
    """(name, espeak-ng voice, text, rate_wpm, pitch) of every utterance, in order."""
    out = []
    k = 0
    for _lang, voices, texts in GROUPS:
        for voice in voices:
            for j, text in enumerate(texts()):
                out.append((f"mb-{voice}_{j:02d}", f"mb-{voice}", text,
                            espeak_corpus.EXTRA_RATES[k % len(espeak_corpus.EXTRA_RATES)],
                            espeak_corpus.EXTRA_PITCHES[k % len(espeak_corpus.EXTRA_PITCHES)]))
                k += 1
    return out


def synthesize_set() -> list[Utterance]:
    """Every utterance of :func:`corpus`, aligned, through recording_conditions.

    An utterance is left out, and named on stderr, when its voice lacks one of its
    diphones (MBROLA would speak silence there: us3 has no ``d-O2``) or its phoneme
    events cannot be put on MBROLA's timeline (where espeak-ng's MBROLA translation adds
    a phone of its own duration, as Hungarian ``n^`` -> ``n j``, the later events run early).
    Raises RuntimeError naming the packages when a voice is not installed.
    """
    missing = sorted(set(VOICES) - set(installed()))
    if missing:
        raise RuntimeError("MBROLA voices missing: apt-get install mbrola "
                           + " ".join(f"mbrola-{v}" for v in missing)
                           + " (Debian contrib and non-free)")
    es = espeak_corpus.Espeak()
    utts, refused = [], []
    for index, (name, voice, text, wpm, pitch) in enumerate(corpus()):
        try:
            samples, rate, phones = es.synthesize(text, voice=voice, rate_wpm=wpm, pitch=pitch)
        except ValueError:
            refused.append(name)
            continue
        utts.append(espeak_corpus.recorded_utterance(name, samples, rate, phones, voice, text,
                                                     7000 + index))
    if refused:
        print(f"mbrola_corpus: {len(refused)} of {len(refused) + len(utts)} utterances left out, "
              f"a diphone missing or their phoneme events off MBROLA's timeline: {' '.join(refused)}", file=sys.stderr)
    return utts


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", required=True, type=Path, help="output folder")
    args = ap.parse_args(argv)
    utts = synthesize_set()
    espeak_corpus.write_utterances(utts, args.out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
