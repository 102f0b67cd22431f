"""Aligned speech made of recorded human diphones (Festival): audio plus phone timings.

What: the Festival speech synthesizer, run in batch mode, speaks sentences with
its residual-excited LPC *diphone* voices, which concatenate diphones cut from
recordings of real people (the voices' own recordings, resynthesised at the
predicted durations and pitch). Festival knows the exact time of every segment
it synthesises (its ``Segment`` relation): those end times become the phone
alignment, mapped from each voice's phone set to ARPAbet-39 (``sil`` for
pauses) by the explicit tables below (:data:`RADIO_TO_ARPABET`,
:data:`ITALIAN_TO_ARPABET`); an unknown phone is an error, never a guess.

Why: espeak-ng's formant speech (``tools/espeak_corpus.py``) alone trains
a mapping that does much worse on real recordings. Real voices have glottal source, breathiness and
spectra formant synthesis lacks; diphone speech carries the spectra of real
human recordings while keeping exact, synthesizer-known boundaries (unlike a
forced alignment of recordings). It is training material only: nothing here
reads ``../shared/speech`` (the held-out real speech of the benchmark).

Voices (Debian packages; ``apt-get install festival`` plus these):

========  ======================  ========  ========  =====================================
voice     package                 language  speaker   phone set -> table
========  ======================  ========  ========  =====================================
``kal``   ``festvox-kallpc16k``   en (US)   male      radio -> :data:`RADIO_TO_ARPABET`
``ked``   ``festvox-kdlpc16k``    en (US)   male      radio -> :data:`RADIO_TO_ARPABET`
``pc``    ``festvox-itapc16k``    it        male      italian -> :data:`ITALIAN_TO_ARPABET`
``lp``    ``festvox-italp16k``    it        female    italian -> :data:`ITALIAN_TO_ARPABET`
========  ======================  ========  ========  =====================================

(``festvox-rablpc16k``, the British mrpa voice, is not in Debian bookworm;
``festvox-us-slt-hts`` is deliberately NOT used: it is built from CMU ARCTIC
slt, a speaker of the benchmark's real test set.)

Licences: Festival and the kal/ked voices are CSTR Edinburgh / CMU
(Black & Lenzo) BSD-like licences ("use and distribute without restriction",
keep the notice; see ``/usr/share/doc/festvox-kallpc16k/copyright``); the
Italian voices (IFM, ISTC-SPFD CNR / ITC-irst) are GPL-2+. Generated audio is
only used to train the mapping (``tools/train_mapping.py``: the English
*train* set) and to choose its settings (the Italian *train-it* set, never
trained on, is the dev set); none of it is shipped.

Variation, deterministic per utterance: speaking rate (``Duration_Stretch``,
:data:`STRETCHES`) and pitch (:data:`F0_SCALES`, :data:`F0_RANGES`). Pitch is
set by rescaling the voice's predicted F0 targets, ``f0' = k * (m + r * (f0 -
m))`` with ``m`` the utterance's mean target, in an ``after_analysis_hooks``
function run just before waveform synthesis: for kal/ked this is exactly a
change of their ``int_lr_params`` ``target_f0_mean`` (x k) and
``target_f0_std`` (x k r), and it works as well for the Italian voices, whose
intonation is rule-based and has no such parameters. Then
:func:`espeak_corpus.recording_conditions` (pauses, level, noise floor) and
the same phone shift as espeak_corpus.

Texts: English = espeak_corpus's English *training* texts (``en-us`` and
``en`` of ``TRAIN_TEXTS``, never ``TEST_TEXTS``) plus :data:`EXTRA_EN_TEXTS`
(rich in p/b/m, rounded o/u/w and open vowels); Italian = ``TRAIN_TEXTS["it"]``
plus :data:`EXTRA_IT_TEXTS`.

Command line::

    python tools/festival_corpus.py --set train --out /tmp/fest_train
    python tools/festival_corpus.py --say "papa made a map" --voice ked --out /tmp/pm

writes ``<name>.wav`` (16-bit mono, 16,000 Hz), ``<name>.phones`` (``start_s
end_s LABEL``, ARPAbet-39, ``sil`` for pauses) and ``manifest.tsv``. About 200x
faster than real time (one festival process for a whole set: the English
*train* set, 112 utterances, 419 s with the added pauses, takes ~2 s).

Used in training (experiment, espeak train + train-extra + this *train* set,
each with 2 recording-condition variants), the real-speech figures of
``benchmarks/accuracy.py`` rose from r_open 0.70 / r_open_sp 0.59 (shipped)
to 0.73-0.74 / 0.63-0.65 (two seeds); the held-out espeak voices lost a
little (r_open 0.87 -> 0.86, closures 0.93 -> 0.82-0.87).
"""

from __future__ import annotations

import argparse
import shutil
import subprocess
import sys
import tempfile
import wave
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.signal import butter, sosfiltfilt

sys.path.insert(0, str(Path(__file__).resolve().parent))

import espeak_corpus  # noqa: E402
from espeak_corpus import Utterance  # noqa: E402

# --- phone sets -> ARPAbet-39 ---------------------------------------------------------------
#: Festival's ``radio`` phone set (kal, ked; CMU lexicon) -> ARPAbet-39. Reductions: schwa
#: ``ax`` -> AH and ``axr`` -> ER (as ARPAbet-39 / CMUdict); flap ``dx`` -> D; syllabic
#: ``el``/``em``/``en`` -> L/M/N; ``nx`` -> N; voiced ``hv`` -> HH; ``pau``, ``h#``, ``brth``
#: (breath) -> sil.
RADIO_TO_ARPABET: dict[str, str] = {
    "aa": "AA", "ae": "AE", "ah": "AH", "ao": "AO", "aw": "AW", "ax": "AH", "axr": "ER",
    "ay": "AY", "eh": "EH", "er": "ER", "ey": "EY", "ih": "IH", "iy": "IY", "ow": "OW",
    "oy": "OY", "uh": "UH", "uw": "UW",
    "b": "B", "ch": "CH", "d": "D", "dh": "DH", "dx": "D", "el": "L", "em": "M", "en": "N",
    "f": "F", "g": "G", "hh": "HH", "hv": "HH", "jh": "JH", "k": "K", "l": "L", "m": "M",
    "n": "N", "nx": "N", "ng": "NG", "p": "P", "r": "R", "s": "S", "sh": "SH", "t": "T",
    "th": "TH", "v": "V", "w": "W", "y": "Y", "z": "Z", "zh": "ZH",
    "pau": "sil", "h#": "sil", "brth": "sil",
}

#: Festival's ``italian`` phone set (pc, lp; IFM) -> ARPAbet-39. Stressed vowels (``a1``)
#: as unstressed. ARPAbet-39 has no monophthong [e] or [o]: close-mid ``e`` -> EY and ``o``
#: -> OW (their mouth targets average close to [e], [o]; ``o`` -> OW as in
#: shared/speech/phone_map_to_arpabet.tsv), open-mid ``E`` -> EH, ``O`` -> AO. Affricates
#: ``ts``/``dz`` -> S/Z (ARPAbet has no [ts]; the mouth is that of the sibilant),
#: ``tS``/``dZ`` -> CH/JH; palatal ``J`` [ɲ] -> N, ``L`` [ʎ] -> L; labiodental nasal
#: ``nf`` [ɱ] -> V (lower lip to the teeth, no lip closure: NOT M); trill ``r`` -> R;
#: ``#`` -> sil.
ITALIAN_TO_ARPABET: dict[str, str] = {
    "i": "IY", "e": "EY", "E": "EH", "a": "AA", "o": "OW", "O": "AO", "u": "UW",
    "j": "Y", "w": "W",
    "p": "P", "t": "T", "k": "K", "b": "B", "d": "D", "g": "G",
    "f": "F", "s": "S", "S": "SH", "v": "V", "z": "Z", "Z": "ZH",
    "ts": "S", "tS": "CH", "dz": "Z", "dZ": "JH",
    "m": "M", "n": "N", "J": "N", "ng": "NG", "nf": "V",
    "l": "L", "L": "L", "r": "R",
    "#": "sil",
}
ITALIAN_TO_ARPABET.update({v + "1": ITALIAN_TO_ARPABET[v] for v in "ieEaoOu"})


@dataclass(frozen=True)
class FestivalVoice:
    """One Festival voice: its select command, language, phone table and package."""

    key: str
    select: str
    language: str
    table: dict
    package: str
    speaker: str


VOICES: dict[str, FestivalVoice] = {
    "kal": FestivalVoice("kal", "voice_kal_diphone", "en", RADIO_TO_ARPABET,
                         "festvox-kallpc16k", "male, US"),
    "ked": FestivalVoice("ked", "voice_ked_diphone", "en", RADIO_TO_ARPABET,
                         "festvox-kdlpc16k", "male, US"),
    "pc": FestivalVoice("pc", "voice_pc_diphone", "it", ITALIAN_TO_ARPABET,
                        "festvox-itapc16k", "male, Italian"),
    "lp": FestivalVoice("lp", "voice_lp_diphone", "it", ITALIAN_TO_ARPABET,
                        "festvox-italp16k", "female, Italian"),
}
EN_VOICES: tuple[str, ...] = ("kal", "ked")
IT_VOICES: tuple[str, ...] = ("pc", "lp")

#: Duration_Stretch values cycled through (1 = the voice's own timing; kal/ked default 1.1).
STRETCHES: tuple[float, ...] = (0.85, 1.0, 1.15, 1.3, 0.95)
#: Pitch: factor on the mean F0 and on the F0 excursions (see the module docstring).
F0_SCALES: tuple[float, ...] = (1.0, 1.25, 0.9, 1.5, 1.1)
F0_RANGES: tuple[float, ...] = (1.0, 1.4, 0.7, 1.2)
#: F0 factors of the female voice (already ~210 Hz).
F0_SCALES_HIGH: tuple[float, ...] = (1.0, 0.85, 1.1, 0.95)

EXTRA_EN_TEXTS: tuple[str, ...] = (
    "Pam and Bill moved the pump to the barn.",
    "The baby put both paws in the bubbles.",
    "Mom made me a plump apple pie.",
    "Poppy hopes to buy more paper bags.",
    "Beware of the bumpy path by the swamp.",
    "Who took my blue shoes to school?",
    "Ruth would go to the zoo on Tuesday.",
    "The old woman wove a wool rope.",
    "Owen showed us a golden robe.",
    "Tom saw a large dog on the lawn.",
    "Father wants a cup of hot cocoa.",
    "Bart parked the car far from the dock.",
    "I got a box of warm bread rolls.",
    "What a lovely summer morning.",
    "Put the map back above the lamp.",
    "Mabel and Jimmy swam home from the bay.",
    "A bumblebee hummed among the plum blossoms.",
    "Pour some more water into the bowl.",
    "Paula walked to the park with her puppy.",
    "The brave pilot flew over the broad ocean.",
    "My boss will pay for lunch on Monday.",
    "Ten hungry wolves roamed through the moor.",
    "Open wide and say ah for the doctor.",
    "You should hop on the bus at the top of the hill.",
    "Grandpa found a shiny brass trumpet.",
    "Ellen and Paul both moved to Bombay.",
    "We wrapped the gift in purple paper.",
    "The moon rose above the misty bay.",
    "How about a bowl of oatmeal with bananas?",
    "Bubba mopped the floor in the boathouse.",
    "Boil the potatoes, then mash them with butter.",
    "Obey the rules or you will lose the game.",
    "Mike kept a pet mouse in a small box.",
    "The cowboy rode a pony across the hot plain.",
    "Blow out the candles and make a wish.",
    "Please pass me the pepper and the mustard.",
    "The army marched past the palm trees.",
    "Why do you whisper when you are happy?",
    "Hmm, perhaps we can meet by the pump at about nine.",
    "Lots of people sang the old song all summer.",
)

EXTRA_IT_TEXTS: tuple[str, ...] = (
    "Il babbo compra un po di pane e burro.",
    "Mio nonno beve il vino buono.",
    "La mamma porta il bambino al mare.",
    "Paolo ama la musica e il ballo.",
    "Una bella bambola blu sul tavolo.",
    "Il lupo ululava sotto la luna piena.",
    "Oggi piove molto sul monte.",
    "Bruno mangia una pera matura.",
    "Il sole brilla sopra le onde del mare.",
    "Porta la borsa piena di patate.",
    "Il pompiere ha spento il fuoco.",
    "Amo passeggiare nel bosco in autunno.",
    "La nave parte dal porto di Bari.",
    "Ho bevuto un bicchiere di latte caldo.",
    "Marco e Anna vanno in montagna.",
)

#: Seed offsets of recording_conditions, away from espeak_corpus's (0, 500, 1000 + index).
_SEED_OFFSET = {"train": 3000, "train-it": 4000}
#: How many (voice, rate, pitch) renditions of each text.
PER_TEXT = 2


@dataclass(frozen=True)
class Request:
    """One utterance to synthesise: file stem, voice key, text and prosody settings."""

    name: str
    voice: str
    text: str
    stretch: float = 1.0
    f0_scale: float = 1.0
    f0_range: float = 1.0


def english_texts() -> tuple[str, ...]:
    """espeak_corpus's English training texts (en-us, en) plus :data:`EXTRA_EN_TEXTS`."""
    t = espeak_corpus.TRAIN_TEXTS
    return tuple(t["en-us"]) + tuple(t["en"]) + EXTRA_EN_TEXTS


def italian_texts() -> tuple[str, ...]:
    return tuple(espeak_corpus.TRAIN_TEXTS["it"]) + EXTRA_IT_TEXTS


def corpus(which: str = "train") -> list[Request]:
    """The utterances of a set: ``"train"`` (English, kal + ked) or ``"train-it"`` (Italian).

    Each text is spoken :data:`PER_TEXT` times, alternating voices, with rate and
    pitch cycled through :data:`STRETCHES`, :data:`F0_SCALES` and :data:`F0_RANGES`.
    """
    if which == "train":
        voices, texts, lang = EN_VOICES, english_texts(), "en"
    elif which == "train-it":
        voices, texts, lang = IT_VOICES, italian_texts(), "it"
    else:
        raise ValueError(f"unknown set {which!r}; use train or train-it")
    out = []
    k = 0
    for j, text in enumerate(texts):
        for r in range(PER_TEXT):
            v = voices[(j + r) % len(voices)]
            scales = F0_SCALES_HIGH if VOICES[v].speaker.startswith("female") else F0_SCALES
            out.append(Request(f"fest_{lang}_{v}_{j:02d}_{r}", v, text,
                               STRETCHES[k % len(STRETCHES)], scales[k % len(scales)],
                               F0_RANGES[k % len(F0_RANGES)]))
            k += 1
    return out


# --- running festival -----------------------------------------------------------------------
_PRELUDE = r"""
(defvar lm_f0_factor 1.0)
(defvar lm_f0_range 1.0)
(define (lm_scale_f0 utt)
  "Rescale every F0 target about the utterance mean: f0' = k (m + r (f0 - m))."
  (let ((pts (apply append (mapcar item.daughters (utt.relation.items utt 'Target))))
        (sum 0) (n 0) (mean 0))
    (mapcar (lambda (p) (set! sum (+ sum (item.feat p "f0"))) (set! n (+ n 1))) pts)
    (set! mean (if (> n 0) (/ sum n) 0))
    (mapcar (lambda (p)
              (item.set_feat p "f0" (* lm_f0_factor
                                       (+ mean (* lm_f0_range (- (item.feat p "f0") mean))))))
            pts)
    utt))
(define (lm_say text stretch factor range wav segs)
  (Parameter.set 'Duration_Stretch stretch)
  (set! lm_f0_factor factor)
  (set! lm_f0_range range)
  (set! after_analysis_hooks (list lm_scale_f0))
  (let ((utt (utt.synth (eval (list 'Utterance 'Text text)))) (fd (fopen segs "w")))
    (utt.save.wave utt wav 'riff)
    (mapcar (lambda (s) (format fd "%f %s\n" (item.feat s "end") (item.name s)))
            (utt.relation.items utt 'Segment))
    (fclose fd)
    (format t "done %s\n" wav)))
"""


def _scheme_string(s: str) -> str:
    return '"' + s.replace("\\", "\\\\").replace('"', '\\"') + '"'


def festival_available() -> bool:
    """True if the ``festival`` program is on PATH."""
    return shutil.which("festival") is not None


def _festival() -> str:
    exe = shutil.which("festival")
    if exe is None:
        raise RuntimeError("festival not found; install the Debian packages festival "
                           + " ".join(v.package for v in VOICES.values()))
    return exe


def installed_voices() -> tuple[str, ...]:
    """Keys of :data:`VOICES` that festival can load here (empty without festival)."""
    if not festival_available():
        return ()
    proc = subprocess.run([_festival(), "--batch", "(print (voice.list))"], capture_output=True,
                          text=True, timeout=60)
    names = set(proc.stdout.replace("(", " ").replace(")", " ").split())
    return tuple(k for k, v in VOICES.items() if v.select.removeprefix("voice_") in names)


def to_arpabet(voice: str, label: str) -> str:
    """ARPAbet-39 label (or ``sil``) of a phone of ``voice``'s phone set; unknown -> ValueError."""
    table = VOICES[voice].table
    if label not in table:
        raise ValueError(f"festival voice {voice!r} produced phone {label!r}, which is not in "
                         f"its table; add it to tools/festival_corpus.py")
    return table[label]


def segments_to_phones(ends: list[tuple[float, str]], duration: float,
                       voice: str) -> list[tuple[float, float, str]]:
    """Festival Segment (end_s, phone) items -> contiguous ARPAbet phones over [0, duration].

    Each segment starts where the previous one ends (the first at 0); ends are
    clipped to the audio, empty segments dropped, neighbours with the same label
    merged (pauses; Italian geminates, which festival gives as two segments), and
    the audio after the last segment is ``sil``.
    """
    phones: list[tuple[float, float, str]] = []
    start = 0.0
    for end, label in ends:
        lab = to_arpabet(voice, label)
        end = min(float(end), duration)
        if end <= start:
            continue
        if phones and lab == phones[-1][2]:
            phones[-1] = (phones[-1][0], end, lab)
        else:
            phones.append((start, end, lab))
        start = end
    if start < duration:
        if phones and phones[-1][2] == "sil":
            phones[-1] = (phones[-1][0], duration, "sil")
        else:
            phones.append((start, duration, "sil"))
    return phones


def _read_wav(path: Path) -> tuple[np.ndarray, int]:
    with wave.open(str(path), "rb") as w:
        if w.getsampwidth() != 2 or w.getnchannels() != 1:
            raise RuntimeError(f"{path}: expected 16-bit mono from festival")
        pcm = np.frombuffer(w.readframes(w.getnframes()), "<i2")
        return pcm.astype(np.float32) / 32768.0, int(w.getframerate())


#: High-pass corner applied to festival's output, Hz: removes the slowly drifting DC offset
#: (about -50 dBFS) of the LPC resynthesis; zero-phase, so the timing is unchanged.
HIGHPASS_HZ = 20.0


def synthesize(requests: list[Request], timeout_s: float = 600.0
               ) -> list[tuple[np.ndarray, int, list[tuple[float, float, str]]]]:
    """Speak every request in ONE festival process.

    Returns, per request, (samples float32 [n] in [-1, 1], rate Hz, phones):
    phones are contiguous ``(start_s, end_s, ARPAbet-39 label)`` from 0 to the end
    of the (raw, unpadded) audio, ``sil`` for pauses. The audio is high-passed at
    :data:`HIGHPASS_HZ` (zero phase).
    """
    exe = _festival()
    have = installed_voices()
    missing = sorted({rq.voice for rq in requests if rq.voice in VOICES and rq.voice not in have})
    if missing:
        raise RuntimeError("festival voices not installed: " + ", ".join(
            f"{k} (Debian package {VOICES[k].package})" for k in missing))
    with tempfile.TemporaryDirectory(prefix="lipmotion-festival-") as tmp:
        tmpd = Path(tmp)
        lines = [_PRELUDE]
        current = None
        for i, rq in enumerate(requests):
            if rq.voice not in VOICES:
                raise ValueError(f"unknown festival voice {rq.voice!r}; use one of {list(VOICES)}")
            if rq.voice != current:
                lines.append(f"({VOICES[rq.voice].select})")
                current = rq.voice
            lines.append(f"(lm_say {_scheme_string(rq.text)} {rq.stretch:.4f} {rq.f0_scale:.4f} "
                         f"{rq.f0_range:.4f} \"{tmpd / f'{i}.wav'}\" \"{tmpd / f'{i}.segs'}\")")
        script = tmpd / "batch.scm"
        script.write_text("\n".join(lines) + "\n", encoding="latin-1")
        proc = subprocess.run([exe, "--batch", str(script)], capture_output=True, text=True,
                              timeout=timeout_s)
        out = []
        for i, rq in enumerate(requests):
            wav, segs = tmpd / f"{i}.wav", tmpd / f"{i}.segs"
            if not (wav.exists() and segs.exists()):
                raise RuntimeError(f"festival failed on {rq.name!r} ({rq.voice}: {rq.text!r}), "
                                   f"exit {proc.returncode}: {(proc.stderr or proc.stdout)[-800:]}")
            samples, rate = _read_wav(wav)
            sos = butter(2, HIGHPASS_HZ, "highpass", fs=rate, output="sos")
            samples = np.clip(sosfiltfilt(sos, samples), -1.0, 1.0).astype(np.float32)
            ends = []
            for line in segs.read_text(encoding="latin-1").splitlines():
                parts = line.split()
                if len(parts) == 2:
                    ends.append((float(parts[0]), parts[1]))
            out.append((samples, rate, segments_to_phones(ends, samples.size / rate, rq.voice)))
    return out


def synthesize_set(which: str = "train") -> list[Utterance]:
    """Synthesize every utterance of ``corpus(which)``, as espeak_corpus.synthesize_set does.

    Each utterance goes through :func:`espeak_corpus.recording_conditions` (pauses,
    level, noise floor, seeded per utterance); its phones are shifted to match.
    Phone labels are ARPAbet-39 (score them with ``frame_targets(..., labels="arpabet")``).
    """
    requests = corpus(which)
    offset = _SEED_OFFSET[which]
    utts = []
    for index, (rq, (samples, rate, phones)) in enumerate(
            zip(requests, synthesize(requests), strict=True)):
        x = espeak_corpus.recording_conditions(samples, rate, index + offset)
        phones = espeak_corpus._shift_phones(phones, espeak_corpus.PAD_BEFORE_S, x.size / rate)
        utts.append(Utterance(rq.name, x, rate, phones, f"festival:{rq.voice}", rq.text))
    return utts


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", required=True, type=Path, help="output folder")
    g = ap.add_mutually_exclusive_group(required=True)
    g.add_argument("--set", choices=("train", "train-it"), help="a whole corpus")
    g.add_argument("--say", help="one text")
    ap.add_argument("--voice", default="kal", choices=sorted(VOICES), help="voice for --say")
    ap.add_argument("--stretch", type=float, default=1.0, help="Duration_Stretch for --say")
    args = ap.parse_args(argv)
    if args.set:
        utts = synthesize_set(args.set)
    else:
        ((s, r, p),) = synthesize([Request("say", args.voice, args.say, args.stretch)])
        utts = [Utterance("say", s, r, p, f"festival:{args.voice}", args.say)]
    espeak_corpus.write_utterances(utts, args.out)
    total = sum(u.samples.size / u.rate for u in utts)
    print(f"wrote {len(utts)} utterances ({total:.1f} s of speech) to {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
