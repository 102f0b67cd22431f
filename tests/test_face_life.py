"""Blinks and head motion (lipmotion.face.life): rates, durations, stillness, determinism."""

from __future__ import annotations

import numpy as np
import pytest

from lipmotion.controls import N_MUSCLES, ControlTrack
from lipmotion.face.life import LifeApplier, LifeTrack, LiveLife, life_track


def _speech_track(seconds=30.0, rate=100.0, pauses=((8.0, 10.0), (18.0, 21.0))):
    """Syllable-rate jaw motion with silent pauses."""
    t = np.arange(int(seconds * rate) + 1) / rate
    jaw = 6.0 * (1 + np.sin(2 * np.pi * 4.0 * t)) * (0.6 + 0.4 * np.sin(2 * np.pi * 0.7 * t))
    for a, b in pauses:
        jaw[(t >= a) & (t < b)] = 0.0
    c = np.zeros((t.size, N_MUSCLES))
    c[:, 0] = 0.2 * (jaw > 0)
    return ControlTrack(t, c, jaw, seconds)


def _blinks(life: LifeTrack):
    on = life.blink_left > 0.02
    starts = np.flatnonzero(on[1:] & ~on[:-1]) + 1
    ends = np.flatnonzero(~on[1:] & on[:-1]) + 1
    return life.times[starts], (ends[: starts.size] - starts[: ends.size]) / 100.0


def test_blinks_come_every_two_to_six_seconds_and_last_100_to_300_ms():
    life = life_track(_speech_track(), seed=3)
    starts, durations = _blinks(life)
    assert 30 / 6 <= starts.size <= 30 / 2 + 3  # background rate plus phrase ends
    assert np.all(np.diff(starts) <= 6.0 + 0.01)
    assert np.all((durations >= 0.08) & (durations <= 0.31))
    assert life.blink_left.max() == pytest.approx(1.0, abs=0.05)


def test_a_blink_follows_most_phrase_ends():
    life = life_track(_speech_track(), seed=1)
    starts, _ = _blinks(life)
    for pause_start in (8.0, 18.0):
        assert np.any((starts > pause_start) & (starts < pause_start + 0.6)) or np.any(
            np.abs(starts - pause_start) < 1.0)


def test_head_nods_with_speech_within_a_few_degrees_and_is_still_in_pauses():
    life = life_track(_speech_track(), seed=0)
    assert 0.5 < life.head_pitch.max() <= 3.0
    assert np.abs(life.head_yaw).max() <= 1.5 and np.abs(life.head_roll).max() <= 1.5
    deep_pause = (life.times > 19.0) & (life.times < 20.8)
    for a in (life.head_pitch, life.head_yaw, life.head_roll):
        assert np.abs(a[deep_pause]).max() < 0.05


def test_life_is_deterministic_given_the_seed():
    track = _speech_track(12.0)
    a, b, c = life_track(track, seed=7), life_track(track, seed=7), life_track(track, seed=8)
    assert np.array_equal(a.blink_left, b.blink_left) and np.array_equal(a.head_pitch, b.head_pitch)
    assert not np.array_equal(a.blink_left, c.blink_left)


def test_a_silent_track_keeps_the_head_still_but_blinks():
    t = np.arange(1001) / 100.0
    silent = ControlTrack(t, np.zeros((t.size, N_MUSCLES)), np.zeros(t.size), 10.0)
    life = life_track(silent, seed=0)
    assert np.all(life.head_pitch == 0) and np.abs(life.head_yaw).max() == 0
    assert _blinks(life)[0].size >= 2


def test_the_blink_shape_closes_the_ict_heads_eyelids(face):
    assert "eyeBlink_L" in face.shapes
    applier = LifeApplier(face)
    v = face.mesh.vertices.astype(np.float32)[None].copy()
    shut = LifeTrack(np.zeros(1), np.ones(1), np.zeros(1), np.zeros(1), np.zeros(1), np.zeros(1))
    applier.apply(v, shut)
    idx, delta = face.shapes["eyeBlink_L"]
    lid = idx[np.argmax(np.linalg.norm(delta, axis=1))]
    assert v[0, lid, 1] < face.mesh.vertices[lid, 1] - 0.5  # the upper lid comes down (cm)
    right = face.shapes["eyeBlink_R"][0]
    assert np.allclose(v[0, right[~np.isin(right, idx)]], face.mesh.vertices[right[~np.isin(right, idx)]])


def test_head_rotation_turns_the_head_and_leaves_the_neck_base():
    from lipmotion.face.rig import builtin_face

    face = builtin_face("ict")
    applier = LifeApplier(face)
    v = face.mesh.vertices.astype(np.float32)[None].copy()
    nod = LifeTrack(np.zeros(1), np.zeros(1), np.zeros(1), np.full(1, 3.0), np.zeros(1), np.zeros(1))
    applier.apply(v, nod)
    chin = face.landmarks.indices["chin"]
    assert v[0, chin, 1] < face.mesh.vertices[chin, 1] - 0.2  # chin down by about 0.5 cm
    base = np.argmin(face.mesh.vertices[:, 1])
    assert np.allclose(v[0, base], face.mesh.vertices[base], atol=1e-4)


def test_live_life_blinks_and_nods_causally():
    live = LiveLife(seed=0)
    blink, pitch = [], []
    for k in range(1000):  # 10 s at 100 frames/s, speaking
        t = k / 100.0
        jaw = 6.0 * (1 + np.sin(2 * np.pi * 4.0 * t))
        s = live.step(t, jaw, np.zeros(N_MUSCLES))
        blink.append(s.blink_left[0])
        pitch.append(s.head_pitch[0])
    assert max(blink) > 0.9 and 0.5 < max(pitch) <= 3.0


@pytest.mark.parametrize("n, tau", [(1, 0.3), (2, 0.05), (500, 0.3), (5000, 2.0)])
def test_the_smoothing_is_scipys_two_pass_filter_to_the_bit(n, tau):
    from scipy.signal import lfilter

    from lipmotion.face.life import _smooth

    x = np.random.default_rng(n).standard_normal(n) * 3
    k = 1.0 - np.exp(-(1 / 30) / tau)
    y = x
    for _ in range(2):
        y = lfilter([k], [1.0, k - 1.0], y, zi=[y[0] * (1.0 - k)])[0]
    np.testing.assert_array_equal(_smooth(x, 1 / 30, tau), y)


def _fixations(angle: np.ndarray, times: np.ndarray):
    """Start times of the gaze's jumps (a change of over 0.05 degrees in 10 ms)."""
    moving = np.abs(np.diff(angle)) > 0.05 * np.diff(times) / 0.01
    starts = np.flatnonzero(moving[1:] & ~moving[:-1]) + 1
    return times[starts], moving


def test_the_eyes_hold_a_point_and_jump_to_the_next_every_one_to_three_seconds():
    life = life_track(_speech_track(60.0), seed=4)
    assert np.abs(life.gaze_yaw).max() <= 4.0 and np.abs(life.gaze_pitch).max() <= 2.5
    assert np.abs(life.gaze_yaw).max() > 1.0
    jumps, moving = _fixations(np.hypot(life.gaze_yaw, life.gaze_pitch), life.times)
    assert 60 / 3.0 - 2 <= jumps.size <= 60 / 0.8  # some jumps go nowhere (middle to middle)
    assert moving.mean() < 0.1  # a saccade takes 50 ms: the eyes are still in between
    again = life_track(_speech_track(60.0), seed=4)
    other = life_track(_speech_track(60.0), seed=5)
    assert np.array_equal(life.gaze_yaw, again.gaze_yaw) and not np.array_equal(life.gaze_yaw, other.gaze_yaw)
    # the gaze has its own random stream: the blinks and the head are those of the same seed
    assert np.array_equal(life.blink_left, again.blink_left)


def test_the_gaze_turns_the_ict_heads_eyeballs_about_their_centres(face):
    from lipmotion.face.ict import _sphere_centre

    applier = LifeApplier(face)
    v = face.mesh.vertices
    eyes = face.mesh.part("eyes")
    left = eyes[v[eyes, 0] > 0]
    centre = _sphere_centre(v[left])
    front = left[np.argmax(v[left, 2])]
    for yaw, pitch in ((4.0, 0.0), (-4.0, 0.0), (0.0, 2.5), (0.0, -2.5)):
        look = LifeTrack(np.zeros(1), np.zeros(1), np.zeros(1), np.zeros(1), np.zeros(1),
                         np.zeros(1), np.full(1, yaw), np.full(1, pitch))
        out = applier.apply(v.astype(np.float32)[None].copy(), look)[0]
        before, after = v[front] - centre, out[front] - centre
        turned = np.degrees(np.arctan2(after[0], after[2]) - np.arctan2(before[0], before[2]))
        tipped = np.degrees(np.arctan2(-after[1], after[2]) - np.arctan2(-before[1], before[2]))
        assert turned == pytest.approx(yaw, abs=0.1) and tipped == pytest.approx(pitch, abs=0.1)
        assert np.allclose(np.linalg.norm(out[left] - centre, axis=1),
                           np.linalg.norm(v[left] - centre, axis=1), atol=0.01)  # a turn, 0.1 mm
        others = np.setdiff1d(np.arange(face.mesh.n_vertices), eyes)
        assert np.array_equal(out[others], v[others].astype(np.float32))


def test_live_life_moves_the_eyes_too():
    live = LiveLife(seed=0)
    yaw = [live.step(k / 100.0, 0.0, np.zeros(N_MUSCLES)).gaze_yaw[0] for k in range(1000)]
    assert 1.0 < np.abs(yaw).max() <= 4.0
    assert np.count_nonzero(np.abs(np.diff(yaw)) > 0.01) < 100  # jumps, then holds
