"""The static part of f: per-frame inputs from (c_m, l_m) and the shipped network.

:class:`LevelTracker` turns the short-time energy l_m (in the speech band,
:func:`lipmotion.features.speech_band_db`) into a loudness in 0..1
that does not depend on the recording level: an adaptive noise floor (follows
the quietest frames down at once, creeps up slowly) and an adaptive speech
level (follows the loud frames up quickly, decays slowly). Frames less than
``gate_db`` above the floor, or below the absolute floor, have loudness 0
exactly; that is what makes silence V = 0.

:class:`CepstralNormalizer` removes the recording channel from the LPC
cepstrum: a slow running mean of c over speech frames, started at the
training corpus's mean, is subtracted and the training mean added back (so
a speaker or microphone that tilts the spectrum does not shift every vowel).

:class:`FrameModel` is a small multilayer perceptron (one tanh hidden layer,
sigmoid outputs), the regression of the paper's reference [4], trained by
``tools/train_mapping.py`` on aligned speech (espeak-ng voices and Festival's
recorded-diphone voices). Per frame m it sees
``[loudness, relative level, (dip,) c(1..p), F1, F2, F3]`` of frames m - past
.. m + ahead (formants from the roots of an all-pole fit to the pre-emphasised
LPC spectrum, :func:`lipmotion.features.formants`; the dip below the
loudness envelope of the last 150 ms, :class:`EnvelopeDip`, if the model's
``level_inputs`` is 3) and
gives four articulatory targets in 0..1: ``open`` (how far the mouth opens),
``round`` (lip rounding), ``spread`` (lip spreading), ``closure`` (the lips
meet: p, b, m). The offline model also carries a :class:`ClosureReadout` of its hidden
units learnt on natural speech's p/b/m, which the Mapper averages with ``closure``.
"""

from __future__ import annotations

import functools
import json
import os
from dataclasses import dataclass, replace
from importlib import resources
from pathlib import Path

import numpy as np

from ..errors import LipmotionError
from ..features import N_FORMANTS
from ..io import read_json

#: Output names of the frame model, in order. A model trained before the labiodental output
#: (f, v: the lower lip to the upper teeth) has the first four; its labiodental output reads 0.
TARGET_NAMES: tuple[str, ...] = ("open", "round", "spread", "closure", "labiodental")

#: Where the shipped models live inside the package, per mapping mode: the causal (live) network
#: sees 2 frames of the future, the offline one 6 (``tools/train_mapping.py``). Both are trained on
#: the same frames and share their cepstral reference, vowel prototypes and dynamics, so a speaker
#: profile (``lipmotion calibrate``) serves both.
MODEL_FILES: dict[str, str] = {"causal": "default_model.json", "offline": "offline_model.json"}


@dataclass
class LevelParams:
    """Parameters of the loudness normalisation (dB of the short-time energy).

    Attributes
    ----------
    absolute_floor_db : float
        Frames below this are silence whatever the adaptation says.
    gate_db : float
        Loudness is 0 below noise floor + gate.
    floor_rise_db_s : float
        How fast the noise floor creeps up, dB/s (it falls at once). Slow, so
        that in long runs of speech whose dips never reach the noise (connected,
        mumbled speech) the floor does not climb into the speech.
    floor_window_s, floor_window_margin_db : float
        Minimum statistics: the floor is at least the lowest smoothed level of
        the last ``floor_window_s`` seconds less ``floor_window_margin_db``, so
        a lasting rise of the noise (a fan switching on) is followed within the
        window however slow ``floor_rise_db_s`` is. 0 s: no window.
    peak_decay_db_s : float
        How fast the speech level decays, dB/s.
    peak_attack : float
        Fraction of the gap closed per frame when a frame is louder than the
        speech level (0..1).
    min_range_db, max_range_db : float
        Speech level minus noise floor is kept in this range.
    floor_smooth_s : float
        The noise floor follows the minima of the energy smoothed with this
        time constant, s (minimum statistics of a smoothed level: noise that
        flickers by +-5 dB does not drag the floor down to its deepest dips).
    onset_db : float
        Hysteresis: after a pause, a frame must be ``gate_db + onset_db`` above
        the floor to start speech; speech goes on down to ``gate_db``.
    initial_peak_db, initial_floor_db : float or None
        Start values (from a speaker profile). None: from the first frames; the
        speech level then stays ``min_range_db`` above the floor until a frame
        rises above it (a noise at the very start of a file, before the floor
        has settled, does not set a speech level far above the speech).
    """

    absolute_floor_db: float = -100.0
    gate_db: float = 10.5
    floor_rise_db_s: float = 4.0
    floor_window_s: float = 0.0
    floor_window_margin_db: float = 5.0
    peak_decay_db_s: float = 1.5
    peak_attack: float = 0.5
    min_range_db: float = 25.0
    max_range_db: float = 55.0
    floor_smooth_s: float = 0.0
    onset_db: float = 0.0
    initial_peak_db: float | None = None
    initial_floor_db: float | None = None


#: Blocks of the minimum-statistics window of :class:`LevelTracker`.
_WINDOW_BLOCKS = 6


class LevelTracker:
    """Adaptive noise floor and speech level -> loudness in 0..1 (causal, stateful).

    ``process(energy_db)`` takes any number of frames and gives, per frame,
    ``(loudness, relative)``: loudness 0 at the gate .. 1 at the speech level,
    relative = 1 + (level - speech level) / range, both clipped to 0..1.
    Processing in chunks gives the same numbers as one call.
    """

    def __init__(self, params: LevelParams | None = None, frame_rate: float = 100.0):
        self.p = params or LevelParams()
        self.dt = 1.0 / float(frame_rate)
        self.floor = self.p.initial_floor_db
        self.peak = self.p.initial_peak_db
        self.smooth = self.p.initial_floor_db
        self.active = False
        #: False until a frame rises above the speech level (see ``initial_peak_db``).
        self.peak_known = self.p.initial_peak_db is not None
        self.minima: list[float] = []
        self.block_min, self.block_count = np.inf, 0

    def process(self, energy_db: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        p = self.p
        e = np.maximum(np.asarray(energy_db, dtype=np.float64), -150.0)
        loud = np.zeros(e.size)
        rel = np.zeros(e.size)
        floor, peak, smooth, active, known = (self.floor, self.peak, self.smooth, self.active,
                                              self.peak_known)
        rise = p.floor_rise_db_s * self.dt
        block = max(int(round(p.floor_window_s / self.dt / _WINDOW_BLOCKS)), 1)
        minima, block_min, block_count = self.minima, self.block_min, self.block_count
        decay = p.peak_decay_db_s * self.dt
        ks = 1.0 - np.exp(-self.dt / p.floor_smooth_s) if p.floor_smooth_s > 0 else 1.0
        # the parameters as locals: this loop runs once per frame
        abs_floor, margin, windowed = p.absolute_floor_db, p.floor_window_margin_db, p.floor_window_s > 0
        min_range, max_range, attack = p.min_range_db, p.max_range_db, p.peak_attack
        gate, onset = p.gate_db, p.onset_db
        full = len(minima) == _WINDOW_BLOCKS
        window_min = min(minima) if full else np.inf  # min(minima), kept as minima change
        # (comparisons in place of min() and max(): the same values, three times as fast)
        for i, x in enumerate(e.tolist()):
            if floor is None:
                floor = x if x > abs_floor else abs_floor
                smooth = x
            smooth = smooth + ks * (x - smooth)
            floor = floor + rise
            if smooth < floor:
                floor = smooth
            if floor < abs_floor:
                floor = abs_floor
            if windowed:
                # minimum statistics: the floor is at least the lowest smoothed level of the last
                # floor_window_s (in _WINDOW_BLOCKS blocks), so a lasting rise of the noise is
                # followed within the window even when floor_rise_db_s is slow
                if smooth < block_min:
                    block_min = smooth
                block_count += 1
                if block_count == block:
                    minima.append(block_min)
                    del minima[:-_WINDOW_BLOCKS]
                    block_min, block_count = np.inf, 0
                    full = len(minima) == _WINDOW_BLOCKS
                    window_min = min(minima) if full else np.inf
                if full:
                    low = (window_min if window_min < block_min else block_min) - margin
                    if low > floor:
                        floor = low
            if not known:
                peak = floor + min_range
                known = x > peak
            peak = peak + attack * (x - peak) if x > peak else peak - decay
            bound = floor + min_range
            if peak < bound:
                peak = bound
            bound = floor + max_range + 30.0
            if peak > bound:
                peak = bound
            eff_floor = peak - max_range
            if floor > eff_floor:
                eff_floor = floor
            above = x - eff_floor - gate
            active = x >= abs_floor and above > (0.0 if active else onset)
            if not active:
                continue
            span = above / (peak - eff_floor - gate)
            loud[i] = 0.0 if span < 0.0 else (1.0 if span > 1.0 else span)
            span = 1.0 + (x - peak) / max_range
            rel[i] = 0.0 if span < 0.0 else (1.0 if span > 1.0 else span)
        self.floor, self.peak, self.smooth, self.active = floor, peak, smooth, active
        self.peak_known, self.block_min, self.block_count = known, block_min, block_count
        return loud, rel


#: Speech frames whose running cepstral mean is computed as one matrix product.
_EMA_BLOCK = 128


class CepstralNormalizer:
    """Running cepstral mean over speech frames (causal, stateful).

    ``c_norm = c - running_mean + reference_mean``; the running mean starts
    at ``reference_mean`` (or a profile's speaker mean) and follows frames with
    loudness above ``min_loudness`` with time constant ``tau_s``.
    """

    def __init__(self, reference_mean: np.ndarray, frame_rate: float = 100.0,
                 tau_s: float = 4.0, min_loudness: float = 0.2,
                 initial_mean: np.ndarray | None = None):
        self.ref = np.asarray(reference_mean, dtype=np.float64)
        self.mean = (self.ref if initial_mean is None else np.asarray(initial_mean, float)).copy()
        self.alpha = 1.0 - np.exp(-1.0 / (tau_s * frame_rate))
        self.min_loudness = min_loudness

    def process(self, lpcc: np.ndarray, loudness: np.ndarray) -> np.ndarray:
        c = np.asarray(lpcc, dtype=np.float64)
        if c.shape[0] <= 4:  # live blocks of a frame or two: the plain per-frame loop is cheaper
            out = np.empty_like(c)
            for i in range(c.shape[0]):
                if loudness[i] > self.min_loudness:
                    self.mean = self.mean + self.alpha * (c[i] - self.mean)
                out[i] = c[i] - self.mean + self.ref
            return out
        # the running mean changes only on speech frames: update it there, and subtract it
        # from each run of frames that shares it at once
        out = c - self.mean + self.ref
        loud = np.flatnonzero(np.asarray(loudness)[: c.shape[0]] > self.min_loudness)
        mean = self.mean
        if loud.size:
            means = self._running_means(c[loud])
            mean = means[-1]
            # frame i uses the mean after the last speech frame <= i
            which = np.searchsorted(loud, np.arange(c.shape[0]), side="right") - 1
            after = which >= 0
            out[after] = c[after] - means[which[after]] + self.ref
        self.mean = np.array(mean, dtype=np.float64)
        return out

    def _running_means(self, x: np.ndarray) -> np.ndarray:
        """The running mean after each row of ``x`` (n, q), from ``self.mean``.

        ``m_k = m_{k-1} + alpha (x_k - m_{k-1})``, :data:`_EMA_BLOCK` rows at a time as one
        matrix product: ``M = decay^(i+1) m + W X`` with ``W_ij = alpha decay^(i-j)``, j <= i
        (the per-frame recursion to 1e-15, 30 times as fast).
        """
        n = x.shape[0]
        b = min(n, _EMA_BLOCK)
        decay = 1.0 - self.alpha
        i = np.arange(b)
        lag = i[:, None] - i[None, :]
        weights = np.where(lag >= 0, self.alpha * decay ** np.maximum(lag, 0), 0.0)
        carry = decay ** (i + 1.0)
        means = np.empty_like(x)
        mean = self.mean
        for k in range(0, n, b):
            r = min(b, n - k)
            means[k: k + r] = carry[:r, None] * mean + weights[:r, :r] @ x[k: k + r]
            mean = means[k + r - 1]
        return means


class EnvelopeDip:
    """How far each frame's loudness lies below its recent envelope (causal, stateful).

    ``dip[m] = max(loudness[m - n + 1 .. m]) - loudness[m]`` with n frames in
    ``window_s``: a lip closure (p, b, m) is a 50-150 ms dip of the energy
    between louder vowels, whatever the recording level. Pauses (loudness 0
    for longer than the window) have dip 0.
    """

    def __init__(self, frame_rate: float = 100.0, window_s: float = 0.15):
        self.n = max(1, int(round(window_s * frame_rate)))
        self.history = np.zeros(self.n - 1)

    def process(self, loudness: np.ndarray) -> np.ndarray:
        x = np.asarray(loudness, dtype=np.float64)
        buf = np.concatenate([self.history, x])
        env = np.lib.stride_tricks.sliding_window_view(buf, self.n).max(axis=1)
        self.history = buf[buf.size - (self.n - 1):] if self.n > 1 else buf[:0]
        return env - x


@dataclass(frozen=True)
class ClosureReadout:
    """A second reading of the lip closure, learnt on natural speech (issue 26).

    The network's closure output is trained on synthetic voices only (an aligner's natural
    p/b/m taught it weak closures); this is a ridge regression of natural speech's p/b/m
    frames on the network's hidden units at ``offsets`` (frames, <= 0: the past, which the
    Mapper holds), its output mapped by rank onto the closure output's own range
    (``rank_from`` -> ``rank_to``, increasing quantiles over the same frames). The Mapper
    averages the two (docs/experiments.md, "Closure thresholds").

    Attributes
    ----------
    offsets : tuple of int
        Frames of hidden units read, relative to the frame (<= 0).
    mean, std : ndarray (len(offsets) * n_hidden,)
        Standardisation of the stacked hidden units.
    weights : ndarray (len(offsets) * n_hidden,)
        Ridge weights on the standardised units.
    bias : float
    rank_from, rank_to : ndarray (K,)
        Quantiles of the regression's output and of the closure output.
    """

    offsets: tuple[int, ...]
    mean: np.ndarray
    std: np.ndarray
    weights: np.ndarray
    bias: float
    rank_from: np.ndarray
    rank_to: np.ndarray

    @property
    def depth(self) -> int:
        """How many frames of hidden units before the frame it reads."""
        return -min(self.offsets)

    @functools.cached_property
    def _folded(self) -> tuple[np.ndarray, float]:
        """The weights per offset (len(offsets), n_hidden) with the standardisation folded in,
        and the constant: one product per offset instead of stacking and scaling the units."""
        w = self.weights / self.std
        return w.reshape(len(self.offsets), -1), float(self.bias - self.mean @ w)

    def __call__(self, hidden: np.ndarray) -> np.ndarray:
        """The read-out of the last ``T - depth`` frames of ``hidden`` (T, n_hidden), 0..1."""
        n = hidden.shape[0] - self.depth
        if n <= 0:
            return np.zeros(0)
        w, c = self._folded
        y = np.full(n, c)
        for o, wo in zip(self.offsets, w, strict=True):
            y += hidden[self.depth + o: self.depth + o + n] @ wo
        return np.interp(y, self.rank_from, self.rank_to)

    def to_dict(self) -> dict:
        return {"offsets": list(self.offsets), "mean": _r(self.mean), "std": _r(self.std),
                "weights": _r(self.weights), "bias": float(self.bias),
                "rank_from": _r(self.rank_from), "rank_to": _r(self.rank_to)}

    @classmethod
    def from_dict(cls, d: dict, n_hidden: int) -> ClosureReadout:
        """Read and check one (ValueError, KeyError or TypeError when it does not fit)."""
        offsets = tuple(int(o) for o in d["offsets"])
        r = cls(offsets, np.asarray(d["mean"], float), np.asarray(d["std"], float),
                np.asarray(d["weights"], float), float(d["bias"]),
                np.asarray(d["rank_from"], float), np.asarray(d["rank_to"], float))
        n = len(offsets) * n_hidden
        if not offsets or max(offsets) > 0 or -min(offsets) > MAX_CONTEXT_FRAMES:
            raise ValueError(f"closure_readout offsets must be 0 or negative, not {list(offsets)}")
        if r.mean.shape != (n,) or r.std.shape != (n,) or r.weights.shape != (n,):
            raise ValueError("closure_readout weights do not fit the hidden layer")
        if r.rank_from.ndim != 1 or r.rank_from.shape != r.rank_to.shape or r.rank_from.size < 2 \
                or np.any(np.diff(r.rank_from) < 0) or np.any(r.std <= 0):
            raise ValueError("closure_readout rank tables must be increasing and of one length")
        return r


@dataclass(frozen=True)
class FrameModel:
    """The shipped per-frame regression (see the module docstring).

    Attributes
    ----------
    past, ahead : int
        Context frames before and after the current one.
    order : int
        Number of cepstral coefficients used (c(1..order)).
    frame_rate : float
        Frames per second the model was trained at.
    in_mean, in_std : ndarray (n_in,)
        Input standardisation.
    w1 (n_in, n_hidden), b1, w2 (n_hidden, 5; 4 before the labiodental output), b2 : ndarray
        Network weights.
    lpcc_mean : ndarray (order,)
        Mean LPCC of the training speech (the cepstral normaliser's reference).
    vowel_prototypes : dict
        Mean normalised LPCC of each calibration vowel in the training speech
        (``{"a": [...], "i": [...], ...}``), the reference for speaker profiles.
    dynamics : dict
        Attack/release time constants and look-ahead tuned with the model.
    meta : dict
        Training provenance (corpus, voices, script).
    level_inputs : int
        Level columns per frame: 2 (loudness, relative level) or 3 (and the
        dip below the recent envelope, :class:`EnvelopeDip`).
    formant_pre_emphasis_hz : float
        The formant inputs' pre-emphasis (:func:`lipmotion.features.formants`), Hz; 0 (models
        trained before it): none.
    closure_readout : ClosureReadout or None
        A closure read-out learnt on natural speech, which the Mapper averages with the
        closure output (the shipped offline model); None: the closure output alone.
    """

    past: int
    ahead: int
    order: int
    frame_rate: float
    in_mean: np.ndarray
    in_std: np.ndarray
    w1: np.ndarray
    b1: np.ndarray
    w2: np.ndarray
    b2: np.ndarray
    lpcc_mean: np.ndarray
    vowel_prototypes: dict
    dynamics: dict
    meta: dict
    level_inputs: int = 2
    formant_pre_emphasis_hz: float = 0.0
    closure_readout: ClosureReadout | None = None

    @property
    def n_inputs_per_frame(self) -> int:
        return self.level_inputs + self.order + N_FORMANTS

    @functools.cached_property
    def _standardised_layer(self) -> tuple[np.ndarray, np.ndarray]:
        """The hidden layer's weights and biases with the input standardisation folded in: one
        pass over the frames instead of three (to 1e-15 of ``((x - mean) / std) @ w1 + b1``)."""
        return self.w1 / self.in_std[:, None], self.b1 - (self.in_mean / self.in_std) @ self.w1

    def hidden(self, x: np.ndarray) -> np.ndarray:
        """The hidden layer's activations (T, n_hidden) for stacked inputs x (T, n_in)."""
        w1, b1 = self._standardised_layer
        return np.tanh(x @ w1 + b1)

    def forward(self, x: np.ndarray) -> np.ndarray:
        """Network outputs (T, 5: :data:`TARGET_NAMES`) in 0..1 for stacked inputs x (T, n_in)."""
        return self.outputs_of(self.hidden(x))

    def outputs_of(self, h: np.ndarray) -> np.ndarray:
        """Network outputs (T, 5) in 0..1 from the hidden layer's activations h (T, n_hidden)."""
        z = h @ self.w2 + self.b2
        y = 1.0 / (1.0 + np.exp(-np.clip(z, -40, 40)))
        if y.shape[1] < len(TARGET_NAMES):  # a four-output model: no labiodental output
            y = np.hstack([y, np.zeros((y.shape[0], len(TARGET_NAMES) - y.shape[1]))])
        return y

    def to_dict(self) -> dict:
        return {
            "format": "lipmotion-frame-model", "version": 1,
            "past": self.past, "ahead": self.ahead, "order": self.order,
            "frame_rate": self.frame_rate, "targets": list(TARGET_NAMES[:self.w2.shape[1]]),
            "in_mean": _r(self.in_mean), "in_std": _r(self.in_std),
            "w1": _r(self.w1), "b1": _r(self.b1), "w2": _r(self.w2), "b2": _r(self.b2),
            "lpcc_mean": _r(self.lpcc_mean),
            "vowel_prototypes": {k: _r(np.asarray(v)) for k, v in self.vowel_prototypes.items()},
            "dynamics": self.dynamics, "meta": self.meta, "level_inputs": self.level_inputs,
            "formant_pre_emphasis_hz": self.formant_pre_emphasis_hz,
        } | ({"closure_readout": self.closure_readout.to_dict()} if self.closure_readout else {})

    @classmethod
    def from_dict(cls, d: dict, source: str = "model") -> FrameModel:
        try:
            if d.get("format") != "lipmotion-frame-model":
                raise ValueError("not a lipmotion frame model")
            m = cls(
                int(d["past"]), int(d["ahead"]), int(d["order"]), float(d["frame_rate"]),
                np.asarray(d["in_mean"], float), np.asarray(d["in_std"], float),
                np.asarray(d["w1"], float), np.asarray(d["b1"], float),
                np.asarray(d["w2"], float), np.asarray(d["b2"], float),
                np.asarray(d["lpcc_mean"], float),
                {k: np.asarray(v, float) for k, v in d.get("vowel_prototypes", {}).items()},
                dict(d.get("dynamics", {})), dict(d.get("meta", {})),
                int(d.get("level_inputs", 2)), float(d.get("formant_pre_emphasis_hz", 0.0)),
            )
            if d.get("closure_readout") is not None:
                m = replace(m, closure_readout=ClosureReadout.from_dict(d["closure_readout"],
                                                                        m.w1.shape[1]))
            if m.level_inputs not in (2, 3):
                raise ValueError(f"level_inputs must be 2 or 3, not {m.level_inputs}")
            if not 0.0 <= m.formant_pre_emphasis_hz < 1000.0:
                raise ValueError(f"formant_pre_emphasis_hz must be in 0..1000, not "
                                 f"{m.formant_pre_emphasis_hz}")
        except (KeyError, ValueError, TypeError) as exc:
            raise LipmotionError(f"{source}: not a valid lipmotion frame model ({exc})") from None
        n_in = (m.past + m.ahead + 1) * m.n_inputs_per_frame
        if m.w1.shape[0] != n_in or m.w2.shape[1] not in (len(TARGET_NAMES) - 1, len(TARGET_NAMES)):
            raise LipmotionError(f"{source}: frame model weights have the wrong shape")
        return m

    def save(self, path: str | Path) -> None:
        Path(path).write_text(json.dumps(self.to_dict(), indent=1) + "\n", encoding="utf-8")


#: Most context frames (past, ahead) and anticipation a model file may ask for (1 s at 100/s).
MAX_CONTEXT_FRAMES: int = 100


def _r(a: np.ndarray) -> list:
    """Round to 7 significant digits for a small, stable JSON file."""
    return np.asarray([float(f"{x:.7g}") for x in np.asarray(a, float).ravel()]).reshape(
        np.shape(a)).tolist()


_SHIPPED: dict[str, FrameModel] = {}


def default_model(mode: str = "causal") -> FrameModel:
    """The shipped model of a mapping mode (:data:`MODEL_FILES`), cached.

    Parameters
    ----------
    mode : {"causal", "offline"}
        ``causal``: ``lipmotion/mapping/data/default_model.json`` (2 frames of look-ahead, for
        live use); ``offline``: ``offline_model.json`` (6 frames, for whole recordings).
    """
    if mode not in MODEL_FILES:
        raise LipmotionError(f"unknown mapping mode {mode!r}; use offline or causal")
    if mode not in _SHIPPED:
        name = MODEL_FILES[mode]
        text = resources.files("lipmotion.mapping").joinpath("data", name).read_text(encoding="utf-8")
        _SHIPPED[mode] = FrameModel.from_dict(json.loads(text), source=name)
    return _SHIPPED[mode]


def load_model(path: str | os.PathLike, mode: str = "offline") -> FrameModel:
    """A frame model from a file, or the ``mode``'s file in a folder of them.

    Parameters
    ----------
    path : path
        A model JSON written by ``lipmotion train`` (:func:`lipmotion.train.train`) or
        ``tools/train_mapping.py``, or the folder it wrote (then :data:`MODEL_FILES`'s file for
        ``mode``: ``offline_model.json`` or ``default_model.json``).
    mode : {"offline", "causal"}
        Which of a folder's files to read (a file is read whatever the mode).

    Raises
    ------
    LipmotionError
        One line saying what is wrong: no such file, a folder without the mode's file, not
        JSON, not a frame model.
    """
    if mode not in MODEL_FILES:
        raise LipmotionError(f"unknown mapping mode {mode!r}; use offline or causal")
    p = Path(path)
    if p.is_dir():
        folder, p = p, p / MODEL_FILES[mode]
        if not p.is_file():
            raise LipmotionError(
                f"{folder}: holds no {MODEL_FILES[mode]} (the {mode} mode's network); train that "
                "mode's network into the folder (lipmotion train), or give the model file",
                parameter="model")
    elif not p.exists():
        raise LipmotionError(f"{p}: no such model; give a model file or a folder written by "
                             "lipmotion train", parameter="model")
    from .schema import FrameModelSchema

    checked = read_json(p, FrameModelSchema, "lipmotion frame model")
    return FrameModel.from_dict(checked.model_dump(exclude_unset=True), source=str(p))


def as_model(model: FrameModel | str | os.PathLike | None, mode: str = "offline") -> FrameModel:
    """Accept a FrameModel, a path to one (or to a folder of them: :func:`load_model`), or None
    (the shipped model of ``mode``)."""
    if model is None:
        return default_model(mode)
    if isinstance(model, FrameModel):
        return model
    return load_model(model, mode)


def model_or_default(model: FrameModel | None, mode: str = "offline") -> FrameModel:
    """``model``, or the shipped model of ``mode`` when None. Paths are not read here: the
    caller loads a model file once (:func:`as_model`, :func:`load_model`) and passes it down."""
    if model is None:
        return default_model(mode)
    if not isinstance(model, FrameModel):
        raise TypeError(f"expected a FrameModel or None, got {type(model).__name__}; "
                        "read a model file with lipmotion.mapping.load_model(path)")
    return model


def frame_inputs(loudness: np.ndarray, relative: np.ndarray, lpcc: np.ndarray,
                 order: int, formant_octaves: np.ndarray | None = None,
                 dip: np.ndarray | None = None) -> np.ndarray:
    """Per-frame input rows ``[loudness, relative, (dip,) c(1..order), F1..F3]``.

    (T, 5 + order), or (T, 6 + order) with ``dip`` (:class:`EnvelopeDip`).

    The cepstrum and formants of a frame with loudness 0 carry no speech: they
    are set to 0 so noise never shapes the lips.
    """
    speech = (np.asarray(loudness) > 0)[:, None]
    c = np.asarray(lpcc, dtype=np.float64)[:, :order]
    if formant_octaves is None:
        formant_octaves = np.zeros((c.shape[0], N_FORMANTS))
    cols = np.hstack([c, formant_octaves])
    level = [loudness, relative] + ([] if dip is None else [dip])
    return np.column_stack(level + [np.where(speech, cols, 0.0)])


def stack_context(rows: np.ndarray, past: int, ahead: int) -> np.ndarray:
    """Stack frames m - past .. m + ahead of a padded block.

    ``rows`` has ``past`` extra frames at the start and ``ahead`` at the end;
    the result has ``len(rows) - past - ahead`` rows.
    """
    n = rows.shape[0] - past - ahead
    if n <= 0:
        return np.zeros((0, rows.shape[1] * (past + ahead + 1)))
    return np.hstack([rows[k: k + n] for k in range(past + ahead + 1)])
