"""The one frame grid (frame k at k / fps) and the one frame-rate check, beside ControlTrack."""

from __future__ import annotations

import numpy as np
import pytest

from lipmotion.cli import main
from lipmotion.controls import (
    MAX_FPS,
    MAX_VIDEO_FPS,
    N_MUSCLES,
    ControlTrack,
    check_fps,
    frame_times,
)
from lipmotion.errors import LipmotionError
from lipmotion.export.base import output_times


@pytest.mark.parametrize("duration, fps, n_samples, n_video", [
    (1.0, 30, 31, 30), (1.01, 30, 31, 31), (0.0, 30, 1, 1), (2.5, 24, 61, 60), (0.9999999999, 10, 11, 10),
])
def test_samples_include_the_end_and_video_frames_span_it(duration, fps, n_samples, n_video):
    samples = frame_times(duration, fps)
    video = frame_times(duration, fps, span=True)
    assert samples.size == n_samples and video.size == n_video
    np.testing.assert_array_equal(samples, np.arange(n_samples) / fps)
    np.testing.assert_array_equal(video, np.arange(n_video) / fps)
    assert samples[-1] <= duration + 1e-9 < samples[-1] + 1 / fps
    assert video.size / fps >= duration - 1e-6


def test_the_track_and_the_exports_use_the_same_grid():
    t = np.linspace(0, 1.23, 50)
    track = ControlTrack(t, np.zeros((t.size, N_MUSCLES)), np.sin(t), 1.23)
    np.testing.assert_array_equal(track.resample(25).times, frame_times(1.23, 25))
    times, rate = output_times(track, 1.23, 25)
    np.testing.assert_array_equal(times, frame_times(1.23, 25))
    assert rate == 25


@pytest.mark.parametrize("bad", [0, 0.5, -30, float("nan"), float("inf"), MAX_FPS + 1, "fast", None])
def test_bad_frame_rates_are_refused_in_one_voice(bad):
    with pytest.raises(LipmotionError, match="frame rate"):
        check_fps(bad)


def test_a_video_has_its_own_ceiling():
    assert check_fps(MAX_VIDEO_FPS, MAX_VIDEO_FPS) == MAX_VIDEO_FPS
    assert check_fps(MAX_VIDEO_FPS + 1) == MAX_VIDEO_FPS + 1
    with pytest.raises(LipmotionError):
        check_fps(MAX_VIDEO_FPS + 1, MAX_VIDEO_FPS)


def test_a_control_track_of_bad_shape_is_a_lipmotion_error():
    with pytest.raises(LipmotionError, match="contractions"):
        ControlTrack(np.arange(3.0), np.zeros((2, N_MUSCLES)), np.zeros(3), 1.0)
    with pytest.raises(LipmotionError, match="1-D"):
        ControlTrack(np.zeros((2, 2)), np.zeros((2, N_MUSCLES)), np.zeros(2), 1.0)


@pytest.mark.parametrize("argv, limit", [
    (["analyze", "x.wav", "-o", "t.csv", "--fps", "1001"], "1-1000"),
    (["export", "x.wav", "-o", "a.glb", "--fps", "0.5"], "1-1000"),
    (["animate", "x.wav", "-o", "v.mp4", "--fps", "300"], "1-240"),
    (["batch", "x.wav", "-o", "out", "-f", "video", "--fps", "241"], "1-240"),
])
def test_the_cli_names_the_flag_and_the_range(argv, limit, capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert main(argv) != 0
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--fps" in err[0] and limit in err[0], err
