"""The mapping V_m = f(c_m, l_m): speech features -> muscle contractions + jaw angle.

One chain, two modes, each with its own shipped network
(:func:`~lipmotion.mapping.model.default_model`):

* ``causal`` (live): frame m's controls are final once the features of frame
  m + ``ahead`` (2 frames) have arrived. Algorithmic latency = half the
  analysis window (11.6 ms) + 2 hops (20 ms) + at most one hop of waiting
  (10 ms) = 41.6 ms at 11,025 Hz, 256 samples, 100 frames/s.
* ``offline``: a network that sees 6 frames of the future (the causal one 2;
  ``tools/train_mapping.py``, trained on the same frames), and each control is
  taken a few frames later (the mouth moves before the sound, as real mouths
  do, and the lag of the muscle dynamics is taken back): the model's
  ``anticipation_frames``, with ``anticipation_frames_by_muscle`` for the
  muscles that differ. The shipped models take the jaw and the lip openers 1
  frame ahead and the slower lip muscles (orbicularis oris, risorius,
  zygomaticus major: attack 45-60 ms against 30 ms) 2 frames ahead, as lip
  rounding leads the jaw in speech (chosen on the dev sets: docs/experiments.md).
  Look-ahead = 11.6 ms + (6 + 2) hops = 91.6 ms (the largest lead).

The chain, per frame (all causal and stateful, so the result does not depend
on how the features are chunked):

1. :func:`~lipmotion.features.speech_band_db` and
   :class:`~lipmotion.mapping.model.LevelTracker`: energy (less rumble) ->
   loudness 0..1 (adaptive noise floor and gain; 0 exactly in silence);
2. :class:`~lipmotion.mapping.model.CepstralNormalizer` and the profile's
   cepstral scale; :class:`~lipmotion.mapping.model.EnvelopeDip` (how far the
   loudness lies below its recent envelope: lip closures);
3. :class:`~lipmotion.mapping.model.FrameModel`: a window of frames ->
   ``open, round, spread, closure, labiodental`` (all 0 where the loudness is 0, and, by
   the :class:`SpeechGate`, in a short run of loud frames after a pause: a click or a
   tap, as no syllable is that short; the model's look-ahead already holds the frames
   this needs, so it adds no latency; after a pause, until the first voiced frame: a breath;
   and, in :func:`map_features`'s offline mode, before the recording's first speech,
   :func:`first_speech_frame`: a breath before the first word);
4. :class:`ClosureValley`: a frame far below the loudest frames on both sides of
   it (a stop's or nasal's closure in a natural recording, quieter than its vowels but not
   silent) closes the lips;
5. :func:`~lipmotion.mapping.articulation.control_targets`: -> 11 contraction
   and jaw targets;
6. :class:`~lipmotion.mapping.dynamics.MuscleDynamics`: per-muscle attack and
   release.

:class:`Mapper` is the streaming object (``push(features)`` -> the frames now
final, ``flush()`` -> the rest); :func:`map_features` runs it over a whole
:class:`~lipmotion.features.Features`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..controls import CONTROL_NAMES, N_MUSCLES, ControlTrack
from ..errors import LipmotionError
from ..features import Features, formants, prediction_gain_db, speech_band_db
from .articulation import CLOSURE_HIGH, control_targets
from .dynamics import DynamicsParams, MuscleDynamics, per_control
from .model import (
    TARGET_NAMES,
    CepstralNormalizer,
    EnvelopeDip,
    FrameModel,
    LevelParams,
    LevelTracker,
    frame_inputs,
    model_or_default,
    stack_context,
)
from .profile import Profile

MODES = ("offline", "causal")


def _number(value, whole: bool = False) -> bool:
    """Whether a setting is a number (a whole one with ``whole``), and not a bool."""
    return not isinstance(value, bool) and isinstance(value, int if whole else (int, float))


@dataclass(frozen=True)
class SpeechGate:
    """When sound may move the mouth: the rules that keep clicks, breaths and a recording's
    leading noise at rest (their figures: docs/experiments.md).

    Attributes
    ----------
    min_speech_frames, min_pause_frames : int
        After a pause of at least ``min_pause_frames`` silent frames (25: 250 ms), the shortest
        run of loud frames that moves the mouth (3: 30 ms). Shorter runs there are clicks, taps
        and lip smacks (a plosive's burst runs on into its vowel); inside speech every loud frame
        counts. Needs min(3, ahead + 1) frames of look-ahead, which the model has.
    voiced_onset_modes : tuple of str
        The modes in which, after such a pause (and at the start of a stream), speech moves the
        mouth only from its first voiced frame on (``voicing >= voiced_onset``, 0.6, within the
        model's look-ahead): a breath (voicing 0.2-0.4) stays at rest, a woman's vowel, however
        little it resonates, still opens it. Features without voicing count every frame voiced.
    leading_gate_db, leading_gate_margin_frames, leading_gate_resonance_db : float, int, float
        Offline only (:func:`first_speech_frame`): frames before the recording's first speech
        stay at rest (the breath before the first word). Its first speech is the first frame
        within ``leading_gate_db`` (20) of the recording's 90th-percentile speech-band level or,
        if earlier, its first resonant sound (10 dB above the 5th-percentile level, LPC
        prediction gain >= ``leading_gate_resonance_db``, 12 dB: a breath is noise), less
        ``leading_gate_margin_frames`` (5: 50 ms, for a weak onset such as the s of "speech").
    trailing_gate_db, trailing_gate_margin_frames : float, int
        Offline only (:func:`last_speech_frame`): frames more than ``trailing_gate_margin_frames``
        (5) after the recording's last frame within ``trailing_gate_db`` (20) of its
        90th-percentile speech-band level stay at rest: the breath, the room and the soft
        voicing after the last word (most of the pause frames natural speech opened).
    breath_frames, breath_loudness : int, float
        In the voiced-onset modes, ``breath_frames`` (4: 40 ms) unvoiced frames in a row whose
        loudness is below ``breath_loudness`` (0.3) count as a pause: from there the mouth rests
        until the next voiced frame. A breath or hiss after a word (voicing 0.2-0.5, about 18 dB
        below the speech) then leaves the mouth at rest, as a pause does. 0 frames: no such rule.
    decay_gate_db, decay_gate_frames, decay_gate_window_frames : float, int, int
        Both modes, causal: once ``decay_gate_frames`` (15: 150 ms) frames in a row, the
        look-ahead's included, lie more than ``decay_gate_db`` (18) below the loudest
        speech-band level of the ``decay_gate_window_frames`` (300: 3 s) up to each, the mouth
        rests until one does not (the room, the breath and the soft voicing after speech, live,
        where no end of the recording is known). By the time the window has forgotten the
        speech, the loudness tracker's noise floor (its 3-s minimum statistics) has risen to a
        steady murmur; and speech after a shout moves the mouth again within 3 s. 0 dB: no
        such rule.
    """

    min_speech_frames: int = 3
    min_pause_frames: int = 25
    voiced_onset_modes: tuple[str, ...] = ("causal", "offline")
    voiced_onset: float = 0.6
    breath_frames: int = 4
    breath_loudness: float = 0.3
    leading_gate_db: float = 20.0
    leading_gate_margin_frames: int = 5
    leading_gate_resonance_db: float = 12.0
    trailing_gate_db: float = 20.0
    trailing_gate_margin_frames: int = 5
    decay_gate_db: float = 18.0
    decay_gate_frames: int = 15
    decay_gate_window_frames: int = 300

    def __post_init__(self):
        for name in ("decay_gate_frames", "decay_gate_window_frames"):
            value = getattr(self, name)
            if not _number(value, whole=True) or not 1 <= value <= 100_000:
                raise LipmotionError(f"SpeechGate {name} must be a whole number of frames >= 1, "
                                     f"got {value!r}")
        db = self.decay_gate_db
        if not _number(db) or not 0.0 <= db < 200.0:
            raise LipmotionError(f"SpeechGate decay_gate_db must be a number of dB in 0..200 "
                                 f"(0: no decay gate), got {db!r}")


#: The gate every mapping uses unless given another.
DEFAULT_GATE = SpeechGate()


@dataclass(frozen=True)
class ClosureValley:
    """Lip closures the network's closure output misses: energy valleys (figures:
    docs/experiments.md, "Closure thresholds").

    In a natural recording a p, b or m between vowels is rarely silent (the room's reverberation,
    the voicing of b and m): 36 % of the p's of speechocean762's dev speakers reach loudness 0,
    and of the others the mouth closed on half. Their speech-band level still falls about 20 dB
    below the vowels on both sides. A heard frame at least ``depth_db`` below the loudest frame
    of the ``before_frames`` before it and of the model's look-ahead after it gets the full
    closure (``CLOSURE_HIGH``). Vowels are peaks, not valleys, so they stay open; a fall into a
    pause or into quieter speech has no louder frame after it. The look-ahead is the model's
    own (offline 6 frames, causal 2: live, only the end of a closure, the 20 ms before its
    release, closes), so the rule adds no latency; with the frames before alone, live, a fall
    into a quieter vowel read as a closure.

    Attributes
    ----------
    depth_db : float
        How far below both sides (dB of :func:`~lipmotion.features.speech_band_db`).
    before_frames : int
        Frames before the current one searched for the louder side (10: 100 ms).
    modes : tuple of str
        Mapping modes the rule applies in.
    """

    depth_db: float = 15.0
    before_frames: int = 10
    modes: tuple[str, ...] = ("offline", "causal")

    def __post_init__(self):
        if not _number(self.depth_db) or not 0.0 < self.depth_db < 200.0:
            raise LipmotionError(f"ClosureValley depth_db must be a number of dB in 0..200, "
                                 f"got {self.depth_db!r}")
        if not _number(self.before_frames, whole=True) or not 1 <= self.before_frames <= 100:
            raise LipmotionError(f"ClosureValley before_frames must be a whole number in 1..100, "
                                 f"got {self.before_frames!r}")
        unknown = [m for m in self.modes if m not in MODES]
        if isinstance(self.modes, str) or unknown:
            raise LipmotionError(f"ClosureValley modes must be a tuple of {' and '.join(MODES)}, "
                                 f"got {self.modes!r}")


#: The closure valleys every mapping uses unless given others (None: no such rule).
DEFAULT_VALLEY = ClosureValley()


def closure_valleys(level_db: np.ndarray, n_before: int, n_after: int, depth_db: float
                    ) -> np.ndarray:
    """Which frames lie ``depth_db`` or more below the loudest of the ``n_before`` frames before
    them and of the ``n_after`` after them (:class:`ClosureValley`).

    ``level_db`` (n_before + T + n_after,): the T frames asked about with their context (-inf
    where there is none: the start or the end of a stream). Returns (T,) bool.
    """
    level = np.asarray(level_db, dtype=np.float64)
    t = level.size - n_before - n_after
    if t <= 0:
        return np.zeros(max(t, 0), bool)
    windows = np.lib.stride_tricks.sliding_window_view
    before = windows(level[: n_before + t - 1], n_before).max(axis=1) if n_before else \
        np.full(t, -np.inf)
    after = windows(level[n_before + 1:], n_after).max(axis=1) if n_after else np.full(t, -np.inf)
    return np.minimum(before, after) - level[n_before: n_before + t] >= depth_db


def running_max(x: np.ndarray, width: int) -> np.ndarray:
    """The largest of each ``width`` consecutive values of ``x`` (N,): (N - width + 1,), by
    prefix and suffix maxima over blocks of ``width`` (van Herk / Gil-Werman: three
    comparisons a value, whatever the width)."""
    x = np.asarray(x, dtype=np.float64)
    n = x.size - width + 1
    if n <= 0:
        return np.zeros(0)
    blocks = np.concatenate([x, np.full(-x.size % width, -np.inf)]).reshape(-1, width)
    prefix = np.maximum.accumulate(blocks, axis=1).ravel()
    suffix = np.maximum.accumulate(blocks[:, ::-1], axis=1)[:, ::-1].ravel()
    return np.maximum(suffix[:n], prefix[width - 1: width - 1 + n])


#: Frames :func:`map_features` pushes through the Mapper at a time (41 s at 100 frames/s): memory
#: stays bounded for hour-long recordings.
MAP_BLOCK_FRAMES = 4096


def _empty_track(duration: float) -> ControlTrack:
    return ControlTrack(np.zeros(0), np.zeros((0, N_MUSCLES)), np.zeros(0), duration)


class Mapper:
    """Streaming mapper: push features, get control frames.

    Parameters
    ----------
    profile : Profile or None
        Speaker profile (:func:`~lipmotion.mapping.profile.load_profile`; None: the default
        mapping for an unknown speaker).
    mode : {"offline", "causal"}
    model : FrameModel or None
        A model read with :func:`~lipmotion.mapping.model.load_model` (e.g. from
        ``lipmotion train --corpus DIR -o OUT``); None: the shipped model of ``mode``
        (:func:`~lipmotion.mapping.model.default_model`).
    speech_start_frame : int
        Frames before this one (counted from the first frame pushed) do not move the mouth
        (:func:`first_speech_frame`, which :func:`map_features` sets in offline mode); 0, the
        default, as live: every frame may.
    speech_end_frame : int or None
        Frames from this one on (counted as ``speech_start_frame``) do not move the mouth
        (:func:`last_speech_frame`, which :func:`map_features` sets in offline mode); None, the
        default, as live: no end.
    gate : SpeechGate
        The click and breath rules (default :data:`DEFAULT_GATE`).
    valley : ClosureValley or None
        The closures read from energy valleys (default :data:`DEFAULT_VALLEY`; None: none).
    record_outputs : bool
        Keep the frame model's outputs of every frame (:attr:`outputs`), as
        :func:`frame_outputs` gives them with this model and profile.

    Notes
    -----
    Feed :class:`~lipmotion.features.Features` at the model's frame rate (100
    frames/s, 11,025 Hz, LPC order >= 12), e.g. from
    :class:`~lipmotion.features.StreamingAnalyzer`. ``push`` returns a
    :class:`~lipmotion.controls.ControlTrack` with the frames that became
    final (possibly none); ``flush`` ends the stream. Any chunking gives the
    same frames as :func:`map_features`.
    """

    def __init__(self, profile: Profile | None = None, mode: str = "offline",
                 model: FrameModel | None = None, speech_start_frame: int = 0,
                 speech_end_frame: int | None = None, gate: SpeechGate = DEFAULT_GATE,
                 valley: ClosureValley | None = DEFAULT_VALLEY, record_outputs: bool = False):
        if mode not in MODES:
            raise LipmotionError(f"unknown mapping mode {mode!r}; use offline or causal")
        if int(speech_start_frame) != speech_start_frame or speech_start_frame < 0:
            raise LipmotionError(f"speech_start_frame must be a whole number >= 0, got {speech_start_frame!r}")
        self.speech_start_frame = int(speech_start_frame)
        if speech_end_frame is not None and (int(speech_end_frame) != speech_end_frame
                                             or speech_end_frame < 0):
            raise LipmotionError(f"speech_end_frame must be a whole number >= 0 or None, "
                                 f"got {speech_end_frame!r}")
        self.speech_end_frame = None if speech_end_frame is None else int(speech_end_frame)
        self.mode = mode
        self.gate = gate
        self.model = model_or_default(model, mode)
        if valley is not None and not isinstance(valley, ClosureValley):
            raise TypeError(f"expected a ClosureValley or None, got {type(valley).__name__}")
        if profile is not None and not isinstance(profile, Profile):
            raise TypeError(f"expected a Profile or None, got {type(profile).__name__}; "
                            "read a profile file with lipmotion.mapping.load_profile(path)")
        self.profile = profile or Profile()
        m, p = self.model, self.profile
        fr = m.frame_rate
        level = LevelParams(**(m.dynamics.get("level", {}) or {}))
        # a profile's speech level starts the speech-level tracker; the noise floor is always this
        # recording's own (a profile's floor, from another room, held pauses open: calibrate.py)
        level.initial_peak_db = p.speech_db
        self._level = LevelTracker(level, fr)
        self._dip = EnvelopeDip(fr) if m.level_inputs == 3 else None
        self._cmn = CepstralNormalizer(m.lpcc_mean, fr, initial_mean=p.cepstrum_mean)
        self._scale = np.ones(m.order) if p.cepstrum_scale is None else p.cepstrum_scale[: m.order]
        scale = float(m.dynamics.get("time_scale", 1.0))
        self._dyn = MuscleDynamics(DynamicsParams.default(scale), fr)
        #: Frames each control is taken ahead (offline only), per CONTROL_NAMES; and the largest.
        self.lead = anticipation_frames(m.dynamics) if mode == "offline" else np.zeros(len(CONTROL_NAMES), int)
        self.anticipation = int(self.lead.max())
        self._rows = np.zeros((0, m.n_inputs_per_frame))
        self._loud = np.zeros(0)
        # the decay gate's state: whether each frame not yet ready lies below its level, the
        # levels of the window before them (-inf before the stream), frames in a row below
        self._below = np.zeros(0, bool)
        self._decay_past = np.full(max(gate.decay_gate_window_frames - 1, 0), -np.inf)
        self._deep = 0
        # the closure valleys' state: the speech-band level of the frames not yet ready, and of
        # the valley.before_frames ready ones before them (-inf before the stream)
        self.valley = valley if valley is not None and mode in valley.modes else None
        self._band = np.zeros(0)
        self._band_past = np.full(self.valley.before_frames if self.valley else 0, -np.inf)
        self._min_run = max(1, min(gate.min_speech_frames, self.model.ahead + 1))
        # the click rule's state (gate.min_speech_frames): loud frames so far in the current run,
        # silent frames before the current frame and before the current run (a recording
        # starts after silence)
        self._run, self._quiet, self._quiet_before = 0, 10**9, 10**9
        # the voiced-onset rule's state (gate.voiced_onset_modes): whether the speech since the
        # last pause has had a voiced frame yet
        self._onset_rule = mode in gate.voiced_onset_modes
        self._confirmed = not self._onset_rule
        self._breath = 0  # the breath rule's state: breath-like frames in a row
        self._voiced = np.zeros(0, bool)
        self._times = np.zeros(0)        # times of frames not yet emitted
        self._pending = np.zeros((0, N_MUSCLES + 1))  # dynamics output not yet emitted
        self._n_static = 0  # frames through the frame model so far
        self._outputs: list[np.ndarray] | None = [] if record_outputs else None
        self._hidden_past: np.ndarray | None = None  # the closure read-out's past hidden units
        self._started = False
        self._done = False
        self._duration = 0.0

    # --- properties -------------------------------------------------------------------------
    @property
    def frame_rate(self) -> float:
        return self.model.frame_rate

    @property
    def outputs(self) -> np.ndarray:
        """The frame model's outputs (frames through it so far, :data:`TARGET_NAMES`), 0..1,
        before the closure read-out, the speech gate and the closure valleys; needs
        ``record_outputs=True``."""
        if self._outputs is None:
            raise RuntimeError("Mapper(record_outputs=True) keeps the frame model's outputs")
        return np.vstack(self._outputs) if self._outputs else np.zeros((0, len(TARGET_NAMES)))

    @property
    def lookahead_frames(self) -> int:
        """Frames of features after frame m needed before frame m is final."""
        return self.model.ahead + self.anticipation

    def latency_seconds(self, frame_length: int = 256, rate: int = 11025) -> float:
        """Algorithmic latency: half window + look-ahead + one hop of waiting, seconds."""
        return (frame_length - frame_length // 2) / rate + (self.lookahead_frames + 1) / self.frame_rate

    # --- streaming ----------------------------------------------------------------------------
    def _check(self, f: Features) -> None:
        m = self.model
        if abs(f.frame_rate - m.frame_rate) > 1e-9:
            raise LipmotionError(
                f"the mapping needs features at {m.frame_rate:g} frames/s, got {f.frame_rate:g}; "
                "analyse with frame_rate=100")
        if f.lpcc.shape[1] < m.order:
            raise LipmotionError(f"the mapping needs LPC order >= {m.order}, got {f.lpcc.shape[1]}")

    def _cepstrum(self, lpcc: np.ndarray, loud: np.ndarray) -> np.ndarray:
        """Mean-normalised (and, with a profile, scaled) cepstrum."""
        ref = self.model.lpcc_mean
        return ref + self._scale * (self._cmn.process(lpcc, loud) - ref)

    def _rows_of(self, features: Features, loud: np.ndarray, rel: np.ndarray) -> np.ndarray:
        """Per-frame input rows of the frame model (stateful: cepstral mean, envelope)."""
        m = self.model
        c = self._cepstrum(features.lpcc[:, : m.order], loud)
        dip = None if self._dip is None else self._dip.process(loud)
        # frame_inputs zeroes the formants of silent frames: analyse only the others
        fmt = formants(features.lpc, features.rate, m.formant_pre_emphasis_hz, where=loud > 0)
        return frame_inputs(loud, rel, c, m.order, fmt, dip)

    def _speaking(self, loud: np.ndarray, after: np.ndarray, voiced: np.ndarray) -> np.ndarray:
        """Which of the ready frames (loudness ``loud``) move the mouth (:class:`SpeechGate`).

        ``after``: the loudness of the frames that follow (the look-ahead; shorter at the end
        of the stream, where silence follows); ``voiced``: whether each frame of ``loud`` and
        ``after`` is voiced. Stateful: the current run and the silence before it.
        """
        k = self._min_run
        min_pause = self.gate.min_pause_frames
        sound = np.concatenate([loud, after]) > 0
        on = sound[: loud.size + k - 1]
        voiced = voiced & sound
        ahead = self.model.ahead
        out = np.zeros(loud.size, bool)
        breath_frames, breath_loud = self.gate.breath_frames, self.gate.breath_loudness
        for m in range(loud.size):
            if breath_frames and self._onset_rule:
                if voiced[m] or loud[m] >= breath_loud:
                    self._breath = 0
                elif loud[m] > 0:
                    self._breath += 1
                    if self._breath >= breath_frames:
                        self._confirmed = False
            if not on[m]:
                self._quiet += 1
                self._run = 0
                if self._onset_rule and self._quiet >= min_pause:
                    self._confirmed = False
                continue
            if not self._confirmed and voiced[m: m + ahead + 1].any():
                self._confirmed = True
            if self._run == 0:
                self._quiet_before, self._quiet = self._quiet, 0
            self._run += 1
            n, j = self._run, m + 1  # the run's length so far, and the loud frames ahead
            while n < k and j < on.size and on[j]:
                n, j = n + 1, j + 1
            out[m] = (n >= k or self._quiet_before < min_pause) and self._confirmed
        return out

    def _below_level(self, band: np.ndarray) -> np.ndarray:
        """(T,) bool: which of the pushed frames lie more than ``gate.decay_gate_db`` below the
        loudest of the ``gate.decay_gate_window_frames`` levels up to each (stateful)."""
        gate, w = self.gate, self.gate.decay_gate_window_frames
        if gate.decay_gate_db <= 0:
            return np.zeros(band.size, bool)
        level = np.concatenate([self._decay_past, band])
        self._decay_past = level[level.size - (w - 1):]
        return band < running_max(level, w) - gate.decay_gate_db

    def _decayed(self, n_ready: int, n_after: int, below: np.ndarray) -> np.ndarray:
        """Which of the ``n_ready`` ready frames the decay gate rests (:class:`SpeechGate`): those
        that end ``decay_gate_frames`` in a row below its level, counting the ``n_after`` frames
        of look-ahead that are below too (stateful: the run so far)."""
        if self.gate.decay_gate_db <= 0 or n_ready == 0:
            return np.zeros(n_ready, bool)
        ahead = min(self.model.ahead, n_after)
        known = np.asarray(below[: n_ready + n_after], bool)
        index = np.arange(known.size)
        # the run of frames below ending at each ready frame (the one before carried in)
        last_above = np.maximum.accumulate(np.where(known, -1, index))[:n_ready]
        run = np.where(known[:n_ready], index[:n_ready] - last_above, 0)
        run[last_above < 0] += self._deep
        # and the frames below that follow it in the look-ahead
        next_above = np.minimum.accumulate(np.where(known, known.size, index)[::-1])[::-1]
        following = np.append(next_above, known.size)[1: n_ready + 1] - index[:n_ready] - 1
        self._deep = int(run[-1])
        return run + np.minimum(following, ahead) >= int(self.gate.decay_gate_frames)

    def _static(self, rows: np.ndarray, loud: np.ndarray, after: np.ndarray,
                voiced: np.ndarray, valleys: np.ndarray, below: np.ndarray) -> np.ndarray:
        """Frame model over ready rows (already padded) -> control targets; ``valleys``: the
        ready frames' :class:`ClosureValley` frames; ``below``: the decay gate's frames below
        its level, the ready ones and those after them."""
        m = self.model
        x = stack_context(rows, m.past, m.ahead)
        if x.shape[0] == 0:
            return np.zeros((0, N_MUSCLES + 1))
        h = m.hidden(x)
        art = m.outputs_of(h)
        if self._outputs is not None:
            self._outputs.append(art.copy())
        if m.closure_readout is not None:  # averaged with the closure learnt on natural speech
            art[:, 3] = 0.5 * (art[:, 3] + self._readout(h))
        index = self._n_static + np.arange(art.shape[0])
        self._n_static += art.shape[0]
        # (a silent frame is no valley to close: the speech gate below rests it anyway)
        art[valleys, 3] = np.maximum(art[valleys, 3], CLOSURE_HIGH)
        rest = ~self._speaking(loud, after, voiced) | self._decayed(loud.size, after.size, below) | (
            index < self.speech_start_frame)
        if self.speech_end_frame is not None:
            rest |= index >= self.speech_end_frame
        art[rest] = 0.0
        return control_targets(art, self.profile.jaw_max_deg, self.profile.gains)

    def _readout(self, h: np.ndarray) -> np.ndarray:
        """The model's :class:`~lipmotion.mapping.model.ClosureReadout` of the frames whose hidden
        units are ``h``, with those of the frames before held from the last call (stateful; the
        first frame's stand in before the stream)."""
        ro = self.model.closure_readout
        past = self._hidden_past if self._hidden_past is not None else np.repeat(h[:1], ro.depth, 0)
        both = np.vstack([past, h])
        self._hidden_past = both[both.shape[0] - ro.depth:]
        return ro(both)

    def _valleys(self, n_ready: int) -> np.ndarray:
        """(n_ready,) bool: the :class:`ClosureValley` frames among the next ``n_ready``, which
        become ready now (the look-ahead after them in ``self._band``; at the end of the stream,
        none); their levels move on to the frames before."""
        if self.valley is None or n_ready <= 0:
            return np.zeros(max(n_ready, 0), bool)
        ahead = self.model.ahead
        after = self._band[n_ready: n_ready + ahead]
        level = np.concatenate([self._band_past, self._band[:n_ready], after,
                                np.full(ahead - after.size, -np.inf)])
        out = closure_valleys(level, self._band_past.size, ahead, self.valley.depth_db)
        if self._band_past.size:
            self._band_past = level[n_ready: n_ready + self._band_past.size]
        self._band = self._band[n_ready:]
        return out

    def push(self, features: Features, band_db: np.ndarray | None = None) -> ControlTrack:
        """Feed consecutive feature frames; return the control frames now final. ``band_db``:
        their :func:`~lipmotion.features.speech_band_db`, where the caller has it already."""
        if self._done:
            raise RuntimeError("Mapper.push after flush")
        self._check(features)
        self._duration = max(self._duration, float(features.duration))
        if features.n_frames == 0:
            return _empty_track(self._duration)
        m = self.model
        band = (speech_band_db(features.energy_db, features.lpc, features.rate) if band_db is None
                else np.asarray(band_db, dtype=np.float64))
        loud, rel = self._level.process(band)
        if self.valley is not None:
            self._band = np.concatenate([self._band, band])
        rows = self._rows_of(features, loud, rel)
        if not self._started:  # past context before the first frame: the first frame
            rows = np.vstack([np.repeat(rows[:1], m.past, axis=0), rows])
            self._started = True
        self._rows = np.vstack([self._rows, rows])
        self._loud = np.concatenate([self._loud, loud])
        self._below = np.concatenate([self._below, self._below_level(band)])
        if self._onset_rule and features.voicing is not None:
            voiced = features.voicing >= self.gate.voiced_onset
        else:
            voiced = np.ones(features.n_frames, bool)
        self._voiced = np.concatenate([self._voiced, voiced])
        self._times = np.concatenate([self._times, features.times])
        return self._advance(final=False)

    def _advance(self, final: bool) -> ControlTrack:
        m = self.model
        # frames whose context (m + ahead) is complete
        n_ready = self._rows.shape[0] - m.past - m.ahead
        if n_ready > 0:
            targets = self._static(self._rows, self._loud[:n_ready], self._loud[n_ready:],
                                   self._voiced, self._valleys(n_ready), self._below)
            self._rows = self._rows[n_ready:]
            self._loud = self._loud[n_ready:]
            self._below = self._below[n_ready:]
            self._voiced = self._voiced[n_ready:]
            self._pending = np.vstack([self._pending, self._dyn.process(targets)])
        return self._emit(final)

    def _emit(self, final: bool) -> ControlTrack:
        n_out = self._pending.shape[0] - self.anticipation
        if final:
            n_out = self._times.size
        n_out = max(0, min(n_out, self._times.size))
        if n_out == 0:
            return _empty_track(self._duration)
        # control j of frame i is the dynamics output of frame i + lead[j]
        values = self._pending[np.arange(n_out)[:, None] + self.lead, np.arange(self.lead.size)]
        times = self._times[:n_out]
        self._times = self._times[n_out:]
        self._pending = self._pending[n_out:]
        return ControlTrack(times, values[:, :N_MUSCLES], values[:, N_MUSCLES], self._duration)

    def flush(self) -> ControlTrack:
        """End of the stream: the remaining frames (the last frame stands in for the future)."""
        if self._done:
            return _empty_track(self._duration)
        self._done = True
        m = self.model
        if self._rows.shape[0] == 0 and self._pending.shape[0] == 0:
            return _empty_track(self._duration)
        last_row = self._rows[-1:] if self._rows.shape[0] else np.zeros((1, m.n_inputs_per_frame))
        # future context past the end of the audio: the last frame, repeated
        self._rows = np.vstack([self._rows, np.repeat(last_row, m.ahead, axis=0)])
        n_ready = self._rows.shape[0] - m.past - m.ahead
        if n_ready > 0:
            targets = self._static(self._rows, self._loud[:n_ready], self._loud[n_ready:],
                                   self._voiced, self._valleys(n_ready), self._below)
            self._pending = np.vstack([self._pending, self._dyn.process(targets)])
            last_target = targets[-1:]
        else:
            last_target = np.zeros((1, N_MUSCLES + 1))
        # the anticipation window past the end: hold the last target
        need = self._times.size + self.anticipation - self._pending.shape[0]
        if need > 0:
            self._pending = np.vstack(
                [self._pending, self._dyn.process(np.repeat(last_target, need, axis=0))])
        self._rows = np.zeros((0, m.n_inputs_per_frame))
        self._loud = np.zeros(0)
        self._below = np.zeros(0, bool)
        self._voiced = np.zeros(0, bool)
        return self._emit(final=True)


def anticipation_frames(dynamics: dict) -> np.ndarray:
    """Per-control offline lead in frames from a model's dynamics settings.

    ``anticipation_frames`` (all controls) and optionally ``anticipation_frames_by_muscle``
    (``{muscle or control name: frames}``, a name without ``_left``/``_right`` sets both).
    """
    default = int(dynamics.get("anticipation_frames", 0))
    try:
        lead = per_control(dynamics.get("anticipation_frames_by_muscle", {}) or {}, default)
    except LipmotionError as e:
        raise LipmotionError(f"anticipation_frames_by_muscle: {e}") from None
    lead = np.round(lead).astype(int)
    if np.any(lead < 0):
        raise LipmotionError("anticipation frames must be >= 0")
    return lead


def map_features(features: Features, profile: Profile | None = None,
                 mode: str = "offline", model: FrameModel | None = None,
                 gate: SpeechGate = DEFAULT_GATE, block_frames: int = MAP_BLOCK_FRAMES,
                 valley: ClosureValley | None = DEFAULT_VALLEY, return_outputs: bool = False
                 ) -> ControlTrack | tuple[ControlTrack, np.ndarray]:
    """V = f(c, l) over a whole recording: features -> control track.

    Parameters
    ----------
    features : Features
        From :func:`lipmotion.features.analyze` (11,025 Hz, 100 frames/s, order 12).
    profile : Profile or None
        Speaker profile (:func:`~lipmotion.mapping.profile.load_profile`); None for the default
        mapping (any speaker, any language).
    mode : {"offline", "causal"}
        ``offline`` anticipates (look-ahead 91.6 ms: its network sees 6 frames of the future),
        and frames before the recording's first speech and after its last
        (:func:`first_speech_frame`, :func:`last_speech_frame`: a breath before the first word,
        the room after the last) leave the mouth at rest; ``causal`` has 41.6 ms latency and maps
        every frame as it would live.
    model : FrameModel or None
        A model read with :func:`~lipmotion.mapping.model.load_model` (e.g. from
        ``lipmotion train --corpus DIR -o OUT``); None: the shipped model of ``mode``
        (:func:`~lipmotion.mapping.model.default_model`).
    gate : SpeechGate
        The click and breath rules (default :data:`DEFAULT_GATE`).
    block_frames : int
        Frames pushed through the :class:`Mapper` at a time (bounds memory; the same track
        whatever its value).
    valley : ClosureValley or None
        The closures read from energy valleys (default :data:`DEFAULT_VALLEY`; None: none).
    return_outputs : bool
        Also return the frame model's outputs (T, :data:`TARGET_NAMES`), what
        :func:`frame_outputs` gives with this model and profile, without computing them twice.

    Returns
    -------
    ControlTrack, or (ControlTrack, ndarray) with ``return_outputs``
        One frame per feature frame (same times), contractions 0..1, jaw angle in
        degrees; exactly 0 in silence.
    """
    band = speech_band_db(features.energy_db, features.lpc, features.rate)  # computed once
    start, end = speech_frames(features, gate, band) if mode == "offline" else (0, None)
    mapper = Mapper(profile, mode, model, speech_start_frame=start, speech_end_frame=end,
                    gate=gate, valley=valley, record_outputs=return_outputs)
    # in blocks: the same frames as one push (the Mapper is chunking-invariant), with the
    # network's stacked inputs and the formant analysis held for one block at a time
    parts = [mapper.push(features.slice(i, i + block_frames), band[i: i + block_frames])
             for i in range(0, features.n_frames, block_frames)]
    parts.append(mapper.flush())
    parts = [p for p in parts if p.n_frames]
    track = _empty_track(features.duration) if not parts else ControlTrack(
        np.concatenate([p.times for p in parts]),
        np.vstack([p.contractions for p in parts]),
        np.concatenate([p.jaw_angle for p in parts]),
        features.duration,
    )
    return (track, mapper.outputs) if return_outputs else track


def first_speech_frame(features: Features, gate: SpeechGate = DEFAULT_GATE) -> int:
    """Index of the frame where a whole recording's speech starts (:class:`SpeechGate`).

    The first frame whose speech-band level (:func:`~lipmotion.features.speech_band_db`) is
    within ``gate.leading_gate_db`` of the 90th percentile of the recording's frames above
    -100 dB, or, if earlier, the first resonant sound, less ``gate.leading_gate_margin_frames``.
    0 for a recording without such frames (silence).
    """
    return speech_frames(features, gate)[0]


def last_speech_frame(features: Features, gate: SpeechGate = DEFAULT_GATE) -> int:
    """Index of the first frame after a whole recording's speech (:class:`SpeechGate`): the last
    frame whose speech-band level is within ``gate.trailing_gate_db`` of the 90th percentile of
    the recording's frames above -100 dB, plus 1 and ``gate.trailing_gate_margin_frames``
    (at most the frame count). The frame count for a recording without such frames."""
    return speech_frames(features, gate)[1]


def speech_frames(features: Features, gate: SpeechGate = DEFAULT_GATE,
                  band_db: np.ndarray | None = None) -> tuple[int, int]:
    """(:func:`first_speech_frame`, :func:`last_speech_frame`) of a whole recording, from one
    computation of its speech-band level (the offline mapping needs both); ``band_db``: that
    level (:func:`~lipmotion.features.speech_band_db`, (T,) dB), where the caller has it."""
    n = features.n_frames
    if n == 0:
        return 0, 0
    level = (speech_band_db(features.energy_db, features.lpc, features.rate) if band_db is None
             else np.asarray(band_db, dtype=np.float64))
    heard = level > LevelParams.absolute_floor_db
    if not heard.any():
        return 0, n
    p90 = np.percentile(level[heard], 90)
    end = np.flatnonzero(level >= p90 - float(gate.trailing_gate_db))[-1]
    end = min(n, int(end) + 1 + int(gate.trailing_gate_margin_frames))
    margin = int(gate.leading_gate_margin_frames)
    start = max(0, int(np.argmax(level >= p90 - float(gate.leading_gate_db))) - margin)
    if start == 0:
        return 0, end
    sound = level[:start] > np.percentile(level[heard], 5) + 10.0
    resonant = sound & (prediction_gain_db(features.lpc[:start]) >= gate.leading_gate_resonance_db)
    if resonant.any():
        start = min(start, max(0, int(np.argmax(resonant)) - margin))
    return start, end


def _padded_rows(features: Features, model: FrameModel | None, profile: Profile | str | None,
                 block_frames: int | None = None):
    """(the model, its per-frame input rows with the first repeated ``past`` times before and the
    last ``ahead`` times after, or None without frames, the loudness): the causal Mapper's rows,
    built ``block_frames`` at a time (None: in one go)."""
    mapper = Mapper(profile, "causal", model)
    mapper._check(features)
    m = mapper.model
    loud, rel = mapper._level.process(
        speech_band_db(features.energy_db, features.lpc, features.rate))
    t = features.n_frames
    step = block_frames or max(t, 1)
    parts = [mapper._rows_of(features.slice(a, a + step), loud[a: a + step], rel[a: a + step])
             for a in range(0, t, step)]
    rows = np.vstack(parts) if parts else None
    if rows is None or rows.shape[0] == 0:
        return m, None, loud
    return m, np.vstack([np.repeat(rows[:1], m.past, axis=0), rows,
                         np.repeat(rows[-1:], m.ahead, axis=0)]), loud


def model_inputs(features: Features, model: FrameModel | None = None,
                 profile: Profile | str | None = None) -> tuple[np.ndarray, np.ndarray]:
    """The frame model's stacked inputs for a whole recording, as the Mapper builds them.

    Returns ``(x, loudness)``: x (T, (past + ahead + 1) * model.n_inputs_per_frame) and the
    per-frame loudness (T,). Used by ``tools/train_mapping.py``, so training
    sees exactly what :class:`Mapper` feeds the network.
    """
    m, rows, loud = _padded_rows(features, model, profile)
    if rows is None:
        return np.zeros((0, (m.past + m.ahead + 1) * m.n_inputs_per_frame)), loud
    return stack_context(rows, m.past, m.ahead), loud


def frame_outputs(features: Features, model: FrameModel | None = None,
                  profile: Profile | str | None = None,
                  block_frames: int = MAP_BLOCK_FRAMES) -> np.ndarray:
    """The frame model's outputs (T, :data:`TARGET_NAMES`) for a whole recording, in 0..1: the
    network on :func:`model_inputs`, with the stacked inputs built and held ``block_frames`` at
    a time (a 10-min recording's would take about 250 MB at once)."""
    m, rows, _ = _padded_rows(features, model, profile, block_frames)
    if rows is None:
        return np.zeros((0, len(TARGET_NAMES)))
    t, context = features.n_frames, m.past + m.ahead
    return np.vstack([m.forward(stack_context(rows[a: min(a + block_frames, t) + context],
                                              m.past, m.ahead))
                      for a in range(0, t, block_frames)])
