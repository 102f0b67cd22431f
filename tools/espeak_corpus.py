"""Aligned synthetic speech from espeak-ng: audio plus phoneme timings.

libespeak-ng is driven through ctypes, initialised with
``espeakINITIALIZE_PHONEME_EVENTS``, so every phoneme arrives as an event with
its audio position in milliseconds (good to about 10-20 ms against forced
alignment). The result is speech whose phone boundaries are known, in several
voices (male, female, variants) and several languages: the training data of
the shipped mapping (``tools/train_mapping.py``) and the synthetic half of the
accuracy benchmark (``benchmarks/accuracy.py``).

Train and test never share a voice variant or a sentence: ``TRAIN_VOICES`` and
``TEST_VOICES`` are disjoint, and so are the sentence lists. The test set also
has a language (Dutch) that the training set lacks.

Needs the Debian packages ``espeak-ng`` and ``libespeak-ng1``.

Command line::

    python tools/espeak_corpus.py --set test --out /tmp/corpus_test
    python tools/espeak_corpus.py --say "papa mama" --voice en+m3 --out /tmp/pm

writes ``<name>.wav`` (16-bit mono, 22,050 Hz) and ``<name>.phones``
(``start_s end_s LABEL`` per line, labels are espeak-ng phoneme mnemonics,
``sil`` for pauses) and ``manifest.tsv``.
"""

from __future__ import annotations

import argparse
import functools
import subprocess
import wave
from pathlib import Path

import numpy as np

from lipmotion.train.corpus import Utterance
from lipmotion.transcript import espeak as _espeak
from lipmotion.transcript.espeak import events_to_phones as _events_to_phones
from lipmotion.transcript.espeak import is_pause as _is_pause

# --- voices and texts ------------------------------------------------------------------------
#: Voice variants (``!v`` files of espeak-ng) used for training the shipped mapping.
TRAIN_VARIANTS: tuple[str, ...] = ("m1", "m2", "m3", "m4", "f1", "f2", "f3", "klatt", "klatt2")
#: Held-out variants: only ever used by the benchmark and the tests.
TEST_VARIANTS: tuple[str, ...] = ("m6", "m7", "f4", "f5")
#: More training voices (espeak-ng's named variants; none is a held-out one): the
#: ``train-extra`` set, every training text spoken by two of them at varied rate and pitch.
EXTRA_TRAIN_VARIANTS: tuple[str, ...] = (
    "m5", "m8", "Andy", "Annie", "adam", "anika", "benjamin", "caleb", "david", "ed", "grandma",
    "grandpa", "iven", "john", "linda", "max", "norbert", "paul", "quincy", "robert", "shelby",
    "steph", "travis", "zac", "Alicia", "aunty", "belinda", "boris",
)
TRAIN_LANGUAGES: tuple[str, ...] = ("en-us", "en", "de", "es", "fr", "it")
TEST_LANGUAGES: tuple[str, ...] = ("en-us", "de", "nl")

TRAIN_TEXTS: dict[str, tuple[str, ...]] = {
    "en-us": (
        "Peter picked a peck of pickled peppers before breakfast.",
        "My mother made a bowl of warm plum soup.",
        "The boat floated slowly over the cool blue water.",
        "Bobby wants to buy a big map of Rome.",
        "Please keep the green sheep in the field.",
        "Who knew the moon would look so huge tonight?",
        "A father and a farmer walked along the harbor.",
        "I think it is time to eat, said Jim with a smile.",
        "We may meet them by the bridge at noon.",
        "Open the window, the room is warm and bright.",
    ),
    "en": (
        "Bring me a cup of hot tea and a bun, please.",
        "The poor boy put his boots on the mat.",
        "Mum bought apples, plums and pears at the market.",
        "Hold your horses, the road is wide open.",
        "She sees the bees buzzing by the evening tree.",
        "Our car stopped by the farm past the park.",
    ),
    "de": (
        "Peter und Paul bauen ein Boot am Meer.",
        "Die Mutter macht am Morgen Milch mit Honig warm.",
        "Der Uhu ruft im dunklen Wald nach Futter.",
        "Wir fahren mit dem Bus bis zum Bahnhof.",
        "Am Abend spielen die Kinder im Garten Ball.",
        "Bitte bring mir eine Tasse Tee und ein Brot.",
    ),
    "es": (
        "Mi mamá compra pan y manzanas en el mercado.",
        "El burro come paja bajo el puente.",
        "Pablo bebe una taza de mate por la mañana.",
        "La luna llena brilla sobre el mar.",
        "Tu hermano busca un buen libro de poemas.",
    ),
    "fr": (
        "Papa et maman boivent du bon vin blanc.",
        "Le petit bateau flotte sur la mer bleue.",
        "Nous mangeons une pomme au bord du lac.",
        "Il pleut beaucoup dans le pays basque.",
        "Ma tante aime les fleurs du jardin.",
    ),
    "it": (
        "Il bambino mangia una mela rossa.",
        "Mamma prepara la pasta con il pomodoro.",
        "Paolo porta il cane al parco ogni mattina.",
        "Una barca blu naviga piano sul lago.",
        "Bevo un buon caffe al bar della piazza.",
    ),
}

TEST_TEXTS: dict[str, tuple[str, ...]] = {
    "en-us": (
        "Bob bought a pumpkin pie for the party.",
        "Move the blue boot away from the pool.",
        "The map was hidden beneath a pile of old papers.",
        "Maybe my brother will bake some bread.",
    ),
    "de": (
        "Oma backt am Montag Pflaumenkuchen.",
        "Der Mann baut eine Mauer um den Baum.",
        "Bald beginnt im Park das Sommerfest.",
    ),
    "nl": (
        "Mijn moeder bakt brood in de ochtend.",
        "Papa pakt een boek uit de boekenkast.",
        "De boot vaart langzaam over de blauwe zee.",
    ),
}

#: Speaking rates (words per minute) cycled through the utterances.
RATES: tuple[int, ...] = (150, 175, 200)
#: Rates (words per minute) and pitches (espeak-ng 0..100, default 50) of the ``train-extra`` set.
EXTRA_RATES: tuple[int, ...] = (130, 165, 190, 225)
EXTRA_PITCHES: tuple[int, ...] = (30, 45, 60, 75, 40)


class Espeak:
    """The process's libespeak-ng (:class:`lipmotion.transcript.espeak.Espeak`, initialised once),
    whose :meth:`synthesize` also puts an MBROLA voice's phonemes on its audio's timeline."""

    def __init__(self) -> None:
        self._es = _espeak.Espeak()

    @property
    def rate(self) -> int:
        return self._es.rate

    def synthesize(self, text: str, voice: str = "en-us", rate_wpm: int = 175,
                   pitch: int = 50) -> tuple[np.ndarray, int, list[tuple[float, float, str]]]:
        """Speak ``text``; returns (samples float32 [n], rate Hz, phones).

        ``voice`` is an espeak-ng voice name with an optional variant
        (``"de+f4"``). Phones are ``(start_s, end_s, label)``, contiguous from
        0 to the end of the audio, pauses labelled ``sil``.
        """
        from lipmotion.errors import LipmotionError

        try:
            samples, rate, events = self._es.synthesize_events(text, voice, rate_wpm, pitch)
        except LipmotionError as exc:
            raise ValueError(str(exc)) from None
        duration = samples.size / rate
        if voice.startswith("mb-"):
            events = _mbrola_event_times(events, text, voice, rate_wpm, pitch)
        return samples, rate, _events_to_phones(events, duration)


@functools.cache
def _synthesize_fresh(text: str, voice: str, rate_wpm: int, pitch: int):
    samples, rate, phones = Espeak().synthesize(text, voice=voice, rate_wpm=rate_wpm, pitch=pitch)
    return samples, int(rate), tuple(tuple(p) for p in phones)


def synthesize_fresh(text: str, voice: str = "en-us", rate_wpm: int = 175,
                     pitch: int = 50) -> tuple[np.ndarray, int, list[tuple[float, float, str]]]:
    """:meth:`Espeak.synthesize`, cached per argument set. Every utterance is said as a fresh
    process says it (:meth:`lipmotion.transcript.espeak.Espeak._speak`), so tests hear the
    same audio whatever ran before them."""
    samples, rate, phones = _synthesize_fresh(text, voice, int(rate_wpm), int(pitch))
    return samples.copy(), rate, [tuple(p) for p in phones]


#: What espeak-ng says for each calibration vowel of :data:`lipmotion.mapping.calibrate.VOWELS`.
HELD_VOWEL_TEXTS: dict[str, str] = {"a": "aah", "e": "eh", "i": "eee", "o": "oh", "u": "ooh"}
#: Speaking rate of :func:`held_vowels`, words/min (slow: each vowel is held).
HELD_VOWEL_RATE_WPM = 80


def held_vowels(voice: str, pad_s: float = 0.3) -> dict[str, tuple[np.ndarray, int]]:
    """The five calibration vowels held by one voice, as ``lipmotion calibrate`` asks a speaker.

    Returns ``{vowel: (samples, rate)}``, each with ``pad_s`` of silence before and after.
    Fresh processes (:func:`synthesize_fresh`), so the audio does not depend on what ran before.
    """
    out = {}
    for v, text in HELD_VOWEL_TEXTS.items():
        x, rate, _ = synthesize_fresh(text, voice=voice, rate_wpm=HELD_VOWEL_RATE_WPM)
        pad = np.zeros(int(pad_s * rate), dtype=x.dtype)
        out[v] = (np.concatenate([pad, x, pad]), rate)
    return out


#: Where Debian's mbrola-<voice> packages put the voice databases.
MBROLA_DIR = "/usr/share/mbrola"


def _pho_chunks(text: str, voice: str, rate_wpm: int, pitch: int) -> list[tuple[list[int], int]]:
    """espeak-ng's MBROLA input (``--pho``) as stretches of speech between pauses.

    Each stretch is (start times of its phones in ms, end time in ms): the timeline that
    MBROLA synthesizes, from sample 0. Raises ValueError when the voice's database lacks a
    diphone of the input (MBROLA would speak silence in its place).
    """
    done = subprocess.run(["espeak-ng", "-v", voice, "-s", str(int(rate_wpm)), "-p", str(int(pitch)),
                           "-q", "--pho", text], capture_output=True, text=True, check=True)
    database = voice[3:].split("-")[0]
    check = subprocess.run(["mbrola", f"{MBROLA_DIR}/{database}/{database}", "-", "-"],
                           input=done.stdout.encode(), capture_output=True)
    if check.returncode != 0:
        why = (check.stderr.decode(errors="replace").strip().splitlines() or ["failed"])[-1]
        raise ValueError(f"{voice}: MBROLA cannot speak {text!r}: {why}")
    chunks: list[tuple[list[int], int]] = []
    current: list[int] = []
    t = 0
    for line in done.stdout.splitlines():
        fields = line.split()
        if len(fields) < 2 or line.startswith(";"):
            continue
        if fields[0] == "_":
            if current:
                chunks.append((current, t))
            current = []
        else:
            current.append(t)
        t += int(fields[1])
    if current:
        chunks.append((current, t))
    return chunks


def _mbrola_event_times(events: list[tuple[int, str]], text: str, voice: str, rate_wpm: int,
                        pitch: int) -> list[tuple[int, str]]:
    """Phoneme events of an MBROLA voice, put on the audio's timeline.

    With an MBROLA voice, libespeak-ng reports the phonemes late: 62 ms in the
    first stretch of speech, and after each pause by some ms more or less than
    MBROLA's own input says. The audio follows that input (espeak-ng's ``--pho``
    phone list, first phone at sample 0: checked by cross-correlation, the same
    samples up to the first pause and within 2 ms after it). So every event is
    moved onto that list: in each stretch between pauses, the events, shifted by
    the stretch's first offset, must each start on one of the list's phones (to 3 ms;
    one event may cover two MBROLA phones: espeak's ``o@`` is MBROLA's ``O r``),
    and then take that phone's time. A pause starts where its stretch ends.
    Anything else refuses the utterance.
    """
    stretches: list[list[tuple[int, str]]] = [[]]
    for ms, lab in events:
        if _is_pause(lab):
            if stretches[-1]:
                stretches.append([])
        else:
            stretches[-1].append((ms, lab))
    stretches = [st for st in stretches if st]
    pho = _pho_chunks(text, voice, rate_wpm, pitch)
    if len(stretches) != len(pho) or not pho:
        raise ValueError(f"{voice}: {len(stretches)} stretches of speech in the phoneme events "
                         f"against {len(pho)} in MBROLA's input for {text!r}")
    out: list[tuple[int, str]] = []
    for st, (starts, end) in zip(stretches, pho, strict=True):
        starts_ms = np.array(starts)
        offset = st[0][0] - starts[0]
        for ms, lab in st:
            k = int(np.argmin(np.abs(starts_ms - (ms - offset))))
            if abs(int(starts_ms[k]) - (ms - offset)) > 3:
                raise ValueError(f"{voice}: the phoneme events do not follow MBROLA's input for "
                                 f"{text!r}")
            out.append((int(starts_ms[k]), lab))
        out.append((end, "_"))
    return out


def corpus(which: str = "test") -> list[tuple[str, str, str, int, int]]:
    """The utterance list of a set: (name, voice, text, rate_wpm, pitch) per utterance.

    ``which`` is ``"train"``, ``"train-extra"`` (the training texts in
    :data:`EXTRA_TRAIN_VARIANTS` at :data:`EXTRA_RATES` and :data:`EXTRA_PITCHES`)
    or ``"test"``. Each text is spoken by a rotating subset of the set's
    variants, so every variant speaks every language.
    """
    rates, pitches = RATES, (50,)
    if which == "train":
        variants, texts = TRAIN_VARIANTS, TRAIN_TEXTS
        per_text = 3
    elif which == "train-extra":
        variants, texts = EXTRA_TRAIN_VARIANTS, TRAIN_TEXTS
        per_text = 2
        rates, pitches = EXTRA_RATES, EXTRA_PITCHES
    elif which == "test":
        variants, texts = TEST_VARIANTS, TEST_TEXTS
        per_text = 2
    else:
        raise ValueError(f"unknown set {which!r}; use one of {', '.join(SET_NAMES)}")
    out = []
    k = 0
    for lang, sentences in texts.items():
        for j, text in enumerate(sentences):
            for r in range(per_text):
                variant = variants[(k * per_text + r) % len(variants)] if which == "train-extra" \
                    else variants[(k + r) % len(variants)]
                wpm = rates[(k + r) % len(rates)]
                pitch = pitches[(k + 2 * r) % len(pitches)]
                out.append((f"{lang}_{variant}_{j:02d}", f"{lang}+{variant}", text, wpm, pitch))
            k += 1
    return out


#: The sets of :func:`corpus`.
SET_NAMES = ("train", "train-extra", "test")

#: Silence added before and after each utterance, seconds (so every file has pauses).
PAD_BEFORE_S = 0.35
PAD_AFTER_S = 0.45


def recording_conditions(samples: np.ndarray, rate: int, index: int) -> np.ndarray:
    """Pad with silence, apply a level between -24 and 0 dB and add a noise floor.

    The noise is white Gaussian at -75 to -55 dBFS (RMS). Deterministic per
    ``index`` (seeded), so a rerun makes the same files. Quiet and loud takes
    and a non-zero noise floor make the data look like recordings and exercise
    the mapping's gain and noise-floor adaptation.
    """
    rng = np.random.default_rng(1000 + index)
    gain_db = rng.uniform(-24.0, 0.0)
    noise_db = rng.uniform(-75.0, -55.0)
    x = np.concatenate([
        np.zeros(int(round(PAD_BEFORE_S * rate))), np.asarray(samples, np.float64),
        np.zeros(int(round(PAD_AFTER_S * rate))),
    ]) * 10 ** (gain_db / 20)
    x = x + rng.standard_normal(x.size) * 10 ** (noise_db / 20)
    return np.clip(x, -1.0, 1.0).astype(np.float32)


def _shift_phones(phones, offset: float, duration: float):
    out = [(0.0, offset, "sil")]
    for s, e, lab in phones:
        s, e = s + offset, e + offset
        if lab == "sil" and out[-1][2] == "sil":
            out[-1] = (out[-1][0], e, "sil")
        else:
            out.append((s, e, lab))
    if out[-1][2] == "sil":
        out[-1] = (out[-1][0], duration, "sil")
    else:
        out.append((out[-1][1], duration, "sil"))
    return out


def recorded_utterance(name: str, samples: np.ndarray, rate: int, phones, voice: str, text: str,
                       index: int) -> Utterance:
    """An utterance as synthesized, through :func:`recording_conditions` (seeded by ``index``),
    its phones shifted to match."""
    x = recording_conditions(samples, rate, index)
    return Utterance(name, x, rate, _shift_phones(phones, PAD_BEFORE_S, x.size / rate), voice, text)


def synthesize_set(which: str = "test") -> list[Utterance]:
    """Synthesize every utterance of ``corpus(which)`` (about 500x faster than real time).

    Each utterance goes through :func:`recording_conditions` (pauses, level,
    noise floor); the phones are shifted to match.
    """
    es = Espeak()
    utts = []
    offset = {"train": 0, "test": 500, "train-extra": 1000}[which]
    for index, (name, voice, text, wpm, pitch) in enumerate(corpus(which)):
        samples, rate, phones = es.synthesize(text, voice=voice, rate_wpm=wpm, pitch=pitch)
        utts.append(recorded_utterance(name, samples, rate, phones, voice, text, index + offset))
    return utts


def write_wav(path: Path, samples: np.ndarray, rate: int) -> None:
    """16-bit mono PCM WAV."""
    pcm = np.clip(np.round(np.asarray(samples) * 32767.0), -32768, 32767).astype("<i2")
    with wave.open(str(path), "wb") as w:
        w.setnchannels(1)
        w.setsampwidth(2)
        w.setframerate(int(rate))
        w.writeframes(pcm.tobytes())


def write_phones(path: Path, phones: list[tuple[float, float, str]]) -> None:
    with open(path, "w", encoding="utf-8") as f:
        for s, e, lab in phones:
            f.write(f"{s:.5f} {e:.5f} {lab}\n")


def write_utterances(utts: list[Utterance], out: Path) -> None:
    """Each utterance as ``<name>.wav`` and ``<name>.phones`` in ``out``, plus ``manifest.tsv``;
    prints what it wrote."""
    out.mkdir(parents=True, exist_ok=True)
    with open(out / "manifest.tsv", "w", encoding="utf-8") as f:
        f.write("name\tvoice\ttext\n")
        for u in utts:
            write_wav(out / f"{u.name}.wav", u.samples, u.rate)
            write_phones(out / f"{u.name}.phones", u.phones)
            f.write(f"{u.name}\t{u.voice}\t{u.text}\n")
    total = sum(u.samples.size / u.rate for u in utts)
    print(f"wrote {len(utts)} utterances ({total:.1f} s of speech) to {out}")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", required=True, type=Path, help="output folder")
    g = ap.add_mutually_exclusive_group(required=True)
    g.add_argument("--set", choices=SET_NAMES, help="a whole corpus")
    g.add_argument("--say", help="one text")
    ap.add_argument("--voice", default="en-us", help="voice for --say, e.g. de+f4")
    ap.add_argument("--rate", type=int, default=175, help="words per minute for --say")
    args = ap.parse_args(argv)
    if args.set:
        utts = synthesize_set(args.set)
    else:
        s, r, p = Espeak().synthesize(args.say, voice=args.voice, rate_wpm=args.rate)
        utts = [Utterance("say", s, r, p, args.voice, args.say)]
    write_utterances(utts, args.out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
