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

Each utterance is used as synthesized, in two recording-condition variants (:func:`conditions`:
a spectral tilt, low-frequency rumble, a short synthetic room reverberation, a high-pass or
band-limited channel of Butterworth order 1-4, low corner 80-600 Hz, high corner 2.8-5.4 kHz, or
background noise at 15-35 dB SNR), and read at each of :data:`SPEED_FACTORS` times its sample
rate (speed perturbation, Ko et al. 2015: formants, pitch and tempo x alpha), clean or in a
condition variant; every variant is seeded. The natural speech is used as recorded and in
:data:`SPEECHOCEAN_VARIANTS` condition variant, with no speed versions.

Every setting was chosen on the dev sets of ``python benchmarks/accuracy.py --no-peers --dev
--model-dir DIR`` (Festival's Italian speakers, natural Russian as recorded, in noise and through
channels, natural US English of one woman, speechocean762's 24 dev speakers), never on the real
speech. See docs/experiments.md for the record
of what was tried, what it scored and the command that reproduces each row.

Run (2026-12-24, on a loaded 2-core machine: about an hour to build the inputs, then about an
hour of CPU and 5 GB per network; ``--mode causal`` or ``--mode offline`` trains one network)::

    python tools/train_mapping.py                  # writes the shipped files
    python tools/train_mapping.py --out-dir DIR    # writes them to DIR, for accuracy.py --model-dir DIR
    python tools/train_mapping.py --check          # retrains and compares with the shipped files

Your own aligned speech (:mod:`aligned_corpus`: ``<utt>.wav`` with an MFA-style ``<utt>.TextGrid``
or a ``<utt>.phones`` file beside it, ARPAbet labels or ``--phone-map TSV``, or, for US English,
only a ``<utt>.txt`` transcript, aligned by pocketsphinx; ``pip install ".[train]"`` for praatio
and pocketsphinx), with the same recording-condition and speed variants::

    python tools/train_mapping.py --corpus my_corpus --out-dir my_model               # added to ours
    python tools/train_mapping.py --corpus my_corpus --no-builtin --out-dir my_model  # yours alone
    lipmotion animate speech.wav -o talk.mp4 --model my_model

Its speech also counts in the cepstral reference mean. Score a model on the dev sets with
``python benchmarks/accuracy.py --no-peers --dev --model-dir my_model`` (and keep its speakers
out of them: a training speaker's figures say nothing about new speakers); one speaker's own
speech fits that speaker (``benchmarks/speaker_adaptation.py``).

Everything is seeded: a rerun builds the same training frames to the last bit, and on the same
machine and libraries the same files. Elsewhere float32 rounding differs and L-BFGS takes another
path to the same loss, so ``--check`` compares what the networks do, not their weights: on the
bundled sample the jaw within :data:`CHECK_JAW_DEG` of the shipped mapping's, r >=
:data:`CHECK_JAW_R`. The files shipped now were trained at commit ``f789dc6``, before
speechocean762 and the labiodental output were added here; until they are retrained,
``--check`` reports how far this script's networks are from them (run ``--check`` at
``f789dc6`` to rebuild those).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import time
from pathlib import Path

import numpy as np
from scipy.optimize import minimize
from scipy.signal import butter, lfilter, sosfilt

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tools"))
sys.path.insert(0, str(ROOT / "src"))

import aligned_corpus  # noqa: E402
import espeak_corpus  # noqa: E402
import festival_corpus  # noqa: E402
import mbrola_corpus  # noqa: E402
import speechocean_corpus  # noqa: E402

from lipmotion.audio import ANALYSIS_RATE, Audio, load, resample, sample_path  # noqa: E402
from lipmotion.features import analyze  # noqa: E402
from lipmotion.mapping.mapper import map_features, model_inputs  # noqa: E402
from lipmotion.mapping.model import MODEL_FILES, N_FORMANTS, TARGET_NAMES, FrameModel, load_model  # noqa: E402
from lipmotion.mapping.phones import frame_targets  # noqa: E402

#: Where the shipped models are written (one file per mapping mode: MODEL_FILES).
OUT_DIR = ROOT / "src" / "lipmotion" / "mapping" / "data"

#: Context frames: PAST before the current frame, AHEAD after it in the causal (live) network
#: (within its 50-ms latency), OFFLINE_AHEAD in the offline one's (more look-ahead gained, 10 lost:
#: docs/experiments.md). HIDDEN 40: it beat 32 with the MBROLA voices; 64 gained only seed noise.
PAST, AHEAD, ORDER, HIDDEN = 6, 2, 12, 40
OFFLINE_AHEAD = 6
#: Level columns per frame: loudness, relative level, dip below the recent envelope (closures).
LEVEL_INPUTS = 3
#: The network's initial seed (every recording-condition variant has its own, from SEED).
SEED = 7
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
#: Train on the project's own corpora (espeak-ng, Festival, MBROLA, speechocean762).
#: ``--no-builtin``: False, only the :data:`CORPORA` (then no Debian voice is needed).
BUILTIN = True
#: Folders of your own aligned speech (:mod:`aligned_corpus`; ``--corpus DIR``), trained on
#: after the built-in corpora, with the same recording-condition and speed variants.
CORPORA: tuple[Path, ...] = ()
#: Label -> ARPAbet map for the :data:`CORPORA` (``--phone-map TSV``); None: ARPAbet labels.
PHONE_MAP: dict[str, str] | None = None
#: Speed-perturbation factors (speaker diversity): x1.12/x1.24 beat 0.88/1.12 on new speakers.
SPEED_FACTORS = (1.12, 1.24)
#: L-BFGS iterations at most (about where the fit converges).
MAX_ITER = 800
#: Weight penalty: weaker ones scored higher but kept fewer natural-speech vowels open (< 0.95).
L2 = 3e-4
#: Loss weights of the outputs (open, round, spread, closure, labiodental); heavier rounding or
#: spreading weights tied within the spread of seeds, a heavier closure weight lost
#: (docs/experiments.md).
WEIGHTS = np.array([1.0, 0.7, 0.5, 0.7, 0.5])
#: The reference of speaker calibration (:func:`calibration_prototypes`): training voices only.
CALIBRATION_VOICES = tuple(f"en-us+{v}" for v in espeak_corpus.TRAIN_VARIANTS
                           + espeak_corpus.EXTRA_TRAIN_VARIANTS)
#: The formant inputs are read from the LPC spectrum pre-emphasised from this frequency, Hz
#: (:func:`lipmotion.features.formants`), so a high voice's glottal slope takes no formant.
FORMANT_PRE_EMPHASIS_HZ = 50.0
#: Look-ahead, dynamics and loudness-tracker settings shipped with the model (read by the Mapper).
#: Offline, the jaw and the lip openers are taken 1 frame ahead, the slower lip muscles 2, as lip
#: rounding leads the jaw (:mod:`lipmotion.mapping.mapper`). max_range_db 45 (default 55): breaths
#: in the pauses of clean recordings are silence. floor_rise_db_s 1 (default 4) with a 3-s
#: minimum-statistics window: the floor no longer climbs into connected speech, and a lasting
#: rise of the noise is still followed within about 3.5 s.
DYNAMICS = {"anticipation_frames": 1,
            "anticipation_frames_by_muscle": {"orbicularis_oris": 2, "risorius": 2,
                                              "zygomaticus_major": 2},
            "time_scale": 1.0,
            "level": {"floor_smooth_s": 0.05, "gate_db": 8.0, "onset_db": 3.0, "max_range_db": 45.0,
                      "floor_rise_db_s": 1.0, "floor_window_s": 3.0}}


def conditions(x: np.ndarray, rate: int, seed: int) -> np.ndarray:
    """A recording-condition variant of x (tilt, rumble, reverberation, band limit, noise), seeded."""
    rng = np.random.default_rng(seed)
    y = np.asarray(x, np.float64)
    kind = rng.integers(0, 5)
    if kind == 0:  # spectral tilt
        a = rng.uniform(0.3, 0.95)
        y = lfilter([1.0, -a], [1.0], y) if rng.random() < 0.5 else lfilter([1.0 - a], [1.0, -a], y)
    elif kind == 1:  # low-frequency rumble (e.g. traffic, HVAC, handling)
        sos = butter(4, rng.uniform(40, 90), "low", fs=rate, output="sos")
        noise = sosfilt(sos, rng.standard_normal(y.size))
        noise *= 10 ** (rng.uniform(-45, -20) / 20) / (np.sqrt(np.mean(noise**2)) + 1e-12)
        y = y + noise
    elif kind == 2:  # a small room
        rt60 = rng.uniform(0.15, 0.5)
        n = int(rt60 * rate)
        ir = rng.standard_normal(n) * np.exp(-6.9 * np.arange(n) / n)
        ir = 0.3 * ir / np.sqrt(np.sum(ir**2))
        ir[0] = 1.0
        y = np.convolve(y, ir)[: y.size]
    elif kind == 3:  # a high-pass (small microphones, calls) or a band limit (telephone, small
        order = int(rng.integers(1, 5))  # loudspeaker, cheap microphone)
        lo = float(np.exp(rng.uniform(np.log(80.0), np.log(600.0))))
        if rng.random() < 0.5:
            y = sosfilt(butter(order, lo, "high", fs=rate, output="sos"), y)
        else:
            hi = rng.uniform(2800, 5400)
            y = sosfilt(butter(order, [lo, hi], "bandpass", fs=rate, output="sos"), y)
    else:  # broadband background noise (pinkish) at 15-35 dB SNR
        noise = lfilter([1.0], [1.0, -rng.uniform(0.0, 0.95)], rng.standard_normal(y.size))
        speech = np.sqrt(np.mean(y[np.abs(y) > 0.1 * np.max(np.abs(y))] ** 2))
        noise *= speech * 10 ** (-rng.uniform(15, 35) / 20) / (np.sqrt(np.mean(noise**2)) + 1e-12)
        y = y + noise
    peak = np.max(np.abs(y)) + 1e-12
    return (y / max(peak, 1.0)).astype(np.float32)


def load_training_data() -> list[tuple]:
    """Features and frame targets of every training utterance and its variants."""

    def item(name: str, x: np.ndarray, rate: int, phones: list, labels: str) -> tuple:
        f = analyze(Audio(resample(x, rate, ANALYSIS_RATE), ANALYSIS_RATE))
        return (name, f, frame_targets(phones, f.times, labels=labels), phones)

    items = []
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
        print(f"{folder}: {len(found)} aligned recordings "
              f"({sum(u.samples.size / u.rate for u in found):.0f} s)"
              + (f"; {len(skipped)} audio files left out, e.g. {skipped[0][0].name}: {skipped[0][1]}"
                 if skipped else ""),
              flush=True)
        utts += [(u, "arpabet") for u in found]
    for i, (u, labels) in enumerate(utts):
        versions = [("", u.samples)]
        for v in range(SPEECHOCEAN_VARIANTS if natural_recording(u.name) else 2):
            x = u.samples
            versions.append((f"~{v}", conditions(x, u.rate, SEED * 1000 + 10 * i + v)))
        for tag, x in versions:
            items.append(item(u.name + tag, x, u.rate, u.phones, labels))
    # speed-perturbed versions, after all the originals (the training-fit report samples those)
    for j, alpha in enumerate(SPEED_FACTORS):
        for i, (u, labels) in enumerate(utts):
            if natural_recording(u.name):
                continue
            v = speed_perturb(u, alpha)
            x = v.samples if (i + j) % 3 == 0 else conditions(v.samples, v.rate,
                                                              SEED * 1000 + 10 * i + 2 + j)
            items.append(item(v.name, x, v.rate, v.phones, labels))
    return items


_CORPUS_CACHE: dict[tuple, tuple[list, list]] = {}


def load_corpus(folder: Path) -> tuple[list, list]:
    """(utterances, skipped) of one of the :data:`CORPORA` (:func:`aligned_corpus.load_folder`),
    read (and its transcripts aligned) once per process."""
    key = (Path(folder).resolve(), json.dumps(PHONE_MAP, sort_keys=True))
    if key not in _CORPUS_CACHE:
        skipped: list = []
        _CORPUS_CACHE[key] = (aligned_corpus.load_folder(folder, PHONE_MAP, skipped), skipped)
    return _CORPUS_CACHE[key]


def speed_perturb(u: espeak_corpus.Utterance, alpha: float) -> espeak_corpus.Utterance:
    """u with its samples read at rate * alpha: every frequency x alpha, every time / alpha."""
    rate = int(round(u.rate * alpha))
    k = rate / u.rate
    phones = [(s / k, e / k, lab) for s, e, lab in u.phones]
    return dataclasses.replace(u, name=f"{u.name}@{alpha:g}", rate=rate, phones=phones)


class MLP:
    """One tanh hidden layer, sigmoid outputs, weighted squared error, L2 (numpy + L-BFGS).

    The weights and the optimiser are float64; the products over the frames are float32
    (four times faster on two cores; the losses agree to 5 digits), summed in float64.
    """

    def __init__(self, n_in: int, n_hidden: int, n_out: int, seed: int):
        rng = np.random.default_rng(seed)
        self.shapes = [(n_in, n_hidden), (n_hidden,), (n_hidden, n_out), (n_out,)]
        self.w = np.concatenate([
            rng.standard_normal(n_in * n_hidden) / np.sqrt(n_in), np.zeros(n_hidden),
            rng.standard_normal(n_hidden * n_out) / np.sqrt(n_hidden), np.zeros(n_out),
        ])

    def unpack(self, w):
        out, i = [], 0
        for shape in self.shapes:
            n = int(np.prod(shape))
            out.append(w[i: i + n].reshape(shape))
            i += n
        return out

    def loss(self, w, x, y, sw):
        """Loss and gradient; x, y, sw float32."""
        w1d, _, w2d, _ = weights = self.unpack(w)
        w1, b1, w2, b2 = (a.astype(np.float32) for a in weights)
        h = np.tanh(x @ w1 + b1)
        p = 1.0 / (1.0 + np.exp(-np.clip(h @ w2 + b2, -40, 40)))
        d = p - y
        e = d * sw
        n = x.shape[0]
        value = float(np.sum(e * d, dtype=np.float64) / n
                      + L2 * (np.sum(w1d**2) + np.sum(w2d**2)))
        dz = (2.0 / n) * e * p * (1 - p)
        gw2 = (h.T @ dz).astype(np.float64) + 2 * L2 * w2d
        dh = (dz @ w2.T) * (1 - h * h)
        gw1 = (x.T @ dh).astype(np.float64) + 2 * L2 * w1d
        return value, np.concatenate([gw1.ravel(), dh.sum(0, dtype=np.float64), gw2.ravel(),
                                      dz.sum(0, dtype=np.float64)])

    def fit(self, x, y, sw):
        f32 = np.float32
        res = minimize(self.loss, self.w, jac=True, method="L-BFGS-B",
                       args=(np.ascontiguousarray(x, f32), np.asarray(y, f32), np.asarray(sw, f32)),
                       options={"maxiter": MAX_ITER})
        self.w = res.x
        return res


def natural_recording(name: str) -> bool:
    """Whether the training recording ``name`` is speechocean762's (natural speech, many speakers)."""
    return name.startswith(speechocean_corpus.NAME_PREFIX)


def provisional_model(lpcc_mean: np.ndarray, n_in: int, ahead: int) -> FrameModel:
    z = np.zeros
    return FrameModel(PAST, ahead, ORDER, 100.0, z(n_in), np.ones(n_in), z((n_in, 1)), z(1),
                      z((1, len(TARGET_NAMES))), z(len(TARGET_NAMES)), lpcc_mean, {}, dict(DYNAMICS), {},
                      LEVEL_INPUTS, FORMANT_PRE_EMPHASIS_HZ)


def train(modes: tuple[str, ...] = tuple(MODEL_FILES)) -> dict[str, FrameModel]:
    """Train each mode's network (:data:`AHEAD`, :data:`OFFLINE_AHEAD`) on the same frames."""
    t0 = time.time()
    items = load_training_data()
    print(f"{len(items)} training recordings ({sum(it[1].duration for it in items):.0f} s), "
          f"{time.time() - t0:.1f} s", flush=True)
    # reference cepstral mean: frames clearly in speech (of the synthetic and recorded-diphone
    # corpora: the natural speech is normalised towards it, as a user's is)
    cs = np.vstack([f.lpcc[~t.pause & (f.energy_db > np.percentile(f.energy_db, 50)), :ORDER]
                    for name, f, t, _ in items if not natural_recording(name)])
    lpcc_mean = cs.mean(axis=0)
    prototypes = calibration_prototypes()
    models = {}
    for mode in modes:
        ahead = OFFLINE_AHEAD if mode == "offline" else AHEAD
        print(f"{mode} network ({ahead} frames ahead):", flush=True)
        models[mode] = fit(items, lpcc_mean, prototypes, mode, ahead)
        print(f"  {time.time() - t0:.1f} s", flush=True)
    return models


def fit(items: list[tuple], lpcc_mean: np.ndarray, prototypes: dict, mode: str,
        ahead: int) -> FrameModel:
    """One network with ``ahead`` frames of the future, for mapping mode ``mode``."""
    n_in = (PAST + ahead + 1) * (LEVEL_INPUTS + ORDER + N_FORMANTS)
    pm = provisional_model(lpcc_mean, n_in, ahead)
    # the frames as float32 from the start and normalised in place: about 2 bytes x 4 of the
    # float64 copies the fit used to hold at once (12.7 GB for the offline network: killed for
    # memory beside the causal one on a 24-GB machine)
    xs, ys = [], []
    for _, f, t, _ in items:
        x, loud = model_inputs(f, pm)
        keep = loud > 0
        xs.append(x[keep].astype(np.float32))
        ys.append(np.column_stack([t.openness, t.rounding, t.spread, t.closure.astype(float),
                                   t.labiodental.astype(float)])[keep])
    x = np.vstack(xs)
    del xs
    y = np.vstack(ys)
    mu = x.mean(0, dtype=np.float64)
    sd = x.std(0, dtype=np.float64) + 1e-6
    mu32, sd32 = mu.astype(np.float32), sd.astype(np.float32)
    for i in range(0, x.shape[0], 65536):  # in place, a block at a time
        x[i : i + 65536] -= mu32
        x[i : i + 65536] /= sd32
    net = MLP(n_in, HIDDEN, len(TARGET_NAMES), SEED)
    res = net.fit(x, y, WEIGHTS)
    print(f"  trained on {x.shape[0]} frames: loss {res.fun:.5f} after {res.nit} iterations",
          flush=True)
    w1, b1, w2, b2 = net.unpack(net.w)
    meta = {"script": "tools/train_mapping.py"} | corpus_meta() | {
        "recordings": len(items),
        "seconds": round(sum(it[1].duration for it in items), 1),
        "frames": int(x.shape[0]),
        "augmentation": {"mode": "speed", "speed_factors": list(SPEED_FACTORS),
                         "corpora": ["arpabet", "espeak"]},
        "calibration_reference": f"vowels a e i o u held by {len(CALIBRATION_VOICES)} training "
                                 "voices (en-us)",
        "mode": mode, "ahead": ahead, "hidden": HIDDEN, "seed": SEED, "max_iter": MAX_ITER, "l2": L2,
        "targets": list(TARGET_NAMES),
    }
    model = FrameModel(PAST, ahead, ORDER, 100.0, mu, sd, w1, b1, w2, b2, lpcc_mean,
                       prototypes, dict(DYNAMICS), meta, LEVEL_INPUTS, FORMANT_PRE_EMPHASIS_HZ)
    report(model, items)
    return FrameModel.from_dict(json.loads(json.dumps(model.to_dict())))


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
    for folder in CORPORA:
        parts.append(f"aligned corpus {Path(folder).name} (tools/aligned_corpus.py)")
        sets.append(f"corpus:{Path(folder).name}")
    return {"corpus": ", ".join(parts) + " (+2 recording-condition variants each, + speed-perturbed "
                                         "versions)",
            "languages": languages, "voices": voices, "sets": sets}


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
        means = {v: vowel_statistics(Audio(x, rate))["lpcc"][:ORDER]  # resampled there, as for a speaker
                 for v, (x, rate) in espeak_corpus.held_vowels(voice).items()}
        centre = np.mean(list(means.values()), axis=0)
        per_voice.append({v: c - centre for v, c in means.items()})
    return {v: np.mean([d[v] for d in per_voice], axis=0) for v in espeak_corpus.HELD_VOWEL_TEXTS}


def report(model: FrameModel, items) -> None:
    """Fit of the whole chain (offline and causal) on the clean training recordings."""
    for mode in ("offline", "causal"):
        rs = []
        for _, f, t, _ in items[::3][:40]:
            tr = map_features(f, mode=mode, model=model)
            jaw = tr.jaw_angle
            if np.std(jaw) > 0:
                rs.append(np.corrcoef(jaw, t.openness)[0, 1])
        print(f"  training fit, {mode}: r(jaw, openness target) = {np.mean(rs):.3f}")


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
                         "tools/aligned_corpus.py); repeatable")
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
        PHONE_MAP = aligned_corpus.read_phone_map(args.phone_map) if args.phone_map else None
        for folder in args.corpus:  # fail before the built-in corpora take minutes to build
            load_corpus(folder)
    except aligned_corpus.CorpusError as exc:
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
    args.out_dir.mkdir(parents=True, exist_ok=True)
    for mode, model in models.items():
        path = args.out_dir / MODEL_FILES[mode]
        tmp = path.with_suffix(".json.tmp")
        model.save(tmp)
        tmp.replace(path)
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
