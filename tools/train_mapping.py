"""Regenerate the shipped mapping data: src/lipmotion/mapping/data/{default,offline}_model.json.

The frame model of :mod:`lipmotion.mapping.model` (a small MLP, the paper's reference [4]) is
trained on aligned speech whose phone times are known: ``tools/espeak_corpus.py``'s *train* and
*train-extra* sets (six languages, espeak-ng variants m1-m4, f1-f3, klatt, klatt2 and 28 named
variants at varied rates and pitches); ``tools/festival_corpus.py``'s *train*, *train-more* and
*train-hi-ca* sets (recorded human diphones of Festival's English kal and ked, Czech dita, krb,
machac and ph, Finnish lj and mv, Hindi nsk and the HTS-vocoded Catalan ona; ARPAbet phones;
needs the Debian packages festival festvox-kallpc16k festvox-kdlpc16k festvox-czech-dita
festvox-czech-krb festvox-czech-machac festvox-czech-ph festvox-suopuhe-lj festvox-suopuhe-mv
festival-hi festvox-hi-nsk festvox-ca-ona-hts); and ``tools/mbrola_corpus.py``'s set (recorded
diphones of 13 MBROLA voices in 7 languages spoken through espeak-ng; needs Debian contrib's
mbrola and non-free's mbrola-us1 ... mbrola-gr2); and natural read English of speechocean762's 96
*train* speakers (``tools/speechocean_corpus.py``, from ../shared/speech-train: children and
adults, women and men; its 24 dev speakers are never read). The targets are the phone table of
:mod:`lipmotion.mapping.phones`. The benchmark's held-out variants (m6, m7, f4, f5), its
sentences, its Dutch, the dev sets and the real recordings in ../shared/speech are never read.

The training itself is :mod:`lipmotion.train`'s, as ``lipmotion train`` runs it on a user's
corpus; this script adds the project's corpora. Each utterance is used as synthesized, in two
recording-condition variants (:func:`lipmotion.train.conditions.conditions`: a spectral tilt,
low-frequency rumble, a short synthetic room reverberation, a high-pass or band-limited channel
of Butterworth order 1-4, low corner 80-600 Hz, high corner 2.8-5.4 kHz, or background noise at
15-35 dB SNR), and read at each of :data:`lipmotion.train.conditions.SPEED_FACTORS` times its
sample rate (speed perturbation, Ko et al. 2015: formants, pitch and tempo x alpha), clean or in
a condition variant; every variant is seeded. The natural speech is used as recorded and in
:data:`SPEECHOCEAN_VARIANTS` condition variant, with no speed versions. The network and its fit:
:class:`lipmotion.train.NetworkSettings` (:data:`NETWORK`).

Every setting was chosen on the dev sets of ``python benchmarks/accuracy.py --no-peers --dev
--model-dir DIR`` (Festival's Italian speakers, natural Russian as recorded, in noise and through
channels, natural US English of one woman, speechocean762's 24 dev speakers), never on the real
speech. See docs/experiments.md for the record
of what was tried, what it scored and the command that reproduces each row.

Run (2026-12-24, on a 2-core machine: 3-4 minutes to build the inputs, then 3-8 minutes and
about 5 GB to grow each network; a new one, ``GROW = False``, 25-35 minutes; ``--mode causal``
or ``--mode offline`` trains one network)::

    python tools/train_mapping.py                  # writes the shipped files
    python tools/train_mapping.py --out-dir DIR    # writes them to DIR, for accuracy.py --model-dir DIR
    python tools/train_mapping.py --check          # retrains and compares with the shipped files

Your own aligned speech (:mod:`lipmotion.train.corpus`: ``<utt>.wav`` with an MFA-style
``<utt>.TextGrid`` or a ``<utt>.phones`` file beside it, ARPAbet labels or ``--phone-map TSV``, or,
for US English, only a ``<utt>.txt`` transcript, aligned by pocketsphinx; ``pip install
".[train]"`` for praatio and pocketsphinx), with the same recording-condition and speed
variants: alone, ``lipmotion train --corpus my_corpus -o my_model`` (``--no-builtin`` here, but
with the shipped model's calibration reference instead of espeak-ng's voices); added to ours::

    python tools/train_mapping.py --corpus my_corpus --out-dir my_model
    lipmotion animate speech.wav -o talk.mp4 --model my_model

The shipped networks are grown (:data:`GROW`), so its speech trains the added units, and the
cepstral reference mean stays the base's. Score a model on the dev sets with
``python benchmarks/accuracy.py --no-peers --dev --model-dir my_model`` (and keep its speakers
out of them: a training speaker's figures say nothing about new speakers); one speaker's own
speech fits that speaker (``benchmarks/speaker_adaptation.py``).

Everything is seeded: a rerun builds the same training frames to the last bit, and on the same
machine and libraries the same files. Elsewhere float32 rounding differs and L-BFGS takes another
path to the same loss, so ``--check`` compares what the networks do, not their weights: on the
bundled sample the jaw within :data:`CHECK_JAW_DEG` of the shipped mapping's, r >=
:data:`CHECK_JAW_R`. The shipped files are grown (:data:`GROW`): their first 40 units and
four outputs are the networks trained at commit ``f789dc6`` (before speechocean762 and the
labiodental output; ``--check`` at ``f789dc6`` rebuilds those), which
:func:`lipmotion.train.base_network` takes back out of them; the 16 units added here learn on
every corpus, the natural speech included.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import espeak_corpus
import festival_corpus
import mbrola_corpus
import numpy as np
import speechocean_corpus

from lipmotion.audio import ANALYSIS_RATE, Audio, load, sample_path
from lipmotion.features import analyze
from lipmotion.mapping.mapper import map_features
from lipmotion.mapping.model import MODEL_FILES, FrameModel, default_model, load_model
from lipmotion.train import (
    CorpusError,
    NetworkSettings,
    about,
    base_network,
    fit_models,
    load_folder,
    read_phone_map,
    training_items,
    versions,
    write_models,
)
from lipmotion.train.corpus import summary

ROOT = Path(__file__).resolve().parents[1]
#: Where the shipped models are written (one file per mapping mode: MODEL_FILES).
OUT_DIR = ROOT / "src" / "lipmotion" / "mapping" / "data"

#: The network and its fit (:class:`lipmotion.train.NetworkSettings`: context frames 6 past,
#: 2 ahead causal, 6 offline; 40 hidden units; seed 7; 800 L-BFGS iterations; ...).
NETWORK = NetworkSettings()
#: The espeak_corpus sets trained on (never "test").
TRAIN_SETS = ("train", "train-extra")
#: The festival_corpus sets trained on (recorded-diphone speech, ARPAbet labels; Catalan ona is
#: HTS-vocoded speech); each set raised the dev score when added.
FESTIVAL_SETS = ("train", "train-more", "train-hi-ca")
#: Train on tools/mbrola_corpus.py's set too (13 MBROLA voices): rounding and closures rose.
MBROLA = True
#: Train on the natural speech of speechocean762's *train* speakers too (96 speakers, children and
#: adults, ``tools/speechocean_corpus.py``; its 24 dev speakers are never read here): each
#: utterance as recorded and in SPEECHOCEAN_VARIANTS recording-condition variants, no speed
#: perturbation (its speakers already span children's and men's vocal tracts).
SPEECHOCEAN = True
SPEECHOCEAN_VARIANTS = 1
#: Grow the shipped networks (their base, :func:`lipmotion.train.base_network`: the networks of
#: commit ``f789dc6``, trained before speechocean762) by ``NETWORK.grow_units`` units trained on
#: every corpus, instead of training new ones: the natural speech then raises openness and
#: spreading without the held-out synthetic voices' rounding loss that a new network showed
#: (docs/experiments.md). False: new networks.
GROW = True
#: Train on the project's own corpora (espeak-ng, Festival, MBROLA, speechocean762).
#: ``--no-builtin``: False, only the :data:`CORPORA` (then no Debian voice is needed).
BUILTIN = True
#: Folders of your own aligned speech (:mod:`lipmotion.train.corpus`; ``--corpus DIR``), trained
#: on after the built-in corpora, with the same recording-condition and speed variants.
CORPORA: tuple[Path, ...] = ()
#: Label -> ARPAbet map for the :data:`CORPORA` (``--phone-map TSV``); None: ARPAbet labels.
PHONE_MAP: dict[str, str] | None = None
#: The reference of speaker calibration (:func:`calibration_prototypes`): training voices only.
CALIBRATION_VOICES = tuple(f"en-us+{v}" for v in espeak_corpus.TRAIN_VARIANTS
                           + espeak_corpus.EXTRA_TRAIN_VARIANTS)


def say(line: str) -> None:
    print(line, flush=True)


def load_training_data() -> list:
    """Features and frame targets of every training utterance and its variants
    (:func:`lipmotion.train.conditions.versions`, :func:`lipmotion.train.training_items`)."""
    utts = []
    if BUILTIN:
        utts += [(u, "espeak") for which in TRAIN_SETS for u in espeak_corpus.synthesize_set(which)]
        utts += [(u, "arpabet") for which in FESTIVAL_SETS
                 for u in festival_corpus.synthesize_set(which)]
        if MBROLA:  # after the others: their recording-condition seeds stay what they were
            utts += [(u, "espeak") for u in mbrola_corpus.synthesize_set()]
        if SPEECHOCEAN and speechocean_corpus.available():  # after those, for the same reason
            so = speechocean_corpus.load_set("train")
            print(f"speechocean762 train: {len(so)} utterances "
                  f"({sum(u.samples.size / u.rate for u in so):.0f} s)", flush=True)
            utts += [(u, "arpabet") for u in so]
    for folder in CORPORA:  # after the built-in ones, whose seeds then stay what they were
        found, skipped = load_corpus(folder)
        say(summary(folder, found, skipped))
        utts += [(u, "arpabet") for u in found]
    return training_items(versions(utts, NETWORK.seed, natural_recording, SPEECHOCEAN_VARIANTS),
                          natural_recording)


_CORPUS_CACHE: dict[tuple, tuple[list, list]] = {}


def load_corpus(folder: Path) -> tuple[list, list]:
    """(utterances, skipped) of one of the :data:`CORPORA` (:func:`lipmotion.train.load_folder`),
    read (and its transcripts aligned) once per process."""
    key = (Path(folder).resolve(), json.dumps(PHONE_MAP, sort_keys=True))
    if key not in _CORPUS_CACHE:
        skipped: list = []
        _CORPUS_CACHE[key] = (load_folder(folder, PHONE_MAP, skipped), skipped)
    return _CORPUS_CACHE[key]


def natural_recording(name: str) -> bool:
    """Whether the training recording ``name`` is speechocean762's (natural speech, many speakers)."""
    return name.startswith(speechocean_corpus.NAME_PREFIX)


def train(modes: tuple[str, ...] = tuple(MODEL_FILES)) -> dict[str, FrameModel]:
    """Train each mode's network (:data:`NETWORK`'s look-aheads) on the same frames."""
    t0 = time.time()
    items = load_training_data()
    bases = {mode: base_network(default_model(mode)) for mode in modes} if GROW else None
    prototypes = calibration_prototypes() if not GROW else {}
    return fit_models(items, modes, prototypes, corpus_meta(),
                      f"vowels a e i o u held by {len(CALIBRATION_VOICES)} training voices (en-us)",
                      NETWORK, say, t0, bases)


def corpus_meta() -> dict:
    """What the model was trained on, for its ``meta``: corpus, languages, voices, sets."""
    parts, languages, voices, sets = [], [], [], []
    if BUILTIN:
        parts.append("tools/espeak_corpus.py train + train-extra sets, tools/festival_corpus.py "
                     f"{' + '.join(FESTIVAL_SETS)} sets" + (", tools/mbrola_corpus.py" if MBROLA else ""))
        languages = list(espeak_corpus.TRAIN_LANGUAGES) + sorted(
            ({lang for w in FESTIVAL_SETS for lang, _, _ in festival_corpus.SETS[w]}
             | ({lang for lang, _, _ in mbrola_corpus.GROUPS} if MBROLA else set()))
            - set(espeak_corpus.TRAIN_LANGUAGES))
        voices = list(espeak_corpus.TRAIN_VARIANTS) + (
            list(espeak_corpus.EXTRA_TRAIN_VARIANTS) if "train-extra" in TRAIN_SETS else []) + [
            f"festival:{v}" for w in FESTIVAL_SETS for _, voices, _ in festival_corpus.SETS[w]
            for v in voices] + (
            [f"mbrola:{v}" for v in mbrola_corpus.VOICES] if MBROLA else [])
        sets = list(TRAIN_SETS) + [f"festival:{w}" for w in FESTIVAL_SETS] + (
            ["mbrola:train"] if MBROLA else [])
        if SPEECHOCEAN and speechocean_corpus.available():
            parts.append(f"{speechocean_corpus.CREDIT} (tools/speechocean_corpus.py; "
                         f"{SPEECHOCEAN_VARIANTS} recording-condition variant each, no speed versions)")
            voices.append(f"speechocean762:{len(speechocean_corpus.set_speakers('train'))} speakers")
            sets.append("speechocean762:train")
    return about("tools/train_mapping.py", parts, CORPORA, languages, voices, sets)


def calibration_prototypes() -> dict[str, np.ndarray]:
    """The reference of speaker calibration: the training voices' held calibration vowels.

    Every voice of :data:`CALIBRATION_VOICES` says the five vowels as ``lipmotion calibrate``
    asks a speaker to (:func:`espeak_corpus.held_vowels`);
    :func:`lipmotion.mapping.calibrate.vowel_statistics` gives each vowel's mean LPCC, as it does
    for the speaker; each voice's mean over its five vowels is removed (its vowel space, not its
    spectral tilt) and the voices are averaged. A speaker's vowel space is scaled onto this one,
    held vowels against held vowels (connected speech's vowels are far smaller: every voice got
    the clip; docs/experiments.md). The 37 training voices get 0.50-0.88 (median 0.76; below 1
    because a least-squares fit onto an average shrinks), the held-out m6, m7, f4 and f5 0.61-0.83.
    """
    from lipmotion.mapping.calibrate import vowel_statistics

    per_voice = []
    for voice in CALIBRATION_VOICES:
        means = {v: vowel_statistics(Audio(x, rate))["lpcc"][:NETWORK.order]  # resampled there, as for a speaker
                 for v, (x, rate) in espeak_corpus.held_vowels(voice).items()}
        centre = np.mean(list(means.values()), axis=0)
        per_voice.append({v: c - centre for v, c in means.items()})
    return {v: np.mean([d[v] for d in per_voice], axis=0) for v in espeak_corpus.HELD_VOWEL_TEXTS}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--check", action="store_true", help="retrain and compare with the shipped files")
    ap.add_argument("--out-dir", type=Path, default=OUT_DIR,
                    help=f"where to write {' and '.join(MODEL_FILES.values())} (default: the package's)")
    ap.add_argument("--mode", choices=("both",) + tuple(MODEL_FILES), default="both",
                    help="train both mapping modes' networks (default) or one")
    ap.add_argument("--corpus", type=Path, action="append", default=[], metavar="DIR",
                    help="also train on a folder of your own aligned speech (<utt>.wav + "
                         "<utt>.TextGrid, <utt>.phones or a <utt>.txt transcript; "
                         "lipmotion.train.corpus); repeatable")
    ap.add_argument("--phone-map", type=Path, metavar="TSV",
                    help="label<TAB>ARPAbet lines for the --corpus labels (IPA, other phone sets)")
    ap.add_argument("--no-builtin", action="store_true",
                    help="train on the --corpus folders only, not on the project's own corpora")
    args = ap.parse_args(argv)
    global BUILTIN, CORPORA, PHONE_MAP
    if args.check and (args.corpus or args.no_builtin):
        ap.error("--check retrains the shipped files: it takes no --corpus or --no-builtin")
    if args.no_builtin and not args.corpus:
        ap.error("--no-builtin needs at least one --corpus DIR")
    if args.phone_map and not args.corpus:
        ap.error("--phone-map applies to --corpus folders; give one")
    try:
        PHONE_MAP = read_phone_map(args.phone_map) if args.phone_map else None
        for folder in args.corpus:  # fail before the built-in corpora take minutes to build
            load_corpus(folder)
    except CorpusError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    BUILTIN, CORPORA = not args.no_builtin, tuple(args.corpus)
    modes = tuple(MODEL_FILES) if args.mode == "both" else (args.mode,)
    models = train(modes)
    if args.check:
        same = True
        for mode, model in models.items():
            path = OUT_DIR / MODEL_FILES[mode]
            shipped = load_model(path, mode)
            jaw_deg, r = jaw_difference(model, shipped, mode)
            print(f"{mode}: largest weight difference from the shipped {path.name}: "
                  f"{model_difference(model, shipped):.2e}; on the bundled sample the jaw differs by "
                  f"at most {jaw_deg:.3f} deg (r {r:.4f})")
            same &= jaw_deg <= CHECK_JAW_DEG and r >= CHECK_JAW_R
        return 0 if same else 1
    args.out_dir.parent.mkdir(parents=True, exist_ok=True)
    for path in write_models(models, args.out_dir).values():
        print(f"wrote {path} ({path.stat().st_size / 1024:.0f} KiB)")
    return 0


#: ``--check`` passes when, on the bundled sample, the retrained mapping's jaw angle stays within
#: CHECK_JAW_DEG degrees of the shipped one's (11 at full opening) and correlates with it at
#: CHECK_JAW_R or more, in the model's mode: a rerun elsewhere (other float32 rounding, another
#: L-BFGS path) stays within 0.5 deg, another setting's network differs by 2.4 deg or more.
CHECK_JAW_DEG = 1.0
CHECK_JAW_R = 0.999


def jaw_difference(model: FrameModel, shipped: FrameModel, mode: str) -> tuple[float, float]:
    """(largest |jaw angle difference|, deg; Pearson r) of two models on the bundled sample."""
    f = analyze(load(sample_path(), rate=ANALYSIS_RATE))
    a = map_features(f, mode=mode, model=model).jaw_angle
    b = map_features(f, mode=mode, model=shipped).jaw_angle
    return float(np.max(np.abs(a - b))), float(np.corrcoef(a, b)[0, 1])


def model_difference(model: FrameModel, shipped: FrameModel) -> float:
    """Largest absolute difference of two models' weights, standardisation and references."""
    if (model.past, model.ahead, model.dynamics) != (shipped.past, shipped.ahead, shipped.dynamics):
        return float("inf")
    diff = max(float(np.max(np.abs(getattr(model, k) - getattr(shipped, k))))
               for k in ("w1", "b1", "w2", "b2", "in_mean", "in_std", "lpcc_mean"))
    return max([diff] + [float(np.max(np.abs(model.vowel_prototypes[v] - shipped.vowel_prototypes[v])))
                         for v in shipped.vowel_prototypes])


if __name__ == "__main__":
    raise SystemExit(main())
