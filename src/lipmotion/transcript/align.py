"""Forced alignment of a transcript to a recording: pocketsphinx (US English) or DTW (any
language espeak-ng speaks).

Both return :class:`Alignment`: contiguous phone segments over the recording, their labels
(ARPAbet for pocketsphinx, espeak-ng mnemonics for DTW), and a per-frame alignment cost that
:mod:`lipmotion.transcript` reads, beside the speech/silence agreement, to find where the
alignment is poor.

* **pocketsphinx** (``method="pocketsphinx"``): its bundled US English acoustic model and
  CMUdict. Words CMUdict lacks are spelt by espeak-ng (en-us) and its phonemes mapped to
  ARPAbet (:data:`ESPEAK_TO_ARPABET`), so no word is ever fatal. Two passes, as
  :mod:`lipmotion.train.corpus` aligns its corpora: words, then phones within them (10-ms frames).
* **DTW** (``method="dtw"``): espeak-ng says the transcript in ``language`` with its phoneme
  events (the phone times of the synthetic speech are known); both recordings are analysed by
  :func:`lipmotion.features.analyze` (11,025 Hz, 100 frames/s), their silent frames dropped, and
  the rest matched by dynamic time warping on the frame model's articulatory outputs and the
  LPC cepstrum (:func:`_dtw_inputs`; :func:`dtw_path`, slopes 1/2..2). Each recording frame takes the phone of the
  synthetic frame it is matched to. espeak-ng is first run at its default rate, then again
  at the rate that makes its speech as long as the recording's.
"""

from __future__ import annotations

import contextlib
import re
from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np

from ..audio import ANALYSIS_RATE, Audio, resample, resampled_length
from ..errors import LipmotionError
from ..features import analyze, frame_centres, speech_band_db
from ..mapping.mapper import frame_outputs
from ..mapping.model import LevelParams, LevelTracker, model_or_default
from .espeak import Espeak

#: Frames per second of every alignment (pocketsphinx's and the analysis's hop, 10 ms).
FRAME_RATE = 100.0
#: pocketsphinx's sample rate, Hz.
PS_RATE = 16000

#: espeak-ng (en-us) mnemonics, with length/stress marks stripped, -> ARPAbet; for spelling
#: words CMUdict lacks. A mnemonic not here maps by its first character, else to AH.
ESPEAK_TO_ARPABET: dict[str, str] = {
    "a": "AE", "&": "AE", "A": "AA", "A@": "AA R", "0": "AA", "aI": "AY", "aU": "AW", "a#": "AH",
    "E": "EH", "e@": "EH R", "eI": "EY", "e": "EY", "i": "IY", "I": "IH", "I@": "IH R", "i@": "IH R",
    "@": "AH", "@L": "AH L", "3": "ER", "O": "AO", "O@": "AO R", "OI": "OY", "oU": "OW", "o": "OW",
    "o@": "AO R", "U": "UH", "U@": "UH R", "u": "UW", "V": "AH",
    "p": "P", "b": "B", "t": "T", "d": "D", "k": "K", "g": "G", "f": "F", "v": "V", "T": "TH",
    "D": "DH", "s": "S", "z": "Z", "S": "SH", "Z": "ZH", "tS": "CH", "dZ": "JH", "h": "HH",
    "m": "M", "n": "N", "N": "NG", "l": "L", "r": "R", "w": "W", "j": "Y", "t#": "T", "?": "T",
    "x": "K", "C": "HH",
}


@dataclass(frozen=True)
class Alignment:
    """Phones of a transcript placed on a recording.

    Attributes
    ----------
    phones : list of (start_s, end_s, label)
        Contiguous segments from 0 to the recording's end; ``sil`` for pauses.
    labels : {"arpabet", "espeak"}
        The label set of ``phones`` (:func:`lipmotion.mapping.phones.frame_targets`).
    method : {"pocketsphinx", "dtw"}
    frame_cost : ndarray (T,)
        Per 10-ms frame, how badly the aligned phone fits the sound there, 0 (fits) upwards,
        in the method's own units (pocketsphinx: minus its acoustic log score per frame; DTW:
        the distance of the z-scored features to the matched synthetic frame less that to the
        nearest synthetic frame in the band); 0 in pauses.
    unknown_words : tuple of str
        Words the dictionary lacked (pocketsphinx: spelt by espeak-ng).
    pieces : int
        Pieces the recording was aligned in (:func:`align_in_pieces`; 1: whole).
    words : int
        Words of the transcript it placed (0: not counted).
    placed_by : str
        What put each piece's words (in pieces): ``"subtitles"`` (their cue times,
        :func:`cue_anchors`) or ``"espeak-ng"`` (:func:`word_anchors`); "" for one piece.
    instead : str
        Why DTW aligned US English (pocketsphinx not installed, or it could not place the
        words); "" otherwise.
    """

    phones: list
    labels: str
    method: str
    frame_cost: np.ndarray
    unknown_words: tuple = ()
    pieces: int = 1
    words: int = 0
    placed_by: str = ""
    instead: str = ""


_WORD = re.compile(r"[^\W_]+(?:'[^\W_]+)*")


def word_spans(text: str) -> list[tuple[int, int]]:
    """Where each word of :func:`words_of` is in ``text``: (first character, last + 1)."""
    return [m.span() for m in _WORD.finditer(text)]


def words_of(text: str) -> list[str]:
    """The transcript's words, lower case (letters, digits, apostrophes; everything else splits)."""
    return [m.group().lower() for m in _WORD.finditer(text)]


def _strip(label: str) -> str:
    return "".join(ch for ch in label if ch not in ":;'0123456789,^~-") or label


def espeak_to_arpabet(phonemes: list[str]) -> list[str]:
    """espeak-ng en-us mnemonics -> ARPAbet phones (:data:`ESPEAK_TO_ARPABET`)."""
    out: list[str] = []
    for p in phonemes:
        core = "a#" if p.startswith("a#") else "t#" if p.startswith("t#") else _strip(p)
        arpa = ESPEAK_TO_ARPABET.get(core) or ESPEAK_TO_ARPABET.get(core[:2]) \
            or ESPEAK_TO_ARPABET.get(core[:1]) or "AH"
        out += arpa.split()
    return out


class PocketsphinxAligner:
    """pocketsphinx's forced alignment with its bundled US English model and CMUdict.

    One decoder per instance (creating it reads the acoustic model and CMUdict: about 0.1-0.2
    s); reuse it. Raises LipmotionError when pocketsphinx is not installed.
    """

    def __init__(self) -> None:
        try:
            from pocketsphinx import Decoder
        except ImportError:
            raise LipmotionError("transcript mode for US English needs pocketsphinx: "
                                 'pip install "lipmotion[transcript]"') from None
        # no language model: every search here is a grammar or an alignment of known words
        # (loading the bundled one took 0.5 s of every start)
        self.decoder = Decoder(samprate=PS_RATE, bestpath=False, loglevel="FATAL", lm=None)
        self._added: dict[str, str] = {}

    def knows(self, word: str) -> bool:
        """Whether CMUdict has ``word`` (lower case), not counting the spellings added here."""
        return word not in self._added.values() and self.decoder.lookup_word(word) is not None

    def word_ids(self, words: list[str]) -> tuple[list[str], list[str]]:
        """Dictionary entries for ``words`` (adding espeak-ng spellings of unknown ones), and
        the unknown words."""
        ids, unknown = [], []
        for w in words:
            if self.knows(w):
                ids.append(w)
                continue
            unknown.append(w)
            if w not in self._added:
                arpa = espeak_to_arpabet(Espeak().phonemes(w, "en-us")) or ["AH"]
                wid = f"oov{len(self._added)}"
                self.decoder.add_word(wid, " ".join(arpa), True)
                self._added[w] = wid
            ids.append(self._added[w])
        return ids, unknown

    @staticmethod
    def _pcm(samples16: np.ndarray) -> bytes:
        return (np.clip(samples16, -1, 1) * 32767).astype("<i2").tobytes()

    def _decode(self, pcm: bytes) -> None:
        d = self.decoder
        d.start_utt()
        d.process_raw(pcm, full_utt=True)
        d.end_utt()

    def segments(self, samples16: np.ndarray, ids: list[str], fixed: int | None = None
                 ) -> tuple[list[tuple[int, int, str, int]], int] | None:
        """pocketsphinx's phone segments of the dictionary entries ``ids`` in ``samples16``
        (float32 mono at 16,000 Hz): (start frame, frames, its phone name, its acoustic score),
        and how many of ``ids`` they hold; None if it fails.

        Two passes: words, then phones within them. ``fixed``: only the first ``fixed`` entries
        must be there; the recording may end after any later one (pocketsphinx's search of a
        grammar of ``ids`` in order that may end after each of them decides).
        """
        pcm = self._pcm(samples16)
        d = self.decoder
        n = len(ids)
        # a fresh front end (noise estimate, cepstral mean): an alignment does not depend on
        # what this decoder aligned before (another file of a batch, the piece before)
        d.reinit_feat()
        try:
            if fixed is None or fixed >= n:
                d.set_align_text(" ".join(ids))
            else:  # no epsilon arcs: a grammar with them cannot be aligned phone by phone
                arcs = [(i, i + 1, 1.0, w) for i, w in enumerate(ids[:-1])]
                arcs += [(i, n, 1.0, ids[i]) for i in range(max(fixed - 1, 0), n)]
                # the decoder does not own the grammar: keep it alive while it is searched
                self._grammar = d.create_fsg("piece", 0, n, arcs)
                d.add_fsg("piece", self._grammar)
                d.activate_search("piece")
            self._decode(pcm)
            if d.hyp() is None:
                return None
            if fixed is not None and fixed < n:
                k = sum(1 for seg in d.seg() if not seg.word.startswith(("<", "[", "+", "(")))
                d.set_align_text(" ".join(ids[:k]))
                self._decode(pcm)
            d.set_alignment()
            self._decode(pcm)
            alignment = d.get_alignment()  # its words and phones live in it: read them here
            segs, held = [], 0
            for w in alignment:
                held += not w.name.startswith(("<", "[", "+", "("))
                segs += [(p.start, p.duration, p.name, p.score) for p in w]
        except RuntimeError:
            return None
        return segs, held

    def align(self, samples16: np.ndarray, words: list[str], fixed: int | None = None
              ) -> Alignment | None:
        """Align ``words`` to ``samples16`` (float32 mono at 16,000 Hz); None if it fails.
        ``fixed``: only the first ``fixed`` words must be there (:meth:`segments`); the
        Alignment's ``words`` says how many are."""
        ids, unknown = self.word_ids(words)
        got = self.segments(samples16, ids, fixed)
        if got is None:
            return None
        segs, held = got
        n = int(np.ceil(samples16.size / PS_RATE * FRAME_RATE))
        cost = np.zeros(n)
        phones: list[tuple[float, float, str]] = []
        for start, dur, name, score in segs:
            if dur <= 0:
                continue
            lab = "sil" if name in ("SIL", "+NSN+", "+SPN+") else name
            s, e = start / FRAME_RATE, (start + dur) / FRAME_RATE
            if lab != "sil":
                cost[start: start + dur] = -float(score) / dur
            if phones and lab == "sil" and phones[-1][2] == "sil":
                phones[-1] = (phones[-1][0], e, "sil")
            else:
                phones.append((s, e, lab))
        if not phones:
            return None
        duration = samples16.size / PS_RATE
        if phones[-1][1] < duration:
            phones.append((phones[-1][1], duration, "sil"))
        return Alignment(phones, "arpabet", "pocketsphinx", cost,
                         tuple(sorted(set(unknown) & set(words[:held]))), words=held)


def _shift_into(out: np.ndarray, acc_row: np.ndarray, off: int) -> np.ndarray:
    """``out[w] = acc_row[w + off]`` where that is inside the row's band, inf elsewhere (the
    band's cells of a row before, seen from a row whose band starts ``off`` columns later)."""
    out.fill(np.inf)
    width = out.size
    a, b = max(0, -off), min(width, width - off)
    if a < b:
        out[a:b] = acc_row[a + off: b + off]
    return out


def dtw_path(x: np.ndarray, y: np.ndarray, band: int | None = None,
             centre: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Dynamic time warping of sequences ``x`` (N, d) and ``y`` (M, d), Euclidean frame cost.

    Steps (1, 1), (1, 2) and (2, 1) (local slopes 1/2..2, so each row depends only on the two
    rows before it), within ``band`` columns of ``centre`` (N,), the column each row is
    expected near (default: the straight line from (0, 0) to (N - 1, M - 1); ``band`` default:
    all columns, up to 2000). Returns, per row i, the matched column ``j[i]`` (rows skipped by
    a (2, 1) step take their neighbour's column), the frame cost there, and the row's smallest
    frame cost within the band (what the row would cost matched freely, in any order).
    Memory: N x (2 band + 1) x 9 bytes.
    """
    n, m = len(x), len(y)
    if n == 0 or m == 0:
        return np.zeros(n, int), np.zeros(n), np.zeros(n)
    band = min(m, 2000) if band is None else int(band)
    band = max(band, 8)
    if centre is None:
        centre = np.round(np.arange(n) * ((m - 1) / max(n - 1, 1))).astype(int)
    lo = np.clip(np.asarray(centre, int) - band, 0, m)
    width = 2 * band + 1
    inf = np.float32(np.inf)
    acc = np.full((n, width), inf, np.float32)
    step = np.zeros((n, width), np.int8)  # 0: (1,1), 1: (1,2), 2: (2,1)
    local = np.full((n, width), inf, np.float32)
    yy = np.sum(y * y, axis=1)
    # the three ways into a row's cells, and which is cheapest (the first of equals)
    via = [np.empty(width, np.float32) for _ in range(3)]
    take = np.empty(width, bool)
    c = np.empty(width)
    for i in range(n):
        a, b = int(lo[i]), min(int(lo[i]) + width, m)
        c[b - a:] = np.inf
        # 2 (y x), not (2 y) x: the same to the bit (a power of two scales exactly)
        d = np.maximum(yy[a:b] - 2 * (y[a:b] @ x[i]) + x[i] @ x[i], 0.0)
        np.sqrt(d, out=c[: b - a])
        local[i] = c
        if i == 0:
            if a == 0:
                acc[0, 0] = c[0]
            continue
        d1 = _shift_into(via[0], acc[i - 1], a - int(lo[i - 1]) - 1)
        d2 = _shift_into(via[1], acc[i - 1], a - int(lo[i - 1]) - 2)
        if i >= 2:
            d3 = _shift_into(via[2], acc[i - 2], a - int(lo[i - 2]) - 1)
        else:  # no row two before the second
            d3 = via[2]
            d3.fill(np.inf)
        s = step[i]
        np.less(d2, d1, out=take)
        s[take] = 1
        np.minimum(d1, d2, out=d1)
        np.less(d3, d1, out=take)
        s[take] = 2
        np.minimum(d1, d3, out=d1)
        acc[i] = c + d1
    # backtrack from (n - 1, m - 1)
    j = np.zeros(n, int)
    cost = np.zeros(n)
    i, col = n - 1, m - 1
    if not np.isfinite(acc[i, col - lo[i]] if 0 <= col - lo[i] < width else inf):
        # the end is outside the band or unreachable: end at the best column of the last row
        col = int(lo[i] + np.argmin(acc[i]))
    while i >= 0:
        k = col - lo[i]
        if not (0 <= k < width and np.isfinite(acc[i, k])):
            # off every path (sequences too unequal for the slopes, e.g. another text's
            # speech): go on from the row's best cell left of here; the result is a poor match
            ok = np.isfinite(acc[i]) & (lo[i] + np.arange(width) <= col)
            k = int(np.argmin(np.where(ok, acc[i], inf))) if ok.any() else int(np.clip(k, 0, width - 1))
            col = int(lo[i] + k)
        j[i], cost[i] = col, local[i, k]
        if i == 0:
            break
        s = step[i, k]
        if s == 0:
            i, col = i - 1, col - 1
        elif s == 1:
            i, col = i - 1, col - 2
        else:
            j[i - 1], cost[i - 1] = col, local[i - 1, col - lo[i - 1]] if 0 <= col - lo[i - 1] < width else 0.0
            i, col = i - 2, col - 1
        col = max(col, 0)
    j = np.minimum(j, m - 1)
    cost = np.where(np.isfinite(cost), cost, 0.0)
    return j, cost.astype(np.float64), local.min(axis=1).astype(np.float64)


#: Above this many cells (rows x band width) :func:`warp` solves the DTW coarse to fine.
DTW_MAX_CELLS = 3_000_000
#: Coarse-to-fine: frames averaged per coarse frame, and the band (fine frames) around the
#: coarse path within which the fine path is sought.
DTW_COARSE = 4
DTW_REFINE_BAND = 100


def _blocks(a: np.ndarray, k: int) -> np.ndarray:
    n = -(-len(a) // k) * k
    padded = np.concatenate([a, np.repeat(a[-1:], n - len(a), axis=0)])
    return padded.reshape(-1, k, a.shape[1]).mean(axis=1)


def warp(x: np.ndarray, y: np.ndarray, band: int,
         max_cells: int = DTW_MAX_CELLS) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """:func:`dtw_path` in bounded memory: where N x (2 band + 1) exceeds ``max_cells``, the
    path of the sequences averaged over :data:`DTW_COARSE` frames (recursively) is followed
    within :data:`DTW_REFINE_BAND` frames (as FastDTW does)."""
    n, m = len(x), len(y)
    if n * (2 * band + 1) <= max_cells or min(n, m) < 8 * DTW_COARSE:
        return dtw_path(x, y, band)
    return dtw_path(x, y, min(DTW_REFINE_BAND, band), centre=coarse_path(x, y, band, max_cells))


def coarse_path(x: np.ndarray, y: np.ndarray, band: int,
                max_cells: int = DTW_MAX_CELLS) -> np.ndarray:
    """The :func:`warp` of ``x`` and ``y`` averaged over :data:`DTW_COARSE` frames, put back on
    ``x``'s frames: per row of ``x``, a column of ``y`` good to about ``DTW_COARSE`` frames."""
    k = DTW_COARSE
    jc, _, _ = warp(_blocks(x, k), _blocks(y, k), max(band // k, 8), max_cells)
    return np.clip(jc[np.arange(len(x)) // k] * k + k // 2, 0, len(y) - 1)


#: Silent gaps shorter than this inside speech stay in the DTW, seconds. 0: every frame without
#: sound is left out (on the Festival Italian dev set, r of the aligned phones' openness targets
#: with the true ones: 0.922 at 0, 0.917 at 0.04 s, 0.901 at 0.08 s, 0.893 at 0.15 s).
DTW_GAP_S = 0.0
#: espeak-ng speaking rates the DTW synthesis may use, words/min.
DTW_RATE_RANGE = (80, 450)
#: The synthesis is said again at the matched rate when its speech is this much longer or
#: shorter than the recording's (ratio of speech frames).
DTW_RATE_TOLERANCE = (0.85, 1.18)
#: Weights of the DTW's features (:func:`_dtw_inputs`). On the Festival Italian dev set (20
#: files, the openness targets of the aligned phones against those of the true ones): cepstrum
#: and level alone r 0.845, the frame model's outputs 0.893, with the cepstrum at 0.3 0.893.
DTW_ART_WEIGHT = 2.0
DTW_CEPSTRUM_WEIGHT = 0.3


def close_gaps(mask: np.ndarray, frames: int) -> np.ndarray:
    """``mask`` with its False runs shorter than ``frames`` between True frames set True."""
    out = mask.copy()
    idx = np.flatnonzero(mask)
    if idx.size < 2:
        return out
    gaps = np.flatnonzero(np.diff(idx) > 1)
    for g in gaps:
        a, b = idx[g], idx[g + 1]
        if b - a - 1 < frames:
            out[a + 1: b] = True
    return out


def _zscore(a: np.ndarray) -> np.ndarray:
    return (a - a.mean(axis=0)) / np.maximum(a.std(axis=0), 1e-6)


def _dtw_inputs(features, speech: np.ndarray, model=None,
                outputs: np.ndarray | None = None) -> np.ndarray:
    """Per speech frame, the DTW's features: the frame model's four articulatory outputs (open,
    round, spread, closure: speaker-independent by training) z-scored and weighted
    :data:`DTW_ART_WEIGHT`, beside the z-scored LPC cepstrum (12) weighted
    :data:`DTW_CEPSTRUM_WEIGHT`; z-scores over the speech frames. ``outputs``: the model's
    outputs for every frame (:func:`~lipmotion.mapping.mapper.frame_outputs`), if computed."""

    if not speech.any():
        return np.zeros((0, 16))
    if outputs is None:
        outputs = frame_outputs(features, model_or_default(model, "offline"))
    art = outputs[:, :4][speech]
    c = np.asarray(features.lpcc[:, :12], np.float64)[speech]
    return np.hstack([DTW_ART_WEIGHT * _zscore(art), DTW_CEPSTRUM_WEIGHT * _zscore(c)])


def loudness(features, model=None, profile=None) -> np.ndarray:
    """The mapping's loudness per frame (0 in silence .. 1 at the speech level): its level
    tracker (:class:`lipmotion.mapping.model.LevelTracker`) with ``model``'s settings."""

    model = model_or_default(model, "offline")
    level = LevelParams(**(model.dynamics.get("level", {}) or {}))
    level.initial_peak_db = getattr(profile, "speech_db", None)
    loud, _ = LevelTracker(level, model.frame_rate).process(
        speech_band_db(features.energy_db, features.lpc, features.rate))
    return loud


def _synth(text: str, language: str, rate_wpm: int):
    """espeak-ng's speech of ``text``, not analysed yet: (samples, their rate), its phones, the
    phone of each analysis frame (-1 in pauses) and the frame where each word of
    :func:`words_of` starts (-1: no event for it). The frames are those :func:`analyze` gives
    the speech at the analysis rate, so the rate can be judged before any analysis."""
    return _synth_later(text, language, rate_wpm).result()


def _synth_later(text: str, language: str, rate_wpm: int):
    """:func:`_synth`, its speech said by a child forked now; ``result()`` gives it."""
    return Espeak().synthesize_words_later(text, language, rate_wpm).then(
        lambda said: _synth_frames(text, *said))


def _synth_frames(text: str, x: np.ndarray, rate: int, phones: list, starts: list):
    """:func:`_synth`'s result from espeak-ng's speech, phones and word starts."""
    times = frame_centres(resampled_length(x.size, rate, ANALYSIS_RATE), ANALYSIS_RATE,
                          FRAME_RATE) / ANALYSIS_RATE
    frame_phone = np.full(times.size, -1)
    for k, (s, e, lab) in enumerate(phones):
        if lab != "sil":
            frame_phone[(times >= s) & (times < e)] = k
    spans = word_spans(text)
    word_frame = np.full(len(spans), -1)
    ends = np.array([e for _, e in spans])
    for t, char in starts:
        w = int(np.searchsorted(ends, char, side="right"))
        if w < len(spans) and spans[w][0] <= char and word_frame[w] < 0:
            word_frame[w] = min(int(round(t * FRAME_RATE)), times.size - 1)
    return (x, rate), phones, frame_phone, word_frame


#: espeak-ng's first speaking rate for the DTW's synthesis, words/min.
DTW_FIRST_RATE = 175
#: The synthesis at DTW_FIRST_RATE being said ahead (:func:`synthesis_ahead`), by (text, language).
_AHEAD: dict = {}


@contextlib.contextmanager
def synthesis_ahead(text: str, language: str) -> Iterator[None]:
    """Within the block, espeak-ng says ``text`` at :data:`DTW_FIRST_RATE` in a child process
    forked on entry, so the recording is analysed meanwhile; :func:`_match` takes the speech
    from there. The same speech as said when needed; nothing is kept after. The child is
    forked here, in the calling thread, before the analysis: a fork from a thread of its own
    while the analysis runs could leave an OpenBLAS call of the analysis waiting for good."""
    key = (text, language)
    _AHEAD[key] = _synth_later(text, language, DTW_FIRST_RATE)
    try:
        yield
    finally:
        left = _AHEAD.pop(key, None)
        if left is not None:  # not needed after all: stop the child
            left.close()


def _match(features, speech: np.ndarray, text: str, language: str, model=None,
           coarse: bool = False, outputs: np.ndarray | None = None):
    """DTW of the recording's ``speech`` frames to those of espeak-ng saying ``text``.

    espeak-ng speaks at :data:`DTW_FIRST_RATE` (said ahead within :func:`synthesis_ahead`), then
    again at the rate that makes its speech as long as the recording's
    (:data:`DTW_RATE_TOLERANCE`). ``coarse``: match frames averaged over
    :data:`DTW_COARSE` (a path good to about 40 ms, for anchors). Returns, per speech frame,
    the matched synthetic speech frame, its cost and the band's least cost; the synthesis's
    phones, the phone of each of its frames, its speech frames and the frame where each word
    starts (:func:`_synth`); None without speech on either side. ``outputs``: the recording's
    frame model outputs, if computed (:func:`_dtw_inputs`).
    """
    if speech.sum() < 3:
        return None
    x = _dtw_inputs(features, speech, model, outputs)
    rate = DTW_FIRST_RATE
    for attempt in range(2):
        ahead = _AHEAD.pop((text, language), None) if rate == DTW_FIRST_RATE else None
        got = ahead.result() if ahead is not None else _synth(text, language, rate)
        (samples, sample_rate), phones, frame_phone, word_frame = got
        syn = frame_phone >= 0
        if syn.sum() < 3:
            return None
        ratio = syn.sum() / speech.sum()  # > 1: the synthesis is slower than the speaker
        if attempt == 0 and not DTW_RATE_TOLERANCE[0] < ratio < DTW_RATE_TOLERANCE[1]:
            rate = int(np.clip(round(rate * ratio), *DTW_RATE_RANGE))
            continue
        break
    f = analyze(Audio(resample(samples, sample_rate, ANALYSIS_RATE), ANALYSIS_RATE))
    y = _dtw_inputs(f, syn, model)
    band = int(min(max(100, 0.15 * len(y)), 1500))
    if coarse and min(len(x), len(y)) >= 8 * DTW_COARSE:
        j, cost, free = coarse_path(x, y, band), np.zeros(len(x)), np.zeros(len(x))
    else:
        j, cost, free = warp(x, y, band)
    return j, cost, free, phones, frame_phone, syn, word_frame


def dtw_align(features, speaking: np.ndarray, text: str, language: str,
              model=None, outputs: np.ndarray | None = None) -> Alignment | None:
    """Align ``text`` spoken in ``language`` to a recording's features by DTW (module notes).

    Parameters
    ----------
    features : Features
        The recording's analysis (:func:`lipmotion.features.analyze`, 100 frames/s).
    speaking : ndarray bool (T,)
        Frames with sound (the mapping's loudness > 0); silent gaps of at least
        :data:`DTW_GAP_S` are left out of the match and come out as ``sil``.
    text : str
    language : str
        An espeak-ng voice name (``de``, ``es``, ``fr-fr`` ...).
    model : FrameModel, optional
        The frame model whose outputs are matched (default: the shipped offline one).
    outputs : ndarray (T, 5), optional
        That model's outputs on the recording (:func:`~lipmotion.mapping.mapper.frame_outputs`),
        if already computed.

    Returns
    -------
    Alignment or None
        None when the recording has no speech or espeak-ng says nothing for the text.
    """
    speech = close_gaps(np.asarray(speaking, bool), int(round(DTW_GAP_S * FRAME_RATE)))
    got = _match(features, speech, text, language, model, outputs=outputs)
    if got is None:
        return None
    j, cost, free, phones, frame_phone, syn, _ = got
    phone_of = frame_phone[syn][j]
    n = features.n_frames
    times = np.asarray(features.times)
    label = np.full(n, -1)
    label[np.flatnonzero(speech)] = phone_of
    frame_cost = np.zeros(n)
    frame_cost[speech] = cost - free
    out: list[tuple[float, float, str]] = []
    hop = 1.0 / FRAME_RATE
    k = 0
    while k < n:
        e = k
        while e + 1 < n and label[e + 1] == label[k]:
            e += 1
        start = 0.0 if k == 0 else float(times[k])
        end = float(features.duration) if e + 1 >= n else float(times[e + 1])
        lab = "sil" if label[k] < 0 else phones[label[k]][2]
        if out and out[-1][2] == lab == "sil":
            out[-1] = (out[-1][0], end, "sil")
        elif end > start:
            out.append((start, max(end, start + hop * 0.5), lab))
        k = e + 1
    return Alignment(out, "espeak", "dtw", frame_cost)


#: pocketsphinx aligns a recording longer than this in pieces, seconds: in one piece its
#: search loses the words of long recordings and its cepstral mean mixes speakers (dev-so in
#: 12-s scenes, against 15 s: r_open 0.897 -> 0.914, closures 0.899 -> 0.942; docs/experiments.md).
PIECES_ABOVE_S = 6.0
#: Pieces are cut in the middle of pauses at least this long, seconds...
CUT_PAUSE_S = 0.25
#: ... once the piece is this long, seconds; past :data:`LONG_PIECE_S`, pauses of
#: :data:`SHORT_CUT_PAUSE_S` do.
MIN_PIECE_S = 1.5
LONG_PIECE_S = 20.0
SHORT_CUT_PAUSE_S = 0.1


def word_anchors(features, speaking: np.ndarray, text: str, language: str = "en-us",
                 model=None, outputs: np.ndarray | None = None) -> np.ndarray | None:
    """The recording frame where each word of ``text`` (:func:`words_of`) starts, from a coarse
    DTW of espeak-ng's speech to the recording's (:func:`_match`; good to a few words, which
    is what :func:`align_in_pieces` needs): non-decreasing, always on a frame with sound. A
    word espeak-ng gives no start takes the one before it. None without speech. ``outputs``:
    as for :func:`dtw_align`."""
    speech = np.asarray(speaking, bool)
    got = _match(features, speech, text, language, model, coarse=True, outputs=outputs)
    if got is None:
        return None
    j, _, _, _, _, syn, word_frame = got
    if word_frame.size == 0:
        return np.zeros(0, int)
    known = np.maximum.accumulate(np.where(word_frame >= 0, word_frame, 0))
    q = np.searchsorted(np.flatnonzero(syn), known)  # its first synthetic speech frame
    rows = np.minimum(np.searchsorted(np.maximum.accumulate(j), q), len(j) - 1)
    return np.flatnonzero(speech)[rows]


#: Subtitles' cue times stand in for the DTW's word anchors when at least this share of the cues
#: (with words) hold sound for at least a fifth of their span: cues shifted off the speech fail.
CUE_FIT = 0.8


def cue_anchors(cues, speaking: np.ndarray, frame_rate: float = FRAME_RATE) -> np.ndarray | None:
    """The frame where each word of subtitles' ``cues`` ((start_s, end_s, text), in order)
    starts, as :func:`word_anchors` gives them: each cue's words spread evenly over its frames
    with sound (a cue without any takes the next frame with sound). Non-decreasing, always on a
    frame with sound; None when the cues do not fit the recording's sound (:data:`CUE_FIT`)."""
    speech = np.asarray(speaking, bool)
    sound = np.flatnonzero(speech)
    if sound.size == 0:
        return None
    frames, fits, n_cues = [], 0, 0
    for start, end, said in cues:
        k = len(words_of(said))
        if k == 0:
            continue
        n_cues += 1
        a, b = int(np.floor(start * frame_rate)), int(np.ceil(end * frame_rate))
        inside = sound[(sound >= a) & (sound < b)]
        fits += inside.size >= 0.2 * max(b - a, 1)
        if inside.size == 0:
            inside = sound[[min(int(np.searchsorted(sound, a)), sound.size - 1)]]
        frames += [int(inside[i * inside.size // k]) for i in range(k)]
    if not n_cues or fits < CUE_FIT * n_cues:
        return None
    return np.maximum.accumulate(np.asarray(frames, int))


def plan_pieces(speaking: np.ndarray, word_frames: np.ndarray,
                frame_rate: float = FRAME_RATE) -> list[tuple[int, int, int, int]]:
    """Where to cut a recording for alignment in pieces, and which words each piece holds.

    Cuts fall in the middle of pauses (frames without sound): of :data:`CUT_PAUSE_S` once a
    piece is :data:`MIN_PIECE_S` long, of :data:`SHORT_CUT_PAUSE_S` once it is
    :data:`LONG_PIECE_S`. A piece holds the words that start (``word_frames``, non-decreasing)
    inside it.

    Returns
    -------
    list of (first_frame, end_frame, first_word, end_word)
        Contiguous pieces from frame 0 to ``len(speaking)``; ends exclusive.
    """
    speaking = np.asarray(speaking, bool)
    n = speaking.size
    edges = np.flatnonzero(np.diff(np.concatenate([[1], speaking.astype(np.int8), [1]])))
    cuts = [0]
    for a, b in zip(edges[::2], edges[1::2], strict=True):  # pauses [a, b)
        if a == 0 or b == n:
            continue
        length, piece = (b - a) / frame_rate, (a - cuts[-1]) / frame_rate
        if (length >= CUT_PAUSE_S and piece >= MIN_PIECE_S) or \
                (length >= SHORT_CUT_PAUSE_S and piece >= LONG_PIECE_S):
            cuts.append((a + b) // 2)
    cuts.append(n)
    words = np.searchsorted(np.asarray(word_frames), cuts, side="left")
    words[-1] = len(word_frames)
    return [(int(cuts[k]), int(cuts[k + 1]), int(words[k]), int(words[k + 1]))
            for k in range(len(cuts) - 1)]


def known_ends(cues, pieces: list[tuple[int, int, int, int]],
               frame_rate: float = FRAME_RATE) -> list[bool]:
    """Per piece of :func:`plan_pieces` (cut with :func:`cue_anchors`' words), whether subtitles'
    ``cues`` fix its last word: the cut after it lies between one cue's end and the next one's
    start, so the piece holds the words of the cues before the cut, as ``end_word`` says."""
    spans = [(float(a) * frame_rate, float(b) * frame_rate) for a, b, said in cues
             if words_of(said)]
    out = []
    for _f0, f1, _w0, _w1 in pieces:
        inside = any(a <= f1 < b for a, b in spans)  # a cue runs across the cut
        out.append(not inside)
    if out:
        out[-1] = True  # the last piece takes every word left anyway
    return out


#: What ends a sentence in a transcript: a full stop, question or exclamation mark, ellipsis or
#: line break between a word and the next.
_SENTENCE_END = re.compile(r"[.!?\u2026\n]")


def sentence_ends(text: str) -> list[int]:
    """After how many words of :func:`words_of` a sentence or line of ``text`` ends
    (increasing; the last is the number of words)."""
    spans = word_spans(text)
    ends = [k + 1 for k in range(len(spans) - 1)
            if _SENTENCE_END.search(text, spans[k][1], spans[k + 1][0])]
    return ends + [len(spans)] if spans else []


#: A piece's planned end moves to a sentence end at most this many words from the anchors' guess.
SENTENCE_REACH = 2


def snap_to_sentences(pieces: list[tuple[int, int, int, int]], ends: list[int],
                      reach: int = SENTENCE_REACH
                      ) -> tuple[list[tuple[int, int, int, int]], list[bool]]:
    """:func:`plan_pieces`' pieces with each cut's word moved to the nearest sentence end
    (:func:`sentence_ends`) within ``reach`` words, where it leaves both pieces a word; and per
    piece, whether its end was so moved. The anchors often give a sentence's first word to
    the piece before (a short word after a pause); pauses fall between sentences, so a snapped
    piece is aligned with exactly its words first (:func:`align_in_pieces`' ``known``)."""
    out = [list(p) for p in pieces]
    known = [False] * len(pieces)
    ends_a = np.asarray(ends, int)
    for k in range(len(out) - 1):
        lo, w1, hi = out[k][2], out[k][3], out[k + 1][3]
        near = ends_a[(np.abs(ends_a - w1) <= reach) & (ends_a > lo) & (ends_a < hi)]
        if near.size:
            s = int(near[np.argmin(np.abs(near - w1))])
            out[k][3] = out[k + 1][2] = s
            known[k] = True
    if known:
        known[-1] = True  # the last piece takes every word left anyway
    return [tuple(p) for p in out], known


#: A piece's last words are open by this many words either side of the anchors' guess
#: (:meth:`PocketsphinxAligner.segments` decides where it ends).
PIECE_WORD_SLACK = 8


def align_in_pieces(aligner: PocketsphinxAligner, samples16: np.ndarray, words: list[str],
                    pieces: list[tuple[int, int, int, int]],
                    slack: int = PIECE_WORD_SLACK, known: list[bool] | None = None
                    ) -> Alignment | None:
    """pocketsphinx's alignment of a recording piece by piece (:func:`plan_pieces`), joined into
    one :class:`Alignment`.

    Each piece starts with the word after the last one the piece before it held; where it ends
    is pocketsphinx's choice (:meth:`PocketsphinxAligner.segments`) within ``slack`` words of
    the anchors' guess; the last piece takes every word left. Where ``known`` (per piece,
    :func:`known_ends` or :func:`snap_to_sentences`) says subtitles or a sentence end fix a
    piece's last word, it is aligned with exactly its words (two pocketsphinx passes instead of
    three), and with the open end only if that fails.
    A piece it cannot align (or that holds no words) is a pause there, which
    :func:`lipmotion.transcript.confidence` hands to the audio-only mapping wherever it has
    sound. None if no piece aligns. On more than one
    core the second half is aligned in a forked process (:func:`_aligned_pieces`).
    """
    n = int(np.ceil(samples16.size / PS_RATE * FRAME_RATE))
    cost = np.zeros(n)
    phones: list[tuple[float, float, str]] = []
    unknown: set[str] = set()
    aligned = 0
    known = known or [False] * len(pieces)
    for (f0, f1, _w0, _w1), got in zip(pieces, _aligned_pieces(aligner, samples16, words, pieces,
                                                               slack, known), strict=True):
        s0, s1 = float(f0) / FRAME_RATE, min(float(f1) / FRAME_RATE, samples16.size / PS_RATE)
        segs = [(s0, s1, "sil")]
        if got is not None:
            aligned += 1
            unknown.update(got.unknown_words)
            segs = [(s0 + a, min(s0 + b, s1), lab) for a, b, lab in got.phones if s0 + a < s1]
            c = got.frame_cost[: max(min(n, f1) - f0, 0)]
            cost[f0: f0 + c.size] = c
        for seg in segs:
            if phones and phones[-1][2] == seg[2] == "sil":
                phones[-1] = (phones[-1][0], seg[1], "sil")
            elif seg[1] > seg[0]:
                phones.append(seg)
    if not aligned:
        return None
    return Alignment(phones, "arpabet", "pocketsphinx", cost, tuple(sorted(unknown)), len(pieces))


def _piece_run(aligner: PocketsphinxAligner, samples16: np.ndarray, words: list[str],
               pieces: list[tuple[int, int, int, int]], first: int, begin: int, end: int,
               slack: int, known: list[bool]) -> list[tuple[int, Alignment | None]]:
    """Pieces ``begin .. end - 1`` aligned one after another, the first from word ``first`` on:
    per piece, (the word it starts with, its alignment or None); and last, (the word the next
    piece starts with, None). A piece whose end is ``known`` and that starts on its planned
    word is aligned with its words first."""
    hop = PS_RATE / FRAME_RATE
    out: list[tuple[int, Alignment | None]] = []
    for k in range(begin, end):
        f0, f1, _w0, w1 = pieces[k]
        s0, s1 = float(f0) / FRAME_RATE, min(float(f1) / FRAME_RATE, samples16.size / PS_RATE)
        last = k == len(pieces) - 1
        stop = len(words) if last else min(len(words), w1 + slack)
        got = None
        piece = samples16[int(f0 * hop): int(f1 * hop)]
        if known[k] and not last and first == pieces[k][2] and w1 > first and s1 > s0:
            got = aligner.align(piece, words[first:w1])
        if got is None and stop > first and s1 > s0:
            got = aligner.align(piece, words[first:stop], None if last else max(1, w1 - slack - first))
        out.append((first, got))
        first = first + got.words if got is not None else max(first, w1)
    return out + [(first, None)]


#: What a forked child of :func:`_aligned_pieces` aligns with (a decoder cannot be pickled).
_FORKED: dict = {}


def _forked_run(first: int, begin: int, end: int) -> list[tuple[int, Alignment | None]]:
    return _piece_run(_FORKED["aligner"], _FORKED["samples16"], _FORKED["words"],
                      _FORKED["pieces"], first, begin, end, _FORKED["slack"], _FORKED["known"])


#: Fewer pieces than this are aligned in one process (a fork costs more than they take).
PARALLEL_PIECES = 6


def _aligned_pieces(aligner: PocketsphinxAligner, samples16: np.ndarray, words: list[str],
                    pieces: list[tuple[int, int, int, int]], slack: int,
                    known: list[bool]) -> list[Alignment | None]:
    """Each piece's alignment, as :func:`_piece_run` of them all from word 0 gives it.

    pocketsphinx holds the GIL, so on two cores or more the second half (by duration) is
    aligned in a forked child, from the anchors' guess of its first word, while this process
    aligns the first half. Where the first half ends on another word than the child started
    from, the child's pieces are aligned again here until one would start on the word the
    child's did; from there on the child's alignments are the ones a single run gives (a
    piece's alignment depends only on its audio and its words).
    """
    import multiprocessing

    from .. import threads

    k = len(pieces)
    cores = threads.THREADS or threads.available_cores()
    if k < PARALLEL_PIECES or cores < 2 or "fork" not in multiprocessing.get_all_start_methods():
        return [got for _, got in _piece_run(aligner, samples16, words, pieces, 0, 0, k, slack,
                                             known)[:-1]]
    from concurrent.futures import ProcessPoolExecutor

    seconds = np.cumsum([f1 - f0 for f0, f1, _, _ in pieces])
    m = int(np.clip(np.searchsorted(seconds, seconds[-1] / 2), 1, k - 1))
    _FORKED.update(aligner=aligner, samples16=samples16, words=words, pieces=pieces, slack=slack,
                   known=known)
    from concurrent.futures.process import BrokenProcessPool

    tail = [(-1, None)] * (k - m + 1)  # if the child dies (out of memory): all aligned here
    try:
        with ProcessPoolExecutor(1, mp_context=multiprocessing.get_context("fork")) as pool:
            future = pool.submit(_forked_run, pieces[m][2], m, k)
            head = _piece_run(aligner, samples16, words, pieces, 0, 0, m, slack, known)
            with contextlib.suppress(BrokenProcessPool):
                tail = future.result()
    finally:
        _FORKED.clear()
    out = [got for _, got in head[:-1]]
    first = head[-1][0]
    for j in range(m, k):
        if first == tail[j - m][0]:  # the child started this piece on the same word
            return out + [got for _, got in tail[j - m: -1]]
        (_, got), (first, _) = _piece_run(aligner, samples16, words, pieces, first, j, j + 1,
                                          slack, known)
        out.append(got)
    return out
