"""Life: blinks, gaze shifts and small speech-following head motion, from the control track.

Nothing here changes the lips: it is computed after the mapping, from the
control track (and the speech's energy when given), deterministically from a
seed, and applied on top of the deformed face.

Blinks (:func:`life_track`): one every 2-6 s (uniform), each 100-300 ms long
(closing in a third of it, opening in the rest), and one more at most phrase
ends (speech followed by a pause of at least 0.25 s, when the last blink was
over a second ago), as people blink at syntactic boundaries. Both eyes blink
together.

Gaze: the eyes hold a point and jump to the next every 0.8-3 s (a saccade of 50 ms),
within 4 degrees left and right and 2.5 up and down, back to the middle (the listener)
a third of the time; both eyes together, in pauses too.

Head motion: a nod (pitch, chin down) on each stressed syllable, a peak of
the speech activity (jaw opening and muscle effort, or the energy) that stands
out from its neighbours, of 1-3 degrees by its prominence, smoothed by a
critically damped response of about 0.25 s; plus a slow sway of yaw and roll
within 1.5 degrees. Everything is multiplied by a speech envelope, so the head
is still in pauses.

:class:`LifeApplier` adds the blink shapes (the ICT head's ``eyeBlink_L/R``) and the gaze
shapes (:data:`GAZE_SHAPES`, the eyeballs turned about their centres), and turns the head
about a point in the neck, blended to nothing at the base of the neck.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..controls import ControlTrack
from .muscles import smoothstep

#: Blink intervals and durations, seconds.
BLINK_INTERVAL_S = (2.0, 6.0)
BLINK_DURATION_S = (0.10, 0.30)
#: Largest nod and sway, degrees.
MAX_NOD_DEG = 3.0
MAX_SWAY_DEG = 1.5
#: Gaze: fixations 0.8-3 s long, saccades of 50 ms, within these angles (degrees), and the
#: share of saccades that go back to the middle.
GAZE_INTERVAL_S = (0.8, 3.0)
SACCADE_S = 0.05
MAX_GAZE_YAW_DEG, MAX_GAZE_PITCH_DEG = 4.0, 2.5
GAZE_HOME_SHARE = 0.35
#: The gaze shapes a face may carry (both eyeballs turned by :data:`GAZE_SHAPE_DEG` toward the
#: subject's left, right, up, down), and the turn each stands for at weight 1.
GAZE_SHAPES = ("eyesLookLeft", "eyesLookRight", "eyesLookUp", "eyesLookDown")
GAZE_SHAPE_DEG = 10.0


@dataclass(frozen=True)
class LifeTrack:
    """Blink weights and head angles over time.

    Attributes
    ----------
    times : ndarray (T,)
        Seconds.
    blink_left, blink_right : ndarray (T,)
        Eyelid closure in [0, 1] (1 = shut).
    head_pitch, head_yaw, head_roll : ndarray (T,)
        Head rotation, degrees: pitch positive = chin down (a nod), yaw
        positive = toward the subject's left, roll positive = the top toward
        the subject's right.
    gaze_yaw, gaze_pitch : ndarray (T,)
        Both eyes' turn in the head, degrees, signed as the head's (yaw positive toward the
        subject's left, pitch positive down); zeros when not given.
    """

    times: np.ndarray
    blink_left: np.ndarray
    blink_right: np.ndarray
    head_pitch: np.ndarray
    head_yaw: np.ndarray
    head_roll: np.ndarray
    gaze_yaw: np.ndarray | None = None
    gaze_pitch: np.ndarray | None = None

    def __post_init__(self) -> None:
        for name in ("gaze_yaw", "gaze_pitch"):
            if getattr(self, name) is None:
                object.__setattr__(self, name, np.zeros_like(np.asarray(self.times, np.float64)))

    @classmethod
    def still(cls, times: np.ndarray) -> LifeTrack:
        t = np.asarray(times, dtype=np.float64)
        z = np.zeros_like(t)
        return cls(t, z, z.copy(), z.copy(), z.copy(), z.copy(), z.copy(), z.copy())

    def at(self, times: np.ndarray) -> LifeTrack:
        """Linearly interpolated at other times (held at the ends)."""
        t = np.asarray(times, dtype=np.float64)
        if self.times.size == 0:
            return LifeTrack.still(t)
        f = [np.interp(t, self.times, a) for a in (self.blink_left, self.blink_right,
                                                   self.head_pitch, self.head_yaw, self.head_roll,
                                                   self.gaze_yaw, self.gaze_pitch)]
        return LifeTrack(t, *f)

    def shape_weights(self) -> dict[str, np.ndarray]:
        """The weight of each blink and gaze shape per frame (:data:`GAZE_SHAPES`)."""
        k = 1.0 / GAZE_SHAPE_DEG
        return {"eyeBlink_L": self.blink_left, "eyeBlink_R": self.blink_right,
                "eyesLookLeft": np.maximum(self.gaze_yaw, 0.0) * k,
                "eyesLookRight": np.maximum(-self.gaze_yaw, 0.0) * k,
                "eyesLookUp": np.maximum(-self.gaze_pitch, 0.0) * k,
                "eyesLookDown": np.maximum(self.gaze_pitch, 0.0) * k}


def _activity(track: ControlTrack, energy: np.ndarray | None) -> np.ndarray:
    """Speech activity in [0, 1] per frame: the energy when given, else jaw and effort."""
    if energy is not None:
        e = np.asarray(energy, dtype=np.float64)
        top = np.percentile(e, 95) if e.size else 1.0
        return np.clip(e / max(top, 1e-12), 0.0, 1.0)
    a = track.jaw_angle / 12.0 + 0.5 * np.clip(track.contractions, 0, 1).sum(axis=1) / 3.0
    return np.clip(a, 0.0, 1.0)


def _smooth(x: np.ndarray, dt: float, tau: float) -> np.ndarray:
    """Critically damped second-order low pass (two one-pole passes), time constant tau.

    Each pass is y[n] = k x[n] + (1 - k) y[n-1], started at rest at x[0]: the arithmetic of
    scipy.signal.lfilter's, to the bit, without importing scipy.signal (over a second).
    """
    if x.size == 0:
        return x
    k = float(1.0 - np.exp(-dt / max(tau, 1e-6)))
    a = 1.0 - k
    y = np.asarray(x, dtype=np.float64).tolist()
    for _ in range(2):
        z = y[0] * a
        for n, v in enumerate(y):
            z = k * v + z
            y[n] = z
            z = a * z
    return np.array(y)


def life_track(track: ControlTrack, seed: int = 0, energy: np.ndarray | None = None,
               rate: float = 100.0) -> LifeTrack:
    """Blinks and head motion for a control track (see the module docstring).

    Parameters
    ----------
    track : ControlTrack
        The lips' controls (any frame times).
    seed : int
        The same seed gives the same blinks and motion.
    energy : ndarray (T,), optional
        The speech's frame energy at ``track.times`` (any scale); better than
        the controls at telling speech from pauses.
    rate : float
        Frames per second of the life track.
    """
    rng = np.random.default_rng(seed)
    duration = float(max(track.duration, track.times[-1] if track.n_frames else 0.0))
    n = max(int(np.ceil(duration * rate)) + 1, 1)
    t = np.arange(n) / rate
    if track.n_frames:
        act_src = _activity(track, energy)
        act = np.interp(t, track.times, act_src)
    else:
        act = np.zeros(n)
    dt = 1.0 / rate
    speaking = (act > 0.15).astype(np.float64)
    envelope = np.clip(_smooth(speaking, dt, 0.12) * 1.6, 0.0, 1.0)

    # blinks: background ones at 2-6 s intervals, and one at most phrase ends
    starts = []
    s = rng.uniform(0.3, BLINK_INTERVAL_S[1] * 0.6)
    while s < duration:
        starts.append(s)
        s += rng.uniform(*BLINK_INTERVAL_S)
    pause = act < 0.1
    run = 0
    for i in range(1, n):
        run = run + 1 if pause[i] else 0
        if run == int(0.25 * rate) and np.any(~pause[max(0, i - int(1.0 * rate)):i - run]):
            at = t[i - run] + rng.uniform(0.0, 0.15)
            if all(abs(at - b) > 1.0 for b in starts):
                starts.append(at)
    blink = np.zeros(n)
    for b in sorted(starts):
        d = rng.uniform(*BLINK_DURATION_S)
        close = d / 3.0
        u = t - b
        shape = np.where(u < close, smoothstep(u / close), 1.0 - smoothstep((u - close) / (d - close)))
        blink = np.maximum(blink, np.where((u >= 0) & (u <= d), shape, 0.0))

    # nods: prominent peaks of the activity (stressed syllables)
    nod = np.zeros(n)
    smooth_act = _smooth(act, dt, 0.03)
    win = int(0.2 * rate)
    for i in range(1, n - 1):
        lo, hi = max(0, i - win), min(n, i + win + 1)
        if smooth_act[i] == smooth_act[lo:hi].max() and smooth_act[i] > 0.35:
            base = min(smooth_act[max(0, i - 2 * win):i + 1].min(), smooth_act[i:i + 2 * win + 1].min())
            prominence = smooth_act[i] - base
            if prominence > 0.2:
                nod[i] += MAX_NOD_DEG * min(prominence, 1.0) * rng.uniform(0.6, 1.0)
    # an impulse through a critically damped response: a nod of about a quarter second
    tau = 0.08
    pitch = _smooth(nod, dt, tau) * np.e / (1.0 - np.exp(-dt / tau))  # peak = the impulse
    pitch = np.clip(pitch, 0.0, MAX_NOD_DEG)
    freq = rng.uniform(0.15, 0.35, 2)
    phase = rng.uniform(0, 2 * np.pi, 2)
    yaw = MAX_SWAY_DEG * 0.8 * np.sin(2 * np.pi * freq[0] * t + phase[0])
    roll = MAX_SWAY_DEG * 0.5 * np.sin(2 * np.pi * freq[1] * t + phase[1])
    gaze_yaw, gaze_pitch = _gaze(t, duration, seed)
    return LifeTrack(t, blink, blink * 0.98, pitch * envelope, yaw * envelope, roll * envelope,
                     gaze_yaw, gaze_pitch)


def _gaze_target(rng: np.random.Generator) -> tuple[float, float]:
    """The next fixation's (yaw, pitch), degrees: the middle, or a point within the limits."""
    if rng.uniform() < GAZE_HOME_SHARE:
        return 0.0, 0.0
    return (float(rng.uniform(-1, 1)) * MAX_GAZE_YAW_DEG, float(rng.uniform(-1, 1)) * MAX_GAZE_PITCH_DEG)


def _gaze(t: np.ndarray, duration: float, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """Fixations and saccades at times ``t`` (their own random stream: the blinks and the
    head's motion are those of the same seed without gaze)."""
    rng = np.random.default_rng([seed, 2])
    yaw, pitch = np.zeros_like(t), np.zeros_like(t)
    s, here = float(rng.uniform(0.5, 2.0)), (0.0, 0.0)
    while s < duration:
        there = _gaze_target(rng)
        u = smoothstep((t - s) / SACCADE_S)
        after = t >= s
        yaw[after] = (here[0] + (there[0] - here[0]) * u)[after]
        pitch[after] = (here[1] + (there[1] - here[1]) * u)[after]
        here = there
        s += float(rng.uniform(*GAZE_INTERVAL_S))
    return yaw, pitch


def _rotation(axis: np.ndarray, deg: np.ndarray) -> np.ndarray:
    """Rotation matrices [T, 3, 3] about a unit axis by angles [T] (degrees)."""
    t = np.radians(np.asarray(deg, dtype=np.float64))
    a = axis / np.linalg.norm(axis)
    k = np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])
    return (np.eye(3)[None] + np.sin(t)[:, None, None] * k[None]
            + (1.0 - np.cos(t))[:, None, None] * (k @ k)[None])


class LifeApplier:
    """Adds blinks and head motion to deformed frames of one face.

    Parameters
    ----------
    face : Face
        Its ``shapes`` give the blinks (faces without them do not blink); its
        landmarks place the head's pivot at the top of the neck, 1.9 mouth
        widths behind the lips.
    """

    def __init__(self, face):
        self.shapes = {k: (np.asarray(i), np.asarray(d, np.float32))
                       for k, (i, d) in getattr(face, "shapes", {}).items()}
        lm = face.landmarks
        up, fwd = lm.up / np.linalg.norm(lm.up), lm.forward / np.linalg.norm(lm.forward)
        fwd = fwd - up * (fwd @ up)
        fwd /= np.linalg.norm(fwd)
        self.up, self.forward = up, fwd
        self.left = np.cross(up, fwd)
        p = lm.points
        w = float(np.linalg.norm(p["mouth_corner_left"] - p["mouth_corner_right"]))
        stomion = 0.5 * (p["upper_lip_inner"] + p["lower_lip_inner"])
        # the top of the neck (atlanto-occipital joint): behind the jaw joints, about the
        # height of the lips; the neck below blends to its base over 1.8 mouth widths
        self.pivot = stomion - 1.9 * w * fwd
        v = face.mesh.vertices
        h = (v - self.pivot) @ up
        self.weight = (1.0 - smoothstep(-h / (1.8 * w))).astype(np.float32)

    def rotations(self, life: LifeTrack) -> np.ndarray:
        """The head's rotation per frame, [T, 3, 3] (pitch, then yaw, then roll)."""
        return (_rotation(self.left, life.head_pitch) @ _rotation(self.up, life.head_yaw)
                @ _rotation(self.forward, life.head_roll))

    def model_matrices(self, life: LifeTrack) -> np.ndarray:
        """The head's motion as rigid 4x4 matrices about the pivot, [T, 4, 4] (the renderer's)."""
        rot = self.rotations(life)
        m = np.tile(np.eye(4), (rot.shape[0], 1, 1))
        m[:, :3, :3] = rot
        m[:, :3, 3] = self.pivot - rot @ self.pivot
        return m

    def apply(self, vertices: np.ndarray, life: LifeTrack, rotate: bool = True) -> np.ndarray:
        """Frames [T, V, 3] (modified in place and returned) with ``life`` at the same T.

        ``rotate`` False adds the blinks only (the renderer turns the head, see
        :meth:`model_matrices`).
        """
        v = vertices
        if v.ndim == 2:
            v = v[None]
        for name, weights in life.shape_weights().items():
            if name in self.shapes and np.any(weights):
                idx, delta = self.shapes[name]
                v[:, idx] += np.asarray(weights, np.float32)[:, None, None] * delta[None]
        if rotate and (np.any(life.head_pitch) or np.any(life.head_yaw) or np.any(life.head_roll)):
            rot = self.rotations(life).astype(np.float32)
            pivot = self.pivot.astype(np.float32)
            w = self.weight[None, :, None]
            rel = v - pivot
            turned = np.einsum("tij,tvj->tvi", rot, rel)
            v += w * (turned - rel)
        return vertices


class LiveLife:
    """The same life, causally, one frame at a time (the live window).

    Blinks follow a seeded 2-6 s schedule plus one when a phrase ends (0.25 s of
    pause after speech); a nod starts when the activity rises through 0.5 (a
    stressed syllable's onset) and lasts about a quarter second; the sway is
    the offline one's. All of it is multiplied by a speech envelope.
    """

    def __init__(self, seed: int = 0):
        self.rng = np.random.default_rng(seed)
        self.next_blink = float(self.rng.uniform(0.3, BLINK_INTERVAL_S[1] * 0.6))
        self.blink_start, self.blink_len = -1.0, 0.2
        self.last_blink = -10.0
        self.pause_since, self.spoke = None, False
        self.nod_start, self.nod_amp = -10.0, 0.0
        self.prev_act, self.envelope = 0.0, 0.0
        self.freq = self.rng.uniform(0.15, 0.35, 2)
        self.phase = self.rng.uniform(0, 2 * np.pi, 2)
        self.last_t = None
        self.gaze_rng = np.random.default_rng([seed, 2])
        self.next_saccade = float(self.gaze_rng.uniform(0.5, 2.0))
        self.saccade_start, self.gaze_from, self.gaze_to = -1.0, (0.0, 0.0), (0.0, 0.0)

    def _blink(self, t: float) -> None:
        self.blink_start, self.last_blink = t, t
        self.blink_len = float(self.rng.uniform(*BLINK_DURATION_S))
        self.next_blink = t + float(self.rng.uniform(*BLINK_INTERVAL_S))

    def step(self, t: float, jaw_angle: float, contractions) -> LifeTrack:
        """The life at time ``t`` (seconds, increasing) given this frame's controls."""
        dt = 0.0 if self.last_t is None else max(t - self.last_t, 0.0)
        self.last_t = t
        act = float(np.clip(jaw_angle / 12.0 + 0.5 * np.clip(contractions, 0, 1).sum() / 3.0, 0, 1))
        speaking = act > 0.15
        k = 1.0 - np.exp(-dt / 0.12) if dt > 0 else 0.0
        self.envelope += k * ((1.0 if speaking else 0.0) - self.envelope)
        if t >= self.next_blink:
            self._blink(t)
        if speaking:
            self.pause_since, self.spoke = None, True
        elif self.spoke:
            self.pause_since = t if self.pause_since is None else self.pause_since
            if t - self.pause_since >= 0.25:
                self.spoke = False
                if t - self.last_blink > 1.0:
                    self._blink(t)
        if act > 0.5 >= self.prev_act and t - self.nod_start > 0.35:
            self.nod_start, self.nod_amp = t, MAX_NOD_DEG * float(self.rng.uniform(0.5, 0.9))
        self.prev_act = act
        u = (t - self.blink_start) / self.blink_len
        blink = 0.0 if not 0.0 <= u <= 1.0 else float(
            smoothstep(np.array(u * 3.0)) if u < 1 / 3 else 1.0 - smoothstep(np.array((u - 1 / 3) * 1.5)))
        v = (t - self.nod_start) / 0.3
        nod = self.nod_amp * np.sin(np.pi * v) ** 2 if 0.0 <= v <= 1.0 else 0.0
        env = min(self.envelope * 1.6, 1.0)
        yaw = MAX_SWAY_DEG * 0.8 * np.sin(2 * np.pi * self.freq[0] * t + self.phase[0]) * env
        roll = MAX_SWAY_DEG * 0.5 * np.sin(2 * np.pi * self.freq[1] * t + self.phase[1]) * env
        if t >= self.next_saccade:
            self.gaze_from, self.gaze_to = self.gaze_to, _gaze_target(self.gaze_rng)
            self.saccade_start = self.next_saccade
            self.next_saccade += float(self.gaze_rng.uniform(*GAZE_INTERVAL_S))
        g = float(smoothstep(np.array((t - self.saccade_start) / SACCADE_S)))
        gaze = [a + (b - a) * g for a, b in zip(self.gaze_from, self.gaze_to, strict=True)]
        one = np.array([t])
        return LifeTrack(one, np.array([blink]), np.array([blink * 0.98]),
                         np.array([nod * env]), np.array([yaw]), np.array([roll]),
                         np.array([gaze[0]]), np.array([gaze[1]]))
