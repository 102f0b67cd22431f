"""Accuracy of the mouth motion against phone alignments, for lipmotion and its peers.

    bash benchmarks/peers/setup_venvs.sh        # once: pylipsync and openfacefx in their own venvs
    python benchmarks/accuracy.py               # about 1-2 minutes on 2 cores
    python benchmarks/accuracy.py --no-peers    # lipmotion and the loudness baseline only
    python benchmarks/accuracy.py --oracle      # also the lip model driven by the phone targets
    python benchmarks/accuracy.py --no-peers --dev --model-dir DIR  # retrained models on the dev sets
    python benchmarks/accuracy.py --dev --oracle   # everything: about 7-9 minutes on 2 cores
    python benchmarks/accuracy.py --ci          # also 95 % intervals: how sure each figure and lead is
    python benchmarks/accuracy.py --calibrated  # also each held-out voice with its own speaker profile

Test material
-------------
* **synthetic, held-out voices**: ``tools/espeak_corpus.py``'s *test* set,
  espeak-ng with phoneme events (boundaries good to ~20 ms): variants m6, m7,
  f4, f5 (never used in training), English, German and Dutch (Dutch is in no
  training data), sentences not in the training set, random levels (-24..0
  dB) and a noise floor (-75..-55 dBFS).
* **real speech**: every ``<speaker>/<utt>.wav`` with ``.arpa.phones`` in
  ../shared/speech (4 speakers, ~32 s; never used in training); where the
  source labels beside them (``<utt>.phones``) write a schwa, it is scored as
  the schwa ``AX``, not as the AH that ARPAbet-39 merges it into
  (:func:`real_phones`).

* **dev** (``--dev``): five sets, never trained on, on which
  ``tools/train_mapping.py``'s settings are chosen, so the real speech is
  left out of every choice: ``dev``, Festival's Italian recorded-diphone
  speakers pc (male) and lp (female), ``tools/festival_corpus.py``'s
  *train-it* set (new speakers); and ``dev-ru``, natural read Russian speech
  (``tools/russian_corpus.py``'s *dev* set: 63 sentences of the festvox-ru
  voice database; the shipped model is trained on none of its speaker's
  speech); ``dev-ru-noisy``, the same recordings in background noise
  (:func:`in_noise`: pinkish noise at 15-25 dB SNR, every second one with a
  strong rumble below 70 Hz), where the loudness tracker is put to the test;
  and ``dev-ru-channel``, the same recordings through seeded microphone and
  line channels (:func:`in_channel`: a band limit and a presence peak or dip),
  where the cepstral-mean normalizer is; and ``dev-en``, natural US English
  (``tools/asterisk_corpus.py``: Asterisk's telephone prompts, one woman, 453
  prompts, 816 s, force-aligned by pocketsphinx, whose phones carry no stress,
  so a schwa is scored as AH), the only dev set in the language of the real
  speech: there the rounding of English shows (dark l, fronted u: of the
  real speech's kind, which the other dev sets lack).
  The dev score D is the mean of r_open, r_open_sp, r_shape and closures,
  averaged over offline and causal, then over the five sets; D4, the same over
  the first four (as scored before dev-en was added), is printed beside it,
  and both again with r_round in place of r_shape (as scored before r_shape
  was added, so that the figures recorded in docs/experiments.md compare).
  ``dev-so``: natural read English of 24 speakers of speechocean762 (six
  each of women, girls, men and boys; ``tools/speechocean_corpus.py``; 388
  utterances, 1312 s; non-native, Mandarin first language; pocketsphinx
  alignments, 50-100 ms off on some children's speech), whose other 96
  speakers are trained on. D is now the mean over the six sets; D5, without
  dev-so, is printed beside it so that earlier figures compare.

Per-frame targets (100 frames/s) come from the phones through
:mod:`lipmotion.mapping.phones`: openness and rounding by phone class (a 1.0
... schwa 0.40 ... i 0.25 ... p/b/m 0, pause 0; u 1.0, o 0.85, w 1.0 rounded), smoothed by a
20 ms Gaussian; closure on p/b/m; pause on silence.

What each tool is scored on (scale-invariant, so any tool can be scored)
-----------------------------------------------------------------------
* lipmotion: the mouth measures of the built-in head driven by its track:
  openness = lip gap - rest lip gap, rounding = 1 - mouth width / rest width
  (also its lip shape: negative where the lips spread).
* lipmotion's cues: the Rhubarb mouth cues it writes (``-f rhubarb-tsv``)
  read back through :data:`CUE_SHAPES` (A and X closed, B 0.25 open, C 0.6,
  D 1.0, E 0.55 open and 0.6 rounded, F 0.25 open and fully rounded, G 0.1,
  H 0.45 and spread): what an animator's cue-driven mouth shows.
* loudness baseline: openness = frame RMS (256-sample Hamming frames at
  11,025 Hz, 100 frames/s); no rounding.
* pylipsync 0.2.1, openfacefx 0.24.0 (energy mode): their outputs mapped to
  openness, rounding and spreading by the tables in benchmarks/peers/run_*.py.

Metrics, per file, then averaged over the files of a set:

* ``r_open``: Pearson r of openness with the openness target, all frames;
  ``r_open_sp``: the same within speech (pause frames left out).
* ``r_round``: r of rounding with the rounding target, all frames;
  ``r_round_sp``: within speech.
* ``r_shape``: r of the lip shape, rounded (+) against spread (-), with the
  target ``rounding - SPREAD_WEIGHT * spread`` (:data:`SPREAD_WEIGHT` 1/3;
  spread: i 1.0, I 0.7, e 0.6, E 0.4, ae 0.3, j 0.5), all frames. lipmotion's
  measure, 1 - mouth width / rest width, goes negative when the lips spread,
  and ``r_round``'s target calls a spread vowel neutral, so ``r_round`` counts
  every visible spreading of i or e against it (less spreading always scores
  better there); ``r_shape`` scores the spreading too. The peers' shape is
  their rounding - SPREAD_WEIGHT * their spread, by the same phone table.
* ``closures``: share of p/b/m phones (>= 30 ms) where the openness falls to
  <= 15 % of the file's reference (its 95th percentile over speech frames)
  somewhere in the phone +- 20 ms.
* ``pauses``: share of pause frames (>= 150 ms from any speech phone) where
  the openness is <= 5 % of the reference (at rest).
* ``vowels``: share of frames in the middle half of vowels with openness >=
  20 % of the reference (visibly open).
* ``RTF``: processing time / audio duration (lipmotion: load + analysis +
  mapping + mouth measures; peers: their analysis call inside their venv).

With ``--calibrated``, two more rows score lipmotion on the synthetic set
with a speaker profile per held-out voice (:func:`calibrated_profiles`): what
``lipmotion calibrate`` makes from that voice's five held vowels
(``espeak_corpus.held_vowels``, written as WAV at -6 dB with a -80 dBFS noise
floor), applied to that voice's sentences in every language.

With ``--ci``, a second table gives 95 % intervals by a seeded bootstrap over
the files of a set (:func:`bootstrap_interval`: the files are resampled with
replacement, :data:`BOOTSTRAP_RESAMPLES` times): of lipmotion's offline
figures, and of its lead over each other tool, paired by file (:func:`lead`).
A lead whose interval excludes 0 holds beyond the luck of which files are in
the set; with 9 real files the intervals are wide.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from scipy.signal import butter, lfilter, sosfilt, sosfiltfilt

ROOT = Path(__file__).resolve().parents[1]
# the corpus builders are developer tools beside this folder (not installed): the one path added
sys.path.insert(0, str(ROOT / "tools"))
SHARED = ROOT.parent / "shared"
PEERS_DIR = Path(os.environ.get("LIPMOTION_PEERS", Path.home() / ".cache" / "lipmotion-peers"))

import espeak_corpus  # noqa: E402

from lipmotion.audio import ANALYSIS_RATE, load  # noqa: E402
from lipmotion.errors import LipmotionError  # noqa: E402
from lipmotion.face.rig import load_face  # noqa: E402
from lipmotion.features import analyze  # noqa: E402
from lipmotion.mapping import map_features  # noqa: E402
from lipmotion.mapping.phones import frame_targets, read_phones  # noqa: E402

FRAME_RATE = 100.0
TARGETS = {"r_open": 0.85, "r_open_sp": 0.72, "r_round": 0.60, "r_round_sp": None, "r_shape": None,
           "closures": 0.90, "pauses": 0.98, "vowels": 0.95}
#: What the Rhubarb cues, read back through :data:`CUE_SHAPES`, must keep.
CUE_TARGETS = {"r_open": 0.82, "r_open_sp": 0.65, "r_round": 0.50, "r_round_sp": None, "r_shape": None,
               "closures": 0.90, "pauses": 0.98, "vowels": None}
METRICS = ("r_open", "r_open_sp", "r_round", "r_round_sp", "r_shape", "closures", "pauses", "vowels")
#: Weight of the spreading in the lip-shape target ``rounding - SPREAD_WEIGHT * spread`` of
#: ``r_shape``: how far the lip corners move apart for a fully spread vowel (i), as a share of how
#: far they come together for a fully rounded one (u). An assumption, not a fit to any tool: the
#: corners move much less for spreading than for rounding. ``--spread-weight`` changes it (the
#: figures of lipmotion and its peers at 0.2 and 0.5 are in the README's benchmark section).
SPREAD_WEIGHT = 1.0 / 3.0
#: The metrics whose mean, over offline and causal and then over the dev sets, is the dev score D.
D_METRICS = ("r_open", "r_open_sp", "r_shape", "closures")
#: D's metrics before r_shape (printed beside D, so that earlier figures can be compared).
DEV_METRICS_ROUND = ("r_open", "r_open_sp", "r_round", "closures")
#: The dev sets of ``--dev``, in the order they are printed and averaged into D.
DEV_SETS = ("dev", "dev-ru", "dev-ru-noisy", "dev-ru-channel", "dev-en", "dev-so")
#: The four dev sets of the dev score D4 (before dev-en was added), printed beside D.
DEV_SETS_D4 = DEV_SETS[:4]
#: The five dev sets of D5 (before dev-so, the natural speech of 24 speakers, was added).
DEV_SETS_D5 = DEV_SETS[:5]
#: Rhubarb's mouth shapes read back as (openness, rounding, spread) for scoring the cue files:
#: openness as a share of D's, rounding of F's, spread as in the phone table (C: EH/AE, H: L).
#: A and X are closed; B shows the teeth (slightly open); G is F/V (lower lip to the teeth).
CUE_SHAPES = {"A": (0.0, 0.0, 0.0), "B": (0.25, 0.0, 0.3), "C": (0.6, 0.0, 0.4),
              "D": (1.0, 0.0, 0.2), "E": (0.55, 0.6, 0.0), "F": (0.25, 1.0, 0.0),
              "G": (0.1, 0.0, 0.2), "H": (0.45, 0.0, 0.5), "X": (0.0, 0.0, 0.0)}


def pearson(a: np.ndarray, b: np.ndarray) -> float:
    a = np.asarray(a, float) - np.mean(a)
    b = np.asarray(b, float) - np.mean(b)
    d = np.sqrt(np.sum(a * a) * np.sum(b * b))
    return float(np.sum(a * b) / d) if d > 0 else float("nan")


#: Bootstrap resamples of the files for ``--ci``.
BOOTSTRAP_RESAMPLES = 2000


def bootstrap_interval(values, level: float = 0.95, resamples: int = BOOTSTRAP_RESAMPLES,
                       seed: int = 0) -> tuple[float, float]:
    """Percentile interval of the mean of ``values`` (one per file), files resampled with replacement.

    NaN entries (files without that measure, e.g. no p/b/m) are left out; with
    none left the interval is (nan, nan). Seeded, so a rerun prints the same.
    """
    v = np.asarray(values, dtype=float)
    v = v[np.isfinite(v)]
    if v.size == 0:
        return float("nan"), float("nan")
    rng = np.random.default_rng(seed)
    means = v[rng.integers(0, v.size, size=(resamples, v.size))].mean(axis=1)
    tail = (1.0 - level) / 2.0
    return float(np.quantile(means, tail)), float(np.quantile(means, 1.0 - tail))


def lead(ours, theirs) -> np.ndarray:
    """Per-file lead of one tool over another on one metric (NaN where either lacks it)."""
    return np.asarray(ours, dtype=float) - np.asarray(theirs, dtype=float)


#: A p/b/m closes when the openness falls to this share of the file's reference.
CLOSED_SHARE = 0.15


def openness_reference(openness: np.ndarray, tg) -> float:
    """The file's reference openness: its 95th percentile over speech frames (0 without speech)."""
    sp = ~tg.pause
    return float(np.percentile(openness[sp], 95)) if sp.any() else 0.0


def closure_lows(openness: np.ndarray, tg) -> list[tuple[int, float]]:
    """(index in ``tg.segments``, smallest openness in the phone +- 20 ms) of each p/b/m phone of
    at least 30 ms: what ``closures`` scores."""
    t = tg.times
    lows = []
    for k, (s, e, ph) in enumerate(tg.segments):
        if ph.closure and e - s >= 0.03:
            m = (t >= s - 0.02) & (t <= e + 0.02)
            if m.any():
                lows.append((k, float(np.min(openness[m]))))
    return lows


def score(openness: np.ndarray, rounding: np.ndarray | None, tg, shape: np.ndarray | None = None,
          spread_weight: float = SPREAD_WEIGHT) -> dict:
    """The metrics of one tool on one file (arrays on the target's frame times).

    ``rounding`` is scored against the rounding target, ``shape`` (rounded +, spread -) against
    the lip-shape target ``tg.rounding - spread_weight * tg.spread``; either may be None (the
    tool has no such output).
    """
    sp = ~tg.pause
    ref = openness_reference(openness, tg)
    nan = float("nan")
    out = {
        "r_open": pearson(openness, tg.openness),
        "r_open_sp": pearson(openness[sp], tg.openness[sp]),
        "r_round": pearson(rounding, tg.rounding) if rounding is not None else nan,
        "r_round_sp": pearson(rounding[sp], tg.rounding[sp]) if rounding is not None else nan,
        "r_shape": pearson(shape, tg.rounding - spread_weight * tg.spread) if shape is not None else nan,
    }
    t = tg.times
    closed = [bool(low <= CLOSED_SHARE * ref) for _, low in closure_lows(openness, tg)]
    speech_times = [(s, e) for s, e, ph in tg.segments if not ph.pause]
    out["closures"] = float(np.mean(closed)) if closed else float("nan")
    far = tg.pause.copy()
    for s, e in speech_times:
        far &= ~((t > s - 0.15) & (t < e + 0.15))
    out["pauses"] = float(np.mean(openness[far] <= 0.05 * ref)) if far.any() else float("nan")
    core = np.zeros(t.size, bool)
    for s, e, ph in tg.segments:
        if ph.vowel:
            core |= (t >= s + 0.25 * (e - s)) & (t <= e - 0.25 * (e - s))
    out["vowels"] = float(np.mean(openness[core] >= 0.2 * ref)) if core.any() else float("nan")
    out["_counts"] = {"closures": len(closed), "pause_frames": int(far.sum()),
                      "vowel_frames": int(core.sum())}
    return out


#: Source labels of ../shared/speech that are the schwa (its ``.arpa.phones`` map them to AH,
#: as ARPAbet-39 does): Festival radio ``ax``, SAMPA ``@``, IPA ``ə``, CMUdict ``AH0``.
SCHWA_LABELS = frozenset({"ax", "@", "ə", "AH0"})


def real_phones(arpa_path: Path) -> list[tuple[float, float, str]]:
    """The ARPAbet-39 phones of a ../shared/speech file, with its schwas as ``AX``.

    The schwa is told from the source labels beside it (``<utt>.phones``, the same
    times): ARPAbet-39 merges it into AH, the open-mid vowel of *cut*, which the mouth
    opens much wider for.
    """
    phones = read_phones(arpa_path)
    source_path = arpa_path.with_name(arpa_path.name.replace(".arpa.phones", ".phones"))
    if not source_path.exists():
        return phones
    source = read_phones(source_path)
    if [p[:2] for p in source] != [p[:2] for p in phones]:
        raise RuntimeError(f"{source_path} and {arpa_path.name} do not have the same phone times")
    return [(s, e, "AX" if lab == "AH" and src in SCHWA_LABELS else lab)
            for (s, e, lab), (_, _, src) in zip(phones, source, strict=True)]


def language_of(set_name: str, utt) -> str:
    """The espeak-ng language of an utterance's transcript: a synthetic voice's own (``de+f4``:
    de); Festival's Italian speakers (dev): it; natural English (dev-en, dev-so, real): en-us."""
    if set_name == "synthetic":
        return str(utt.voice).split("+")[0]
    return {"dev": "it", "dev-ru": "ru"}.get(set_name, "en-us")


def real_transcripts(folder: Path) -> dict[str, str]:
    """``{utt: text}`` of a ../shared/speech speaker folder's ``transcripts.tsv`` (empty without)."""
    path = folder / "transcripts.tsv"
    if not path.is_file():
        return {}
    out = {}
    for line in path.read_text(encoding="utf-8").splitlines():
        name, _, text = line.partition("\t")
        if text.strip():
            out[name.strip()] = text.strip()
    return out


def _written(utts, folder: Path, set_name: str, labels: str) -> list[dict]:
    """Items of synthesized utterances, each written to ``folder`` as a WAV (the peers read files)."""
    folder.mkdir(parents=True, exist_ok=True)
    items = []
    for u in utts:
        wav = folder / f"{u.name}.wav"
        espeak_corpus.write_wav(wav, u.samples, u.rate)
        items.append({"set": set_name, "name": u.name, "wav": wav, "phones": u.phones,
                      "labels": labels, "voice": getattr(u, "voice", None),
                      "text": getattr(u, "text", "") or "", "language": language_of(set_name, u)})
    return items


def in_noise(x: np.ndarray, rate: int, seed: int) -> np.ndarray:
    """x in background noise: pinkish noise at 15-25 dB SNR; odd seeds add a rumble below 70 Hz.

    The rumble (traffic, air conditioning, handling) is 0-10 dB above the speech, like the
    pauses of ../shared/speech's mcauliffe recordings. Seeded: the same seed, the same noise.
    """
    rng = np.random.default_rng(seed)
    x = np.asarray(x, np.float64)
    speech = np.sqrt(np.mean(x[np.abs(x) > 0.1 * np.max(np.abs(x))] ** 2))
    noise = lfilter([1.0], [1.0, -0.9], rng.standard_normal(x.size))
    y = x + noise * speech * 10 ** (-rng.uniform(15, 25) / 20) / np.sqrt(np.mean(noise**2))
    if seed % 2:
        rumble = sosfilt(butter(4, 70, "low", fs=rate, output="sos"), rng.standard_normal(x.size))
        y += rumble * speech * 10 ** (rng.uniform(0, 10) / 20) / np.sqrt(np.mean(rumble**2))
    return y / max(1.0, float(np.max(np.abs(y))))


def in_channel(x: np.ndarray, rate: int, seed: int) -> np.ndarray:
    """x through a seeded microphone / line channel, zero phase (the phone times still hold).

    A band limit (2nd-order Butterworth band-pass, low corner 150-400 Hz, high corner
    2.8-4.5 kHz: headsets, phones, cheap microphones) and a presence peak or dip (a
    peaking filter at 1.2-3.5 kHz, -8..+10 dB, Q 0.7-1.5), both run forwards and
    backwards. Scaled back to the input's peak. Seeded: the same seed, the same channel.
    """
    rng = np.random.default_rng(seed)
    x = np.asarray(x, np.float64)
    nyq = 0.5 * rate
    lo, hi = rng.uniform(150.0, 400.0), min(rng.uniform(2800.0, 4500.0), 0.9 * nyq)
    y = sosfiltfilt(butter(2, [lo, hi], "bandpass", fs=rate, output="sos"), x)
    # RBJ peaking filter (half the gain each way: sosfiltfilt applies it twice)
    f0, gain_db, q = rng.uniform(1200.0, 3500.0), rng.uniform(-8.0, 10.0), rng.uniform(0.7, 1.5)
    a_ = 10 ** (gain_db / 80)
    w0 = 2 * np.pi * min(f0, 0.8 * nyq) / rate
    alpha = np.sin(w0) / (2 * q)
    b = np.array([1 + alpha * a_, -2 * np.cos(w0), 1 - alpha * a_])
    a = np.array([1 + alpha / a_, -2 * np.cos(w0), 1 - alpha / a_])
    y = sosfiltfilt(np.concatenate([b / a[0], a / a[0]])[None, :], y)
    return y * (np.max(np.abs(x)) / max(float(np.max(np.abs(y))), 1e-12))


def _degraded_items(alignments: list, folder: Path, kind: str) -> list[dict]:
    """Items of dev-ru-noisy (kind "noisy": :func:`in_noise`, seeds 1000 + i) or dev-ru-channel
    ("channel": :func:`in_channel`, seeds 3000 + i): each dev-ru recording so, as a WAV."""
    import soundfile as sf

    degrade, seed0 = {"noisy": (in_noise, 1000), "channel": (in_channel, 3000)}[kind]
    folder.mkdir(parents=True, exist_ok=True)
    items = []
    for i, (name, wav, phones) in enumerate(alignments):
        x, rate = sf.read(wav)
        out = folder / f"{Path(wav).stem}_{kind}.wav"  # a stem of its own: peers write <stem>.csv
        sf.write(out, degrade(x, rate, seed0 + i), rate, subtype="PCM_16")
        items.append({"set": f"dev-ru-{kind}", "name": f"{name}~{kind}", "wav": out,
                      "phones": phones, "labels": "arpabet"})
    return items


def dev_en_items(folder: Path, limit: int | None = None) -> list[dict]:
    """Items of dev-en: Asterisk's English prompts (``tools/asterisk_corpus.py``), as WAVs.

    Natural US English (one woman), aligned by pocketsphinx; its phones carry no stress, so
    a schwa is scored as AH (as ARPAbet-39 merges it), more open than the real set's ``AX``.
    Empty, with a line on stderr, where the prompts or pocketsphinx are not installed.
    ``limit``: the first so many prompts only.
    """
    import dataclasses

    import asterisk_corpus

    if not asterisk_corpus.available():
        print(f"  dev-en: the Asterisk prompts are not installed (apt-get install "
              f"{' '.join(asterisk_corpus.PACKAGES)}; pip install pocketsphinx); D leaves it out",
              file=sys.stderr)
        return []
    utts = [dataclasses.replace(u, name="asterisk_" + u.name.removeprefix(
        asterisk_corpus.NAME_PREFIX).replace("/", "_")) for u in asterisk_corpus.load_set(limit)]
    return _written(utts, folder, "dev-en", "arpabet")


def dev_so_items(folder: Path) -> list[dict]:
    """Items of dev-so: speechocean762's 24 dev speakers (``tools/speechocean_corpus.py``), as WAVs.

    Natural read English of children and adults, women and men (non-native), aligned by
    pocketsphinx (phones without stress: a schwa is scored as AH). Never trained on. Empty, with
    a line on stderr, where ../shared/speech-train is not there.
    """
    import dataclasses

    import speechocean_corpus

    if not speechocean_corpus.available():
        print(f"  dev-so: {speechocean_corpus.CORPUS_DIR} not found; D leaves it out", file=sys.stderr)
        return []
    utts = [dataclasses.replace(u, name="so_" + u.name.removeprefix(
        speechocean_corpus.NAME_PREFIX).replace("/", "_")) for u in speechocean_corpus.load_set("dev")]
    return _written(utts, folder, "dev-so", "arpabet")


#: Sets of long recordings, built only when named in ``--sets``: dev-so-long (dev: dev-so's
#: utterances joined, LONG_SECONDS each) and real-long (../shared/speech's nine files joined).
LONG_SETS = ("dev-so-long", "real-long")
LONG_SECONDS = 180.0
#: Rate the long sets are written at, Hz (pocketsphinx's).
LONG_RATE = 16000


def _at_long_rate(path) -> np.ndarray:
    """A file's mono samples at :data:`LONG_RATE` through scipy's ``resample_poly``, the
    resampler the long sets were first written with: the scenes stay the same files whatever
    lipmotion resamples with (libsoxr since 2026-12-24), so their figures compare over time."""
    import soundfile as sf
    from scipy.signal import resample_poly

    from lipmotion.audio import DC_WINDOW_S, dc_offset

    x, rate = sf.read(str(path), dtype="float64", always_2d=True)
    x = x.mean(axis=1)
    x = x - dc_offset(x[: int(DC_WINDOW_S * rate)])  # as lipmotion.audio.load does
    if rate != LONG_RATE:
        g = np.gcd(rate, LONG_RATE)
        x = resample_poly(x, LONG_RATE // g, rate // g)
    return x.astype(np.float32)


def joined_items(items: list[dict], folder: Path, set_name: str, seconds: float = LONG_SECONDS,
                 seed: int = 0) -> list[dict]:
    """Long recordings made of ``items`` in order, as a scene of many lines is: each file about
    ``seconds`` long (the last one takes what is left), the lines 0.3-0.9 s apart (seeded),
    with their phones and transcripts joined; written to ``folder`` at :data:`LONG_RATE`."""
    import soundfile as sf

    folder.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(seed)
    groups: list[list[dict]] = [[]]
    total = 0.0
    for it in items:
        if total >= seconds:
            groups.append([])
            total = 0.0
        groups[-1].append(it)
        total += _duration(it) + 0.6
    if len(groups) > 1 and sum(_duration(it) for it in groups[-1]) < seconds / 2:
        tail = groups.pop()
        groups[-1] += tail
    out = []
    for k, group in enumerate(g for g in groups if g):
        parts, phones, texts, t = [], [], [], 0.0
        for it in group:
            x = _at_long_rate(it["wav"])
            gap = float(rng.uniform(0.3, 0.9))
            parts += [x, np.zeros(int(round(gap * LONG_RATE)), np.float32)]
            phones += [(a + t, b + t, lab) for a, b, lab in it["phones"]]
            end = t + x.size / LONG_RATE
            phones.append((max(end, phones[-1][1]), end + gap, "sil"))
            texts.append(it["text"].strip())
            t = end + gap
        wav = folder / f"{set_name}_{k:02d}.wav"
        sf.write(wav, np.concatenate(parts), LONG_RATE, subtype="PCM_16")
        out.append({"set": set_name, "name": wav.stem, "wav": wav, "phones": phones,
                    "labels": group[0]["labels"], "language": group[0]["language"],
                    "text": " ".join(texts)})
    return out


def real_items() -> list[dict]:
    """../shared/speech's files that have ARPAbet phones, as items."""
    items = []
    for ph in sorted((SHARED / "speech").glob("*/*.arpa.phones")):
        wav = ph.with_name(ph.name.replace(".arpa.phones", ".wav"))
        if wav.exists():
            items.append({"set": "real", "name": f"{ph.parent.name}/{wav.stem}", "wav": wav,
                          "phones": real_phones(ph), "labels": "arpabet", "language": "en-us",
                          "text": real_transcripts(ph.parent).get(wav.stem, "")})
    return items


def test_set(work: Path, dev: bool = False, wanted: set[str] | None = None) -> list[dict]:
    """The held-out synthetic set (written as WAV for the peers) and the real speech (+ the dev set);
    ``wanted``: only these sets are built (None: all but :data:`LONG_SETS`)."""
    want = (lambda name: wanted is None or name in wanted)  # noqa: E731
    long_wanted = set(LONG_SETS) & (wanted or set())
    items = []
    if dev:
        import festival_corpus
        import russian_corpus

        if want("dev"):
            items += _written(festival_corpus.synthesize_set("train-it"), work, "dev", "arpabet")
        if not any(want(s) for s in ("dev-ru", "dev-ru-noisy", "dev-ru-channel")):
            pass  # not asked for (--sets)
        elif russian_corpus.available():
            ru = russian_corpus.alignments("dev")
            ru_texts = russian_corpus._texts()
            items += [{"set": "dev-ru", "name": name, "wav": wav, "phones": phones, "labels": "arpabet",
                       "language": "ru",
                       "text": ru_texts.get(name.removeprefix(russian_corpus.NAME_PREFIX), "")}
                      for name, wav, phones in ru]
            items += _degraded_items(ru, work / "dev-ru-noisy", "noisy")
            items += _degraded_items(ru, work / "dev-ru-channel", "channel")
        else:
            print(f"  dev-ru: {russian_corpus.VOICE_DIR} not found (apt-get install "
                  f"{russian_corpus.PACKAGE}); D leaves out the Russian sets", file=sys.stderr)
        if want("dev-en"):
            items += dev_en_items(work / "dev-en")
        if want("dev-so") or "dev-so-long" in long_wanted:
            so = dev_so_items(work / "dev-so")
            items += so if want("dev-so") else []
            if "dev-so-long" in long_wanted and so:
                items += joined_items(so, work / "dev-so-long", "dev-so-long")
    if want("synthetic"):
        items += _written(espeak_corpus.synthesize_set("test"), work / "synthetic", "synthetic", "espeak")
    if SHARED.is_dir() and (want("real") or "real-long" in long_wanted):
        real = real_items()
        items += real if want("real") else []
        if "real-long" in long_wanted:
            items += joined_items(real, work / "real-long", "real-long")
    stems = [Path(it["wav"]).stem for it in items]
    if len(set(stems)) != len(stems):  # the peers write one <stem>.csv per file into one folder
        raise RuntimeError(f"two test files share a name: {sorted({s for s in stems if stems.count(s) > 1})}")
    return items


def run_lipmotion(items: list[dict], mode: str, face, profile=None, model=None,
                  cues: tuple[dict, dict] | None = None) -> tuple[dict, dict]:
    """lipmotion's openness and rounding per file, and the seconds it took (``model``: a frame
    model or its path, :func:`lipmotion.mapping.load_model`; None: the shipped one of ``mode``).

    ``cues``: a pair of dicts that also get each file's Rhubarb cues read back
    (:func:`cue_readback`) and the seconds of the track and the cues, from the same track.
    """
    out, secs = {}, {}
    for it in items:
        t0 = time.perf_counter()
        f = analyze(load(it["wav"], rate=ANALYSIS_RATE))
        track = map_features(f, profile=profile, mode=mode, model=model)
        mouth = face.rig.mouth_track(track)
        secs[it["name"]] = time.perf_counter() - t0
        openness = mouth.lip_gap_norm - mouth.rest_lip_gap / mouth.face_size
        rounding = 1.0 - mouth.mouth_width_norm  # narrower than at rest: rounded; wider: spread
        out[it["name"]] = (mouth.times, openness, rounding, rounding)
        if cues is not None:
            t1 = time.perf_counter()
            cues[0][it["name"]] = cue_readback(track, mouth, f.duration)
            cues[1][it["name"]] = secs[it["name"]] + time.perf_counter() - t1
    return out, secs


def shuffled_texts(items: list[dict]) -> dict[str, str]:
    """Per file, the transcript of another file of its set (the next one with a different text,
    in order): a wrong transcript, to score the fallback to the audio-only mapping."""
    out = {}
    for s in dict.fromkeys(it["set"] for it in items):
        group = [it for it in items if it["set"] == s and it.get("text")]
        for k, it in enumerate(group):
            for d in range(1, len(group)):
                other = group[(k + d) % len(group)]["text"]
                if other.strip().lower() != it["text"].strip().lower():
                    out[it["name"]] = other
                    break
    return out


def transcript_items(items: list[dict]) -> list[dict]:
    """The files that have a transcript (``text``)."""
    return [it for it in items if it.get("text")]


def run_transcript(items: list[dict], face, texts: dict[str, str] | None = None,
                   cues: tuple[dict, dict] | None = None) -> tuple[dict, dict, dict]:
    """lipmotion with the transcript (``lipsync(..., transcript=, language=)``, offline), scored
    as :func:`run_lipmotion`; ``texts``: a transcript per file instead of its own (the shuffled
    row). Returns outputs, seconds and, per file, its TranscriptAlignment."""
    import warnings

    from lipmotion.pipeline import speech_to_track_aligned

    out, secs, info = {}, {}, {}
    for it in items:
        text = (texts or {}).get(it["name"], it.get("text", ""))
        t0 = time.perf_counter()
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            # the file, as `lipmotion analyze --transcript` reads it: pocketsphinx gets its own
            # samples at 16 kHz, not the analysis rate's
            track, alignment = speech_to_track_aligned(Path(it["wav"]), transcript=text,
                                                       language=it["language"])
        mouth = face.rig.mouth_track(track)
        secs[it["name"]] = time.perf_counter() - t0
        rounding = 1.0 - mouth.mouth_width_norm
        out[it["name"]] = (mouth.times, mouth.lip_gap_norm - mouth.rest_lip_gap / mouth.face_size,
                           rounding, rounding)
        info[it["name"]] = alignment
        if cues is not None:
            t1 = time.perf_counter()
            cues[0][it["name"]] = cue_readback(track, mouth, track.duration, alignment)
            cues[1][it["name"]] = secs[it["name"]] + time.perf_counter() - t1
    return out, secs, info


def cue_readback(track, mouth, duration: float, alignment=None) -> tuple:
    """lipmotion's Rhubarb cues (``-f rhubarb-tsv``), read back through :data:`CUE_SHAPES`.

    What the cue files keep of the track: the cues lipmotion writes, held over their time
    spans, as (times, openness, rounding, lip shape = rounding - spread / 3). ``alignment``:
    the transcript mode's (``LipSyncResult.alignment``), which the cues read too.
    """
    from lipmotion.export.rhubarb import mouth_cues
    from lipmotion.result import LipSyncResult

    cues = mouth_cues(LipSyncResult(track, mouth, "", duration, alignment=alignment))
    return cues_on_grid([(c.start, c.end, c.value) for c in cues], duration)


def cues_on_grid(spans: list[tuple[float, float, str]], duration: float) -> tuple:
    """Mouth cues ``(start_s, end_s, shape)`` held over their spans on the 100-frame/s grid and
    read through :data:`CUE_SHAPES` (X where no cue is), as (times, openness, rounding, lip
    shape = rounding - spread / 3)."""
    times = np.arange(int(np.floor(duration * FRAME_RATE)) + 1) / FRAME_RATE
    table = np.tile(CUE_SHAPES["X"], (times.size, 1)).astype(float)
    for start, end, shape in spans:
        table[(times >= start) & (times < end)] = CUE_SHAPES[shape]
    return times, table[:, 0], table[:, 1], table[:, 1] - table[:, 2] / 3.0


def calibrated_profiles(work: Path) -> dict:
    """A speaker profile per held-out synthetic voice variant, as ``lipmotion calibrate`` makes it.

    The variant (m6, m7, f4, f5) says the five calibration vowels in English
    (:func:`espeak_corpus.held_vowels`); each is written as a WAV at -6 dB with a seeded
    -80 dBFS noise floor and the profile is :func:`lipmotion.mapping.calibrate.calibrate` of
    the five files. Returns ``{variant: Profile}``.
    """
    from lipmotion.mapping.calibrate import calibrate

    folder = work / "calibration"
    folder.mkdir(parents=True, exist_ok=True)
    profiles = {}
    for i, variant in enumerate(espeak_corpus.TEST_VARIANTS):
        files = {}
        for j, (v, (x, rate)) in enumerate(espeak_corpus.held_vowels(f"en-us+{variant}").items()):
            noise = np.random.default_rng(100 * i + j).standard_normal(x.size) * 1e-4
            files[v] = folder / f"{variant}_{v}.wav"
            espeak_corpus.write_wav(files[v], 0.5 * np.asarray(x, np.float64) + noise, rate)
        profiles[variant] = calibrate(files, name=variant)
    return profiles


def run_lipmotion_calibrated(items: list[dict], mode: str, face, profiles: dict) -> tuple[dict, dict]:
    """:func:`run_lipmotion`, each synthetic file with its voice variant's profile."""
    out, secs = {}, {}
    for it in items:
        o, t = run_lipmotion([it], mode, face, profile=profiles[it["voice"].split("+")[1]])
        out.update(o)
        secs.update(t)
    return out, secs


def _use_models(model: Path | None, offline_model: Path | None, model_dir: Path | None) -> None:
    """Put the given model files in place of the shipped ones (``--model``, ``--offline-model``,
    ``--model-dir``); a LipmotionError says what is wrong with one."""
    from lipmotion.mapping import model as frame_model

    files = {}
    if model_dir is not None:
        if not model_dir.is_dir():
            raise LipmotionError(f"--model-dir {model_dir}: no such folder; give one written by "
                                 "tools/train_mapping.py --out-dir")
        files = {mode: model_dir / name for mode, name in frame_model.MODEL_FILES.items()
                 if (model_dir / name).is_file()}
        if not files:
            raise LipmotionError(f"--model-dir {model_dir}: holds none of "
                                 f"{', '.join(frame_model.MODEL_FILES.values())}")
    if model is not None:
        files.update(causal=model, offline=model)
    if offline_model is not None:
        files["offline"] = offline_model
    for mode, path in files.items():
        m = frame_model.load_model(path, mode)
        frame_model._SHIPPED[mode] = m
        print(f"{mode} mode: {path} ({m.ahead} frames ahead)")


def run_oracle(items: list[dict], face) -> tuple[dict, dict]:
    """The ceiling of everything after the frame model: the phone targets themselves as its output.

    The per-frame (open, round, spread, closure) targets go through the same
    articulation, muscle dynamics and offline anticipation as the frame model's
    output, and the built-in head's mouth is measured as for lipmotion. What it
    misses is lost in the lip model, not in the acoustics.
    """
    from lipmotion.controls import N_MUSCLES, ControlTrack
    from lipmotion.mapping.articulation import control_targets
    from lipmotion.mapping.dynamics import DynamicsParams, MuscleDynamics
    from lipmotion.mapping.model import default_model

    model = default_model("offline")
    ahead = int(model.dynamics.get("anticipation_frames", 0))
    out, secs = {}, {}
    for it in items:
        t0 = time.perf_counter()
        f = analyze(load(it["wav"], rate=ANALYSIS_RATE))
        tg = frame_targets(it["phones"], f.times, labels=it["labels"])
        art = np.column_stack([tg.openness, tg.rounding, tg.spread, tg.closure.astype(float),
                               tg.labiodental.astype(float)])
        dyn = MuscleDynamics(DynamicsParams.default(float(model.dynamics.get("time_scale", 1.0))),
                             model.frame_rate)
        v = dyn.process(control_targets(art))
        v = np.vstack([v[ahead:], dyn.process(np.repeat(control_targets(art[-1:]), ahead, axis=0))])
        track = ControlTrack(f.times, v[:, :N_MUSCLES], v[:, N_MUSCLES], f.duration)
        mouth = face.rig.mouth_track(track)
        secs[it["name"]] = time.perf_counter() - t0
        rounding = 1.0 - mouth.mouth_width_norm
        out[it["name"]] = (mouth.times, mouth.lip_gap_norm - mouth.rest_lip_gap / mouth.face_size,
                           rounding, rounding)
    return out, secs


def run_baseline(items: list[dict]) -> tuple[dict, dict]:
    out, secs = {}, {}
    for it in items:
        t0 = time.perf_counter()
        f = analyze(load(it["wav"], rate=ANALYSIS_RATE))
        secs[it["name"]] = time.perf_counter() - t0
        out[it["name"]] = (f.times, np.sqrt(f.energy), None, None)
    return out, secs


def run_peer(name: str, items: list[dict], work: Path,
             spread_weight: float = SPREAD_WEIGHT) -> tuple[dict, dict] | None:
    py = PEERS_DIR / name / "bin" / "python"
    if not py.exists():
        print(f"  {name}: no venv at {py.parent.parent}; run benchmarks/peers/setup_venvs.sh",
              file=sys.stderr)
        return None
    outdir = work / name
    script = ROOT / "benchmarks" / "peers" / f"run_{name}.py"
    proc = subprocess.run([str(py), str(script), str(outdir), *[str(it["wav"]) for it in items]],
                          capture_output=True, text=True, timeout=1800)
    if proc.returncode != 0:
        print(f"  {name} failed:\n{proc.stderr[-2000:]}", file=sys.stderr)
        return None
    secs_by_wav = {}
    for line in proc.stdout.splitlines():
        if line.startswith("{"):
            d = json.loads(line)
            secs_by_wav[d["file"]] = d["seconds"]
    out, secs = {}, {}
    for it in items:
        data = np.loadtxt(outdir / f"{Path(it['wav']).stem}.csv", delimiter=",", skiprows=1, ndmin=2)
        # columns time, openness, rounding, spread: the lip shape is scored as rounded - spread
        out[it["name"]] = (data[:, 0], data[:, 1], data[:, 2], data[:, 2] - spread_weight * data[:, 3])
        secs[it["name"]] = secs_by_wav.get(str(it["wav"]), float("nan"))
    return out, secs


#: Rhubarb Lip Sync's binary (``bash benchmarks/peers/setup_venvs.sh`` puts it there).
RHUBARB = PEERS_DIR / "rhubarb" / "rhubarb"


def read_cues(path: Path, duration: float) -> tuple:
    """A Rhubarb TSV (``start<TAB>shape`` per cue, each to the next one's start) read back
    through :data:`CUE_SHAPES` on the 100-frame/s grid, as (times, openness, rounding, lip
    shape), as :func:`cue_readback` reads lipmotion's (:func:`cues_on_grid`)."""
    rows = [line.split("\t") for line in path.read_text().splitlines() if line.strip()]
    starts = [float(r[0]) for r in rows] + [np.inf]
    return cues_on_grid([(starts[k], starts[k + 1], row[1].strip()) for k, row in enumerate(rows)],
                        duration)


def run_rhubarb(items: list[dict], work: Path, dialog: bool = False) -> tuple[dict, dict] | None:
    """Rhubarb Lip Sync's cues for each file (``-f tsv``, extended shapes G, H, X), read back
    through :data:`CUE_SHAPES`, and its wall seconds per file: its pocketSphinx recognizer
    for English, its phonetic one for the other languages; ``dialog``: with the file's
    transcript (``--dialogFile``; English only, as Rhubarb reads it). Files below 16 kHz, which
    Rhubarb refuses, are given to it resampled to 16 kHz. None where it is not installed."""
    import soundfile as sf

    if not RHUBARB.exists():
        print(f"  rhubarb: not at {RHUBARB}; run benchmarks/peers/setup_venvs.sh", file=sys.stderr)
        return None
    folder = work / ("rhubarb-dialog" if dialog else "rhubarb")
    folder.mkdir(parents=True, exist_ok=True)
    out, secs = {}, {}
    for k, it in enumerate(items):
        english = it["language"].startswith("en")
        tsv = folder / f"{k:04d}.tsv"
        cmd = [str(RHUBARB), "-q", "-f", "tsv", "--extendedShapes", "GHX",
               "-r", "pocketSphinx" if english else "phonetic"]
        if dialog and english and it.get("text"):
            text = folder / f"{k:04d}.txt"
            text.write_text(it["text"] + "\n", encoding="utf-8")
            cmd += ["--dialogFile", str(text)]
        wav = Path(it["wav"])
        if sf.info(wav).samplerate < 16000:  # Rhubarb refuses to upsample: a 16-kHz copy
            wav = folder / f"{k:04d}.wav"
            sf.write(wav, load(it["wav"], rate=16000).samples, 16000, subtype="PCM_16")
        t0 = time.perf_counter()
        proc = subprocess.run([*cmd, str(wav), "-o", str(tsv)], capture_output=True,
                              text=True, timeout=1800)
        secs[it["name"]] = time.perf_counter() - t0
        if proc.returncode != 0:
            print(f"  rhubarb failed on {it['wav']}: {proc.stderr.strip()[-500:]}", file=sys.stderr)
            return None
        out[it["name"]] = read_cues(tsv, _duration(it))
    return out, secs


def evaluate(outputs: dict, secs: dict, items: list[dict],
             spread_weight: float = SPREAD_WEIGHT) -> dict[str, dict]:
    """Metrics per set (mean over files) for one tool (``spread_weight``: of r_shape's target)."""
    per_set: dict[str, list] = {}
    durations: dict[str, float] = {}
    spent: dict[str, float] = {}
    for it in items:
        times = np.arange(int(np.floor(_duration(it) * FRAME_RATE)) + 1) / FRAME_RATE
        tg = frame_targets(it["phones"], times, labels=it["labels"])
        tt, o, r, shape = outputs[it["name"]]
        o = np.interp(times, tt, o)
        r = np.interp(times, tt, r) if r is not None else None
        shape = np.interp(times, tt, shape) if shape is not None else None
        per_set.setdefault(it["set"], []).append(score(o, r, tg, shape, spread_weight))
        durations[it["set"]] = durations.get(it["set"], 0.0) + _duration(it)
        spent[it["set"]] = spent.get(it["set"], 0.0) + secs[it["name"]]
    result = {}
    for s, rows in per_set.items():
        m = {k: float(np.nanmean([row[k] for row in rows])) if any(
            np.isfinite(row[k]) for row in rows) else float("nan") for k in METRICS}
        m["RTF"] = spent[s] / durations[s]
        m["files"] = len(rows)
        m["per_file"] = {k: [row[k] for row in rows] for k in METRICS}
        m["closure_count"] = sum(row["_counts"]["closures"] for row in rows)
        result[s] = m
    return result


_DUR: dict = {}


def _duration(it: dict) -> float:
    key = str(it["wav"])
    if key not in _DUR:
        import soundfile as sf

        _DUR[key] = sf.info(key).duration
    return _DUR[key]


def print_table(results: dict[str, dict[str, dict]]) -> None:
    head = f"{'tool':<26}{'set':<13}" + "".join(f"{k:>11}" for k in METRICS) + f"{'RTF':>9}"
    print(head)
    print("-" * len(head))
    for s in ("synthetic", "real", *DEV_SETS, *LONG_SETS):
        counted = None
        for tool, res in results.items():
            if s not in res:
                continue
            m = counted = res[s]
            cells = "".join(f"{m[k]:>11.3f}" if np.isfinite(m[k]) else f"{'-':>11}" for k in METRICS)
            print(f"{tool:<26}{s:<13}{cells}{m['RTF']:>9.4f}")
        if counted is not None:  # how much one file or one closure weighs in the figures above
            print(f"{'':<26}{s + ' ':<13}({counted['files']} files, {counted['closure_count']} p/b/m scored; "
                  "each metric is the mean over the files)")
            print()
    for label, targets in (("target, track", TARGETS), ("target, cues read back", CUE_TARGETS)):
        tgt = "".join(f"{'>= ' + format(v, '.2f'):>11}" if v else f"{'':>11}" for v in targets.values())
        print(f"{label:<39}{tgt}")


#: Short column names of the tools in the ``--ci`` table.
SHORT_NAMES = {"lipmotion (causal)": "causal", "lipmotion cues (offline)": "cues off.",
               "lipmotion cues (causal)": "cues causal", "lipmotion cal. (offline)": "cal. offline",
               "lipmotion cal. (causal)": "cal. causal", "loudness baseline (RMS)": "RMS",
               "phone-target oracle": "oracle", "pylipsync 0.2.1": "pylipsync",
               "openfacefx 0.24 energy": "openfacefx", "rhubarb 1.13": "rhubarb",
               "rhubarb 1.13 dialog": "rhubarb dialog"}


def print_intervals(results: dict[str, dict[str, dict]], ours: str = "lipmotion (offline)") -> None:
    """95 % bootstrap intervals of ``ours`` and of its per-file lead over every other tool."""
    others = [t for t in results if t != ours]
    print(f"95 % intervals, bootstrap over the files of each set ({BOOTSTRAP_RESAMPLES} resamples, "
          f"seeded): {ours}, and its lead over each tool (+ = lipmotion ahead)")
    head = f"{'set':<15}{'metric':<12}{'lipmotion':>21}" + "".join(
        f"{'- ' + SHORT_NAMES.get(t, t):>24}" for t in others)
    print(head)
    print("-" * len(head))
    for s in ("synthetic", "real", *DEV_SETS):
        if s not in results[ours]:
            continue
        mine = results[ours][s]["per_file"]
        for k in METRICS:
            if not np.any(np.isfinite(mine[k])):
                continue
            lo, hi = bootstrap_interval(mine[k])
            cells = f"{f'{results[ours][s][k]:.3f} [{lo:.2f}, {hi:.2f}]':>21}"
            for t in others:
                d = lead(mine[k], results[t][s]["per_file"][k]) if s in results[t] else np.array([np.nan])
                if np.any(np.isfinite(d)):
                    lo, hi = bootstrap_interval(d)
                    cells += f"{f'{np.nanmean(d):+.3f} [{lo:+.2f}, {hi:+.2f}]':>24}"
                else:
                    cells += f"{'-':>24}"
            print(f"{s:<15}{k:<12}{cells}")
        print()


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--no-peers", action="store_true", help="skip pylipsync and openfacefx")
    ap.add_argument("--json", type=Path, help="also write the figures as JSON")
    ap.add_argument("--no-cues", action="store_true",
                    help="skip scoring lipmotion's Rhubarb cues read back (the track only: faster)")
    ap.add_argument("--oracle", action="store_true",
                    help="also score the phone targets driven through lipmotion's lip model "
                         "(the ceiling of the chain after the frame model)")
    ap.add_argument("--dev", action="store_true",
                    help="also score the dev sets (Festival's Italian speakers, held-out natural Russian, "
                         "the same in noise and through other channels) "
                         "and print the dev score D")
    ap.add_argument("--calibrated", action="store_true",
                    help="also score each held-out synthetic voice with its own speaker profile "
                         "(lipmotion calibrate of its five held vowels)")
    ap.add_argument("--model", type=Path, metavar="M.json",
                    help="score this mapping model file in both modes instead of the shipped ones")
    ap.add_argument("--offline-model", type=Path, metavar="O.json",
                    help="score this model file in offline mode (after --model, which then sets causal only)")
    ap.add_argument("--model-dir", type=Path, metavar="DIR",
                    help="score the models written by tools/train_mapping.py --out-dir DIR "
                         "(each mode's file there; a mode without one keeps the shipped model)")
    ap.add_argument("--ci", action="store_true",
                    help="also print 95 %% bootstrap intervals (over files) of lipmotion's figures "
                         "and of its lead over each tool")
    ap.add_argument("--spread-weight", type=float, default=SPREAD_WEIGHT, metavar="W",
                    help="weight of the spreading in the lip-shape target of r_shape, rounding - W * spread "
                         f"(default {SPREAD_WEIGHT:.3f})")
    ap.add_argument("--transcript", action="store_true",
                    help="also score the transcript-aided mode (offline) on every file with a "
                         "transcript, and the same with another file's transcript (the fallback)")
    ap.add_argument("--rhubarb", action="store_true",
                    help="also score Rhubarb Lip Sync (its cues read back as lipmotion's are; with "
                         "--transcript its dialog mode too): slow, about 0.6x real time on English")
    ap.add_argument("--sets", metavar="A,B", default=None,
                    help="score only these sets (e.g. dev-so,dev; synthetic, real and the --dev sets; "
                         "the long recordings dev-so-long (with --dev) and real-long only when named)")
    args = ap.parse_args(argv)
    if not 0.0 <= args.spread_weight <= 2.0:
        ap.error(f"--spread-weight {args.spread_weight}: give a weight from 0 to 2")
    w = args.spread_weight
    try:
        _use_models(args.model, args.offline_model, args.model_dir)
    except LipmotionError as e:
        ap.error(str(e))
    with tempfile.TemporaryDirectory(prefix="lipmotion-accuracy-") as tmp:
        work = Path(tmp)
        wanted = {x.strip() for x in args.sets.split(",")} if args.sets else None
        items = [it for it in test_set(work, dev=args.dev, wanted=wanted)
                 if wanted is None or it["set"] in wanted]
        n = {s: sum(1 for it in items if it["set"] == s) for s in ("synthetic", "real")}
        secs = {s: sum(_duration(it) for it in items if it["set"] == s) for s in n}
        print(f"test set: synthetic {n['synthetic']} files ({secs['synthetic']:.1f} s, voices "
              f"{', '.join(espeak_corpus.TEST_VARIANTS)}; {', '.join(espeak_corpus.TEST_LANGUAGES)}), "
              f"real {n['real']} files ({secs['real']:.1f} s)\n")
        face = load_face()
        results: dict[str, dict] = {}
        cue_results = {}  # printed after both tracks
        for mode in ("offline", "causal"):
            cues = None if args.no_cues else ({}, {})
            out, sp = run_lipmotion(items, mode, face, cues=cues)
            results[f"lipmotion ({mode})"] = evaluate(out, sp, items, w)
            if cues is not None:
                cue_results[f"lipmotion cues ({mode})"] = evaluate(*cues, items, w)
        results.update(cue_results)
        if args.calibrated:
            profiles = calibrated_profiles(work)
            synthetic = [it for it in items if it["set"] == "synthetic"]
            for mode in ("offline", "causal"):
                out, sp = run_lipmotion_calibrated(synthetic, mode, face, profiles)
                results[f"lipmotion cal. ({mode})"] = evaluate(out, sp, synthetic, w)
        if args.transcript:
            with_text = transcript_items(items)
            cues = None if args.no_cues else ({}, {})
            out, sp, info = run_transcript(with_text, face, cues=cues)
            results["transcript (offline)"] = evaluate(out, sp, with_text, w)
            if cues is not None:
                results["transcript cues (offline)"] = evaluate(*cues, with_text, w)
            shuffled = shuffled_texts(with_text)
            wrong = [it for it in with_text if it["name"] in shuffled]
            out, sp, info_wrong = run_transcript(wrong, face, shuffled)
            results["transcript, shuffled"] = evaluate(out, sp, wrong, w)
            for label, got in (("transcript", info), ("shuffled", info_wrong)):
                for s in dict.fromkeys(it["set"] for it in with_text):
                    al = [got[it["name"]] for it in with_text if it["set"] == s and it["name"] in got]
                    if al:
                        methods = sorted({a.method for a in al})
                        print(f"  {label:<10} {s:<14} {len(al):>4} files, aligned by "
                              f"{'/'.join(methods)}, transcript drives "
                              f"{100 * np.mean([a.coverage for a in al]):.1f} % of the frames")
            print()
        if args.rhubarb:
            got = run_rhubarb(items, work)
            if got is not None:
                results["rhubarb 1.13"] = evaluate(*got, items, w)
            if args.transcript:
                english = [it for it in transcript_items(items) if it["language"].startswith("en")]
                got = run_rhubarb(english, work, dialog=True)
                if got is not None:
                    results["rhubarb 1.13 dialog"] = evaluate(*got, english, w)
        out, sp = run_baseline(items)
        results["loudness baseline (RMS)"] = evaluate(out, sp, items, w)
        if args.oracle:
            out, sp = run_oracle(items, face)
            results["phone-target oracle"] = evaluate(out, sp, items, w)
        if not args.no_peers:
            for peer, label in (("pylipsync", "pylipsync 0.2.1"),
                                ("openfacefx", "openfacefx 0.24 energy")):
                got = run_peer(peer, items, work, w)
                if got is not None:
                    results[label] = evaluate(*got, items, w)
    print_table(results)
    if args.ci:
        print()
        print_intervals(results)
    dev_sets = [s for s in DEV_SETS if s in results["lipmotion (offline)"]]
    if args.dev and dev_sets:
        for label, metrics in (("dev score D", D_METRICS),
                               ("as scored before r_shape, with r_round: D", DEV_METRICS_ROUND)):
            d = {s: [np.mean([results[f"lipmotion ({mode})"][s][k] for k in metrics])
                     for mode in ("offline", "causal")] for s in dev_sets}
            parts = ", ".join(f"{s} {np.mean(v):.4f} (offline {v[0]:.4f}, causal {v[1]:.4f})"
                              for s, v in d.items())
            d4 = [np.mean(v) for k, v in d.items() if k in DEV_SETS_D4]
            d5 = [np.mean(v) for k, v in d.items() if k in DEV_SETS_D5]
            d4_text = (f" (D5, without dev-so: {np.mean(d5):.4f}; D4, without dev-en too: "
                       f"{np.mean(d4):.4f})" if len(d5) == len(DEV_SETS_D5) else "")
            print(f"{label} = {np.mean([np.mean(v) for v in d.values()]):.4f}{d4_text}: {parts}")
    if args.json:
        args.json.write_text(json.dumps(results, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
