"""The frame model's network: its inputs and targets, the L-BFGS fit, the model files.

The network of :mod:`lipmotion.mapping.model` (one tanh hidden layer, sigmoid outputs: the
paper's reference [4]) sees :data:`NetworkSettings.past` frames before the current one and
``ahead`` after it, each the frame's level, LPC cepstrum and formants, as the Mapper feeds it
(:func:`lipmotion.mapping.mapper.model_inputs`), and learns the phone table's targets
(:func:`lipmotion.mapping.phones.frame_targets`: open, round, spread, closure, labiodental) on
the frames with sound. Every setting was chosen on the dev sets of ``python
benchmarks/accuracy.py --no-peers --dev --model-dir DIR`` (docs/experiments.md); the inputs are
standardised, and the loss is a weighted squared error with an L2 penalty, minimised by
L-BFGS from a seeded start, so a rerun on the same machine and libraries gives the same files.
"""

from __future__ import annotations

import contextlib
import json
import os
import shutil
import tempfile
import time
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import NamedTuple

import numpy as np
from scipy.optimize import minimize

from ..audio import ANALYSIS_RATE, Audio, resample
from ..errors import LipmotionError
from ..features import Features, analyze
from ..mapping.mapper import map_features, model_inputs
from ..mapping.model import MODEL_FILES, N_FORMANTS, TARGET_NAMES, ClosureReadout, FrameModel
from ..mapping.phones import FrameTargets, frame_targets
from .conditions import SPEED_FACTORS
from .corpus import Utterance

#: A progress report: called with one line at a time (None: nothing is reported).
Progress = Callable[[str], None] | None


@dataclass(frozen=True)
class NetworkSettings:
    """The network's shape and its fit.

    Attributes
    ----------
    past, ahead, offline_ahead : int
        Context frames: ``past`` before the current frame, ``ahead`` after it in the causal
        (live) network (within its 50-ms latency), ``offline_ahead`` in the offline one's (more
        look-ahead gained, 10 lost: docs/experiments.md).
    order : int
        LPC cepstrum coefficients per frame.
    hidden : int
        Hidden units: 40 beat 32 with the MBROLA voices; 64 gained only seed noise.
    level_inputs : int
        Level columns per frame: loudness, relative level, dip below the recent envelope
        (closures).
    seed : int
        The network's initial weights (every recording-condition variant has its own seed,
        from the same number: :func:`lipmotion.train.conditions.versions`).
    max_iter : int
        L-BFGS iterations at most (800: about where the fit converges).
    l2 : float
        Weight penalty: weaker ones scored higher but kept fewer natural-speech vowels open.
    weights : tuple of float
        Loss weights of the outputs (open, round, spread, closure, labiodental); heavier
        rounding or spreading weights tied within the spread of seeds, a heavier closure weight
        lost (docs/experiments.md).
    formant_pre_emphasis_hz : float
        The formant inputs are read from the LPC spectrum pre-emphasised from this frequency
        (:func:`lipmotion.features.formants`), so a high voice's glottal slope takes no formant.
    natural_weights : tuple of float
        Loss weights of the natural speech's frames (:attr:`Item.natural`): its closure targets
        out of the loss (an aligner's p/b/m times taught weak closures).
    grow_units : int
        Hidden units added when a network is grown (:func:`grow_network`).
    grow_outputs : tuple of str
        The outputs the added units drive; the others stay the base network's. Rounding stays:
        the natural speech's rounding, learnt anywhere in the network, cost the held-out
        synthetic voices' (docs/experiments.md).
    """

    past: int = 6
    ahead: int = 2
    offline_ahead: int = 6
    order: int = 12
    hidden: int = 40
    level_inputs: int = 3
    seed: int = 7
    max_iter: int = 800
    l2: float = 3e-4
    weights: tuple[float, ...] = (1.0, 0.7, 0.5, 0.7, 0.5)
    formant_pre_emphasis_hz: float = 50.0
    natural_weights: tuple[float, ...] = (1.0, 0.7, 0.5, 0.0, 0.5)
    grow_units: int = 16
    grow_outputs: tuple[str, ...] = ("open", "spread", "closure", "labiodental")

    def ahead_of(self, mode: str) -> int:
        """Frames of the future the ``mode`` network sees."""
        return self.offline_ahead if mode == "offline" else self.ahead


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


class MLP:
    """One tanh hidden layer, sigmoid outputs, weighted squared error, L2 (numpy + L-BFGS).

    The weights and the optimiser are float64; the products over the frames are float32
    (four times faster on two cores; the losses agree to 5 digits), summed in float64.

    Grown (``free_outputs`` given): the units are added to a frozen network, whose output
    pre-activations per frame the fit takes as ``offset``; the output weights and biases start
    at 0, so the fit starts at that network, and only the ``free_outputs`` (bool per output)
    change.
    """

    def __init__(self, n_in: int, n_hidden: int, n_out: int, seed: int,
                 l2: float = NetworkSettings.l2, free_outputs: Sequence[bool] | None = None):
        rng = np.random.default_rng(seed)
        self.l2 = l2
        self.shapes = [(n_in, n_hidden), (n_hidden,), (n_hidden, n_out), (n_out,)]
        self.free = None if free_outputs is None else np.asarray(free_outputs, bool)
        out_scale = 0.0 if self.free is not None else 1.0 / np.sqrt(n_hidden)
        self.w = np.concatenate([
            rng.standard_normal(n_in * n_hidden) / np.sqrt(n_in), np.zeros(n_hidden),
            rng.standard_normal(n_hidden * n_out) * out_scale, np.zeros(n_out),
        ])

    def unpack(self, w):
        out, i = [], 0
        for shape in self.shapes:
            n = int(np.prod(shape))
            out.append(w[i: i + n].reshape(shape))
            i += n
        return out

    def loss(self, w, x, y, sw, offset=None):
        """Loss and gradient; x, y, sw (per output, or per frame and output), offset float32."""
        w1d, _, w2d, _ = weights = self.unpack(w)
        w1, b1, w2, b2 = (a.astype(np.float32) for a in weights)
        h = np.tanh(x @ w1 + b1)
        z = h @ w2 + b2
        if offset is not None:
            z += offset
        p = 1.0 / (1.0 + np.exp(-np.clip(z, -40, 40)))
        d = p - y
        e = d * sw
        n = x.shape[0]
        value = float(np.sum(e * d, dtype=np.float64) / n
                      + self.l2 * (np.sum(w1d**2) + np.sum(w2d**2)))
        dz = (2.0 / n) * e * p * (1 - p)
        gw2 = (h.T @ dz).astype(np.float64) + 2 * self.l2 * w2d
        dh = (dz @ w2.T) * (1 - h * h)
        gw1 = (x.T @ dh).astype(np.float64) + 2 * self.l2 * w1d
        gb2 = dz.sum(0, dtype=np.float64)
        if self.free is not None:  # the other outputs stay the frozen network's
            gw2[:, ~self.free] = 0.0
            gb2[~self.free] = 0.0
        return value, np.concatenate([gw1.ravel(), dh.sum(0, dtype=np.float64), gw2.ravel(), gb2])

    def fit(self, x, y, sw, max_iter: int = NetworkSettings.max_iter, offset=None):
        f32 = np.float32
        res = minimize(self.loss, self.w, jac=True, method="L-BFGS-B",
                       args=(np.ascontiguousarray(x, f32), np.asarray(y, f32), np.asarray(sw, f32),
                             None if offset is None else np.asarray(offset, f32)),
                       options={"maxiter": max_iter})
        self.w = res.x
        return res


class Item(NamedTuple):
    """One training recording, analysed: its features, frame targets and phones."""

    name: str
    features: Features
    targets: FrameTargets
    phones: list
    #: natural speech of many speakers (left out of the reference cepstral mean)
    natural: bool = False


def training_items(versions: Iterable[tuple[Utterance, str]],
                   natural: Callable[[str], bool] | None = None) -> list[Item]:
    """Each version analysed at the analysis rate, with its frame targets (``labels``: the
    phone set of its phones); ``natural(name)`` marks natural speech of many speakers."""
    items = []
    for u, labels in versions:
        f = analyze(Audio(resample(u.samples, u.rate, ANALYSIS_RATE), ANALYSIS_RATE))
        items.append(Item(u.name, f, frame_targets(u.phones, f.times, labels=labels), u.phones,
                          bool(natural and natural(u.name))))
    return items


def reference_cepstrum(items: Sequence[Item], order: int = NetworkSettings.order) -> np.ndarray:
    """The reference cepstral mean: frames clearly in speech (the louder half, out of pauses) of
    every item but the natural speech, which is normalised towards it, as a user's is."""
    cs = np.vstack([it.features.lpcc[~it.targets.pause & (it.features.energy_db > np.percentile(
        it.features.energy_db, 50)), :order] for it in items if not it.natural])
    return cs.mean(axis=0)


def provisional_model(lpcc_mean: np.ndarray, n_in: int, ahead: int,
                      settings: NetworkSettings = NetworkSettings()) -> FrameModel:
    """A model with the settings' shape and untrained weights (what :func:`model_inputs` reads)."""
    z = np.zeros
    return FrameModel(settings.past, ahead, settings.order, 100.0, z(n_in), np.ones(n_in),
                      z((n_in, 1)), z(1), z((1, len(TARGET_NAMES))), z(len(TARGET_NAMES)),
                      lpcc_mean, {}, dict(DYNAMICS), {}, settings.level_inputs,
                      settings.formant_pre_emphasis_hz)


def fit_models(items: Sequence[Item], modes: Sequence[str], prototypes: dict, about: dict,
               calibration_reference: str, settings: NetworkSettings = NetworkSettings(),
               progress: Progress = None, started: float | None = None,
               bases: dict[str, FrameModel] | None = None) -> dict[str, FrameModel]:
    """Each mode's network (``settings.ahead_of(mode)`` frames ahead), trained on the same frames;
    a mode in ``bases`` gets that network grown instead (:func:`grow_network`).

    Parameters
    ----------
    items : sequence of Item
    modes : sequence of {"offline", "causal"}
    prototypes : dict
        The reference of speaker calibration (``{"a": LPCC, ...}``), stored in the models.
    about : dict
        What the models were trained on, the first entries of their ``meta``: ``script``,
        ``corpus``, ``languages``, ``voices``, ``sets``.
    calibration_reference : str
        What ``prototypes`` are, for the ``meta``.
    settings : NetworkSettings
    progress : callable, optional
        Gets a line per step (recordings, each network's loss and training fit, seconds since
        ``started``).
    started : float, optional
        ``time.time()`` when the work began (default: now).
    bases : dict, optional
        Per mode, a network to grow (its inputs, references and calibration reference are
        kept; ``prototypes`` and ``calibration_reference`` then serve the other modes only).
    """
    say = progress or (lambda line: None)
    t0 = time.time() if started is None else started
    say(f"{len(items)} training recordings ({sum(it.features.duration for it in items):.0f} s), "
        f"{time.time() - t0:.1f} s")
    bases = bases or {}
    # a grown network keeps its base's reference: computed only for a new one
    lpcc_mean = reference_cepstrum(items, settings.order) if set(modes) - set(bases) else None
    models = {}
    for mode in modes:
        ahead = settings.ahead_of(mode)
        if mode in bases:
            say(f"{mode} network ({bases[mode].ahead} frames ahead), grown:")
            models[mode] = grow_network(items, bases[mode], mode, about, settings, say)
        else:
            say(f"{mode} network ({ahead} frames ahead):")
            models[mode] = fit_network(items, lpcc_mean, prototypes, mode, about,
                                       calibration_reference, settings, say)
        say(f"  {time.time() - t0:.1f} s")
    if "offline" in models:
        readout = fit_closure_readout(models["offline"], items)
        if readout is not None:
            models["offline"] = replace(models["offline"], closure_readout=readout)
            say(f"offline closure read-out ({len(readout.offsets)} frames of hidden units), "
                f"{time.time() - t0:.1f} s")
    return models


#: The closure read-out (:class:`~lipmotion.mapping.model.ClosureReadout`): the hidden units'
#: frames it reads (the past only: the Mapper holds them), its ridge penalty on standardised
#: units, and how many quantiles its rank map keeps. Offline only: fitted on natural speech
#: alone, a causal one loses the synthetic voices' closures (docs/experiments.md).
READOUT_OFFSETS = (-6, -4, -2, 0)
READOUT_RIDGE = 10.0
READOUT_QUANTILES = 2001


def fit_closure_readout(model: FrameModel, items: Sequence[Item]) -> ClosureReadout | None:
    """A closure read-out of ``model``'s hidden units fitted on the natural speech among
    ``items`` (``Item.natural``: its p/b/m, which the network's own loss leaves out): a ridge
    regression of the closure target on the units at :data:`READOUT_OFFSETS`, over the frames
    with sound, and the rank map of its output onto the closure output there. None without
    natural speech."""
    zs, ys, closure = [], [], []
    depth = -min(READOUT_OFFSETS)
    for it in items:
        if not it.natural:
            continue
        x, loud = model_inputs(it.features, model)
        h = model.hidden(x)
        padded = np.vstack([np.repeat(h[:1], depth, axis=0), h])  # as the Mapper starts
        n = h.shape[0]
        z = np.hstack([padded[depth + o: depth + o + n] for o in READOUT_OFFSETS])
        sound = loud > 0
        zs.append(z[sound])
        ys.append(it.targets.closure[sound].astype(np.float64))
        closure.append(model.outputs_of(h[sound])[:, 3])
    if not zs or not sum(len(y) for y in ys):
        return None
    z, y, c = np.vstack(zs), np.concatenate(ys), np.concatenate(closure)
    mean, std = z.mean(axis=0), z.std(axis=0) + 1e-6
    z = (z - mean) / std
    bias = float(y.mean())
    weights = np.linalg.solve(z.T @ z + READOUT_RIDGE * np.eye(z.shape[1]), z.T @ (y - bias))
    q = np.linspace(0.0, 1.0, READOUT_QUANTILES)
    return ClosureReadout(READOUT_OFFSETS, mean, std, weights, bias,
                          np.quantile(z @ weights + bias, q), np.quantile(c, q))


def fit_network(items: Sequence[Item], lpcc_mean: np.ndarray, prototypes: dict, mode: str,
                about: dict, calibration_reference: str,
                settings: NetworkSettings = NetworkSettings(), progress: Progress = None
                ) -> FrameModel:
    """One network with ``settings.ahead_of(mode)`` frames of the future, for mapping mode
    ``mode`` (the parameters: :func:`fit_models`)."""
    say = progress or (lambda line: None)
    ahead = settings.ahead_of(mode)
    n_in = (settings.past + ahead + 1) * (settings.level_inputs + settings.order + N_FORMANTS)
    x, y, sw = _training_frames(items, provisional_model(lpcc_mean, n_in, ahead, settings),
                                settings)
    mu = x.mean(0, dtype=np.float64)
    sd = x.std(0, dtype=np.float64) + 1e-6
    _standardise(x, mu, sd)
    net = MLP(n_in, settings.hidden, len(TARGET_NAMES), settings.seed, settings.l2)
    res = net.fit(x, y, sw, settings.max_iter)
    say(f"  trained on {x.shape[0]} frames: loss {res.fun:.5f} after {res.nit} iterations")
    w1, b1, w2, b2 = net.unpack(net.w)
    meta = _meta(about, items, x.shape[0], calibration_reference, mode, ahead, settings) | {
        "hidden": settings.hidden}
    model = FrameModel(settings.past, ahead, settings.order, 100.0, mu, sd, w1, b1, w2, b2,
                       lpcc_mean, prototypes, dict(DYNAMICS), meta, settings.level_inputs,
                       settings.formant_pre_emphasis_hz)
    return _finished(model, items, say)


#: The pre-activation of an output a base network lacks (a four-output model's labiodental):
#: sigmoid(-5) = 0.007, about the 0 that such a model reads.
_ABSENT_OUTPUT_BIAS = -5.0


def grow_network(items: Sequence[Item], base: FrameModel, mode: str, about: dict,
                 settings: NetworkSettings = NetworkSettings(), progress: Progress = None
                 ) -> FrameModel:
    """``base``'s network grown by ``settings.grow_units`` hidden units trained on ``items``.

    The base's units and its inputs (context, standardisation, cepstral reference, dynamics,
    calibration reference) stay as they are; the new units and the output biases learn what
    the base gets wrong, for the outputs in ``settings.grow_outputs`` only (the others stay the
    base's). So speech the base was trained on keeps its mapping where the new speech adds
    nothing, and the fit starts at the base. :func:`base_network` gives the base back.
    """
    say = progress or (lambda line: None)
    x, y, sw = _training_frames(items, base, settings)
    _standardise(x, base.in_mean, base.in_std)
    n_out, held = len(TARGET_NAMES), base.w2.shape[1]
    w2 = np.zeros((base.w1.shape[1], n_out))
    w2[:, :held] = base.w2
    b2 = np.full(n_out, _ABSENT_OUTPUT_BIAS)
    b2[:held] = base.b2
    f32 = np.float32
    offset = np.empty((x.shape[0], n_out), f32)
    for i in range(0, x.shape[0], 65536):  # the base's output pre-activations, once
        h = np.tanh(x[i: i + 65536] @ base.w1.astype(f32) + base.b1.astype(f32))
        offset[i: i + 65536] = h @ w2.astype(f32) + b2.astype(f32)
    free = [name in settings.grow_outputs for name in TARGET_NAMES]
    net = MLP(x.shape[1], settings.grow_units, n_out, settings.seed, settings.l2, free)
    res = net.fit(x, y, sw, settings.max_iter, offset)
    say(f"  grew {settings.grow_units} units on {x.shape[0]} frames: loss {res.fun:.5f} after "
        f"{res.nit} iterations")
    w1n, b1n, w2n, b2n = net.unpack(net.w)
    meta = _meta(about, items, x.shape[0], base.meta.get("calibration_reference", ""), mode,
                 base.ahead, settings) | {
        "hidden": base.w1.shape[1] + settings.grow_units,
        "grown": {"units": settings.grow_units, "outputs": list(settings.grow_outputs)},
        "base": {"hidden": base.w1.shape[1], "outputs": held, "b2": base.b2.tolist(),
                 "meta": base.meta}}
    model = FrameModel(base.past, base.ahead, base.order, base.frame_rate, base.in_mean,
                       base.in_std, np.hstack([base.w1, w1n]), np.concatenate([base.b1, b1n]),
                       np.vstack([w2, w2n]), b2 + b2n, base.lpcc_mean, base.vowel_prototypes,
                       dict(base.dynamics), meta, base.level_inputs, base.formant_pre_emphasis_hz)
    return _finished(model, items, say)


def base_network(model: FrameModel) -> FrameModel:
    """The network a grown model (:func:`grow_network`) was grown from, as it was; a model that
    was not grown: itself."""
    b = model.meta.get("base")
    if not b:
        return model
    h, k = int(b["hidden"]), int(b["outputs"])
    return FrameModel(model.past, model.ahead, model.order, model.frame_rate, model.in_mean,
                      model.in_std, model.w1[:, :h], model.b1[:h], model.w2[:h, :k],
                      np.asarray(b["b2"], float), model.lpcc_mean, model.vowel_prototypes,
                      dict(model.dynamics), dict(b["meta"]), model.level_inputs,
                      model.formant_pre_emphasis_hz)


def _training_frames(items: Sequence[Item], model: FrameModel, settings: NetworkSettings
                     ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(inputs, targets, loss weights) of the frames with sound, as float32: the inputs as
    ``model`` reads them, the weights per frame (the natural speech's own)."""
    # float32 from the start (and standardised in place, :func:`_standardise`): the float64
    # copies the fit used to hold at once took 12.7 GB for the offline network, and were
    # killed for memory beside the causal one on a 24-GB machine
    xs, ys, natural = [], [], []
    for it in items:
        x, loud = model_inputs(it.features, model)
        keep = loud > 0
        t = it.targets
        xs.append(x[keep].astype(np.float32))
        ys.append(np.column_stack([t.openness, t.rounding, t.spread, t.closure.astype(float),
                                   t.labiodental.astype(float)])[keep].astype(np.float32))
        natural.append(np.full(int(keep.sum()), it.natural))
    x = np.vstack(xs)
    del xs
    sw = np.where(np.concatenate(natural)[:, None], np.array(settings.natural_weights),
                  np.array(settings.weights)).astype(np.float32)
    return x, np.vstack(ys), sw


def _standardise(x: np.ndarray, mean: np.ndarray, std: np.ndarray) -> None:
    """``(x - mean) / std`` in place, a block at a time."""
    mean32, std32 = np.asarray(mean, np.float32), np.asarray(std, np.float32)
    for i in range(0, x.shape[0], 65536):
        x[i: i + 65536] -= mean32
        x[i: i + 65536] /= std32


def _meta(about: dict, items: Sequence[Item], frames: int, calibration_reference: str,
          mode: str, ahead: int, settings: NetworkSettings) -> dict:
    return dict(about) | {
        "recordings": len(items),
        "seconds": round(sum(it.features.duration for it in items), 1),
        "frames": int(frames),
        "augmentation": {"mode": "speed", "speed_factors": list(SPEED_FACTORS),
                         "corpora": ["arpabet", "espeak"]},
        "calibration_reference": calibration_reference,
        "mode": mode, "ahead": ahead, "seed": settings.seed,
        "max_iter": settings.max_iter, "l2": settings.l2,
        "targets": list(TARGET_NAMES),
        "natural_weights": list(settings.natural_weights),
    }


def _finished(model: FrameModel, items: Sequence[Item], say) -> FrameModel:
    """The model as its file will read it (rounded to 7 digits), after the training-fit lines."""
    for line in training_fit(model, items):
        say(line)
    return FrameModel.from_dict(json.loads(json.dumps(model.to_dict())))


def training_fit(model: FrameModel, items: Sequence[Item]) -> list[str]:
    """Fit of the whole chain (offline and causal) on some clean training recordings: a line
    per mode, the mean r of the jaw angle with the openness target."""
    lines = []
    for mode in ("offline", "causal"):
        rs = []
        for it in items[::3][:40]:
            jaw = map_features(it.features, mode=mode, model=model).jaw_angle
            if np.std(jaw) > 0:
                rs.append(np.corrcoef(jaw, it.targets.openness)[0, 1])
        r = f"{np.mean(rs):.3f}" if rs else "- (the jaw never moves)"
        lines.append(f"  training fit, {mode}: r(jaw, openness target) = {r}")
    return lines


def check_model_dir(folder: str | os.PathLike) -> Path:
    """``folder`` as a model folder to write (new, or one to replace files in): a one-line
    LipmotionError before any training when it cannot be (a file, no parent folder)."""
    p = Path(folder)
    if p.exists() and not p.is_dir():
        raise LipmotionError(f"{p}: is a file; give a folder for the model files "
                             f"({', '.join(MODEL_FILES.values())})")
    if not p.exists() and not p.parent.is_dir():
        raise LipmotionError(f"{p}: the folder {p.parent} does not exist; create it first")
    if not os.access(p.parent, os.W_OK | os.X_OK):  # found now, not after the training
        raise LipmotionError(f"{p}: cannot write in {p.parent} (no permission); choose another "
                             "output, or change the folder's permissions")
    return p


def write_models(models: dict[str, FrameModel], folder: str | os.PathLike) -> dict[str, Path]:
    """Write each mode's model as its :data:`MODEL_FILES` file in ``folder``, as a whole.

    The files are written to a temporary folder beside ``folder`` first; a new ``folder`` is
    that temporary folder renamed, an existing one gets the files renamed into it (its other
    files stay). A failure or a signal leaves no half-written folder or file. Returns each
    mode's file.
    """
    from ..io import _umask, write_error

    final = check_model_dir(folder)
    try:
        tmp = Path(tempfile.mkdtemp(prefix=f".{final.name}.", dir=final.parent))
    except OSError as exc:
        raise write_error(final, exc) from None
    try:
        names = {mode: MODEL_FILES[mode] for mode in models}
        for mode, model in models.items():
            model.save(tmp / names[mode])
        if final.is_dir():
            for name in names.values():
                os.replace(tmp / name, final / name)
        else:
            os.chmod(tmp, 0o777 & ~_umask())  # mkdtemp's folder is private
            os.replace(tmp, final)
    except OSError as exc:
        raise write_error(final, exc) from None
    finally:
        with contextlib.suppress(OSError):
            shutil.rmtree(tmp)
    return {mode: final / name for mode, name in names.items()}
