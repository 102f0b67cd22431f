"""Live mode without devices: the device clock, the audio path, frames, sinks' plumbing."""

from __future__ import annotations

import json
import threading
import time

import numpy as np
import pytest

from lipmotion.audio import ANALYSIS_RATE, load, sample_path
from lipmotion.controls import MUSCLE_NAMES
from lipmotion.errors import LipmotionError
from lipmotion.features import analyze
from lipmotion.live.clock import DeviceClock
from lipmotion.live.loop import FrameHub, LiveLoop, LivePipeline, RunningStats
from lipmotion.live.osc import VmcEncoder, parse_host_port, vmc_bundle
from lipmotion.live.sources import FileSource
from lipmotion.mapping import load_model, map_features

from .conftest import write_closed_mouth_model


@pytest.fixture(scope="module")
def speech():
    a = load(sample_path())
    return a.samples[: int(3.0 * a.rate)].astype(np.float64)


# --------------------------------------------------------------------------- clock


def test_clock_follows_the_device_sample_count_without_drift():
    """A device whose crystal runs 40 ppm fast, 10 minutes, a callback every 10 ms with
    jittered timestamps: the audible position stays on the device's own count."""
    nominal, actual = 48000.0, 48000.0 * (1 + 40e-6)
    clock = DeviceClock(nominal)
    rng = np.random.default_rng(0)
    block = 480
    t0 = 100.0
    latency = 0.05
    errors = []
    for k in range(60_000):  # 600 s of callbacks
        pos = k * block
        true_dac = t0 + pos / actual + latency
        clock.anchor(pos, true_dac + rng.normal(0, 0.0005))
        if k % 1000 == 999:
            # between callbacks: query a few ms later and compare with the truth
            at = true_dac + 0.004
            heard_true = (at - t0 - latency) * actual
            errors.append((clock.position(at) - heard_true) / nominal)
    errors = np.abs(np.array(errors))
    assert errors.max() < 0.002  # < 2 ms at every minute mark, also after 10 minutes
    # a wall clock at the nominal rate would be 24 ms off by then
    assert 600 * 40e-6 > 0.02


def test_clock_before_start_and_outliers():
    clock = DeviceClock(1000.0, history=5)
    assert not clock.started and clock.position(1.0) == -np.inf
    for k in range(5):
        clock.anchor(k * 100, 10.0 + k * 0.1)
    assert clock.started
    assert clock.seconds(10.25) == pytest.approx(0.25)
    clock.anchor(500, 10.5 + 0.3)  # one late timestamp is outvoted by the median
    assert clock.seconds(10.55) == pytest.approx(0.55)
    assert clock.time_of(250) == pytest.approx(10.25)


def test_clock_follows_a_step_after_two_callbacks():
    """An underrun: the device plays 60 ms of silence, so every later sample is heard later."""
    clock = DeviceClock(1000.0, history=5)
    for k in range(10):
        clock.anchor(k * 10, 5.0 + k * 0.01)
    assert clock.seconds(5.2) == pytest.approx(0.2)
    clock.anchor(100, 5.0 + 0.1 + 0.06)
    assert clock.seconds(5.2) == pytest.approx(0.2)  # one odd timestamp: outvoted
    clock.anchor(110, 5.0 + 0.11 + 0.06)
    assert clock.seconds(5.26) == pytest.approx(0.2)  # confirmed: followed


def test_display_position_holds_small_steps_back():
    clock = DeviceClock(1000.0, history=1)
    now = time.perf_counter()
    clock.anchor(0, now)
    a = clock.display_position()
    clock.anchor(0, now + 0.01)  # the estimate moves 10 ms back
    assert clock.display_position() >= a


# --------------------------------------------------------------------------- audio path


def test_pipeline_gives_the_offline_causal_frames_for_any_block_size(face, speech):
    from lipmotion.audio import Audio

    ref = map_features(analyze(Audio(speech.astype(np.float32), ANALYSIS_RATE)), mode="causal")
    for block in (44, 441, 1000):
        p = LivePipeline(face, mode="causal")
        frames = []
        for i in range(0, speech.size, block):
            frames += p.push(speech[i:i + block])
        frames += p.flush()
        assert len(frames) == ref.n_frames
        assert np.allclose([f.time for f in frames], ref.times)
        assert np.allclose(np.array([f.contractions for f in frames]), ref.contractions, atol=1e-9)
        assert np.allclose([f.jaw_angle for f in frames], ref.jaw_angle, atol=1e-9)


def test_live_and_play_take_your_own_model(face, speech, tmp_path):
    """--model for `lipmotion live` / `play`: the pipeline maps with it; a bad one fails at once."""
    from lipmotion.live.app import run_live, run_play

    write_closed_mouth_model(tmp_path, "causal")
    ref = LivePipeline(face, mode="causal")
    own = LivePipeline(face, mode="causal", model=load_model(tmp_path, "causal"))
    jaw_ref = max(f.jaw_angle for f in ref.push(speech) + ref.flush())
    jaw_own = max(f.jaw_angle for f in own.push(speech) + own.flush())
    assert jaw_ref > 3.0 and jaw_own < 0.1 * jaw_ref
    with pytest.raises(LipmotionError, match="holds no offline_model.json"):
        run_play(sample_path(), face, model=tmp_path, window=False, device="no such device")
    with pytest.raises(LipmotionError, match="no such model"):
        run_live(face=face, model=tmp_path / "none.json", window=False,
                 source=FileSource(sample_path(), realtime=False))


def test_algorithmic_latency_within_50_ms(face):
    p = LivePipeline(face, mode="causal")
    assert p.latency_seconds(0.004) <= 0.050
    # devices at 44.1 or 48 kHz: the live resampler adds about 2 ms
    for rate in (44100, 48000):
        assert LivePipeline(face, mode="causal", input_rate=rate).latency_seconds(0.004) <= 0.050


@pytest.mark.parametrize("rate", [44100, 48000])
def test_pipeline_resamples_device_rates(face, speech, rate):
    from lipmotion.audio import resample

    x = resample(speech, ANALYSIS_RATE, rate)
    p = LivePipeline(face, mode="causal", input_rate=rate)
    frames = []
    block = int(0.004 * rate)
    for i in range(0, x.size, block):
        frames += p.push(x[i:i + block])
    frames += p.flush()
    q = LivePipeline(face, mode="causal")
    ref = q.push(speech) + q.flush()
    assert abs(len(frames) - len(ref)) <= 1
    n = min(len(frames), len(ref))
    jaw = np.array([f.jaw_angle for f in frames[:n]])
    jaw_ref = np.array([f.jaw_angle for f in ref[:n]])
    assert np.corrcoef(jaw, jaw_ref)[0, 1] > 0.98


def test_low_latency_resampler_matches_resample_poly():
    from lipmotion.audio import resample
    from lipmotion.live.resample import LowLatencyResampler

    rate = 48000
    t = np.arange(rate) / rate
    x = sum(0.1 * np.sin(2 * np.pi * f * t + f) for f in (150, 440, 1200, 3000, 4200))
    alias = 0.2 * np.sin(2 * np.pi * 8000 * t)  # above 5,512 Hz: must not fold down to 3,025 Hz
    r = LowLatencyResampler(rate, ANALYSIS_RATE)
    y = np.concatenate([r.push((x + alias)[i:i + 192]) for i in range(0, x.size, 192)] + [r.flush()])
    ref = resample(x, rate, ANALYSIS_RATE)
    assert y.size == ref.size
    inner = slice(300, -300)
    assert np.sqrt(np.mean((y[inner] - ref[inner]) ** 2)) < 2e-3 * np.sqrt(np.mean(ref[inner] ** 2))
    assert r.latency_samples / rate <= 0.0025


def test_frames_carry_mouth_arkit_and_parse_as_json(face, speech):
    from lipmotion.export.arkit import ARKIT_NAMES

    p = LivePipeline(face, mode="causal")
    frames = p.push(speech, start=0, capture_time=time.perf_counter() - speech.size / ANALYSIS_RATE)
    assert frames and p.arkit_names == ARKIT_NAMES
    loud = max(frames, key=lambda f: f.jaw_angle)
    assert loud.lip_gap_norm > frames[0].lip_gap_norm
    d = json.loads(loud.to_json(p.arkit_names))
    assert set(d) == {"time", "contractions", "jaw_angle", "mouth", "arkit", "latency"}
    assert list(d["contractions"]) == list(MUSCLE_NAMES)
    assert list(d["arkit"]) == list(ARKIT_NAMES)
    assert 0 < d["arkit"]["jawOpen"] <= 1
    assert d["mouth"]["lip_gap_norm"] == pytest.approx(loud.lip_gap_norm, abs=1e-6)
    assert d["latency"] is not None and d["latency"] > 0


def test_file_source_streams_the_file(face):
    src = FileSource(sample_path(), realtime=False).start()
    blocks = []
    while (b := src.read()) is not None:
        blocks.append(b)
    assert src.finished
    x = np.concatenate([b.samples for b in blocks])
    assert np.allclose(x, load(sample_path()).samples, atol=1e-6)
    assert [b.start for b in blocks[:3]] == [0, src.block_size, 2 * src.block_size]


def test_live_loop_over_a_file_stops_at_the_end(face):
    frames = []
    loop = LiveLoop(FileSource(sample_path(), realtime=False), face, on_frame=frames.append)
    loop.start()
    assert loop.wait(60)
    loop.stop()
    assert loop.stats.frames == len(frames) > 800
    assert loop.stats.compute_ms.count == loop.stats.blocks
    assert loop.stats.algorithmic_latency_ms <= 50


# --------------------------------------------------------------------------- fan-out, OSC encoding


class _SlowSink:
    def __init__(self):
        self.got = 0
        self.release = threading.Event()

    def send(self, frame, names):
        self.release.wait(5)
        self.got += 1


def test_hub_never_blocks_and_stays_bounded(face):
    from lipmotion.live.loop import rest_frame

    sink = _SlowSink()
    hub = FrameHub([sink], max_queue=8)
    f = rest_frame(face)
    t0 = time.perf_counter()
    for _ in range(1000):
        hub.publish(f, ())
    assert time.perf_counter() - t0 < 0.5  # publishing does not wait for the sink
    assert len(hub._q) <= 8 and hub.dropped >= 1000 - 9
    sink.release.set()
    hub.close()
    assert sink.got <= 9


def test_vmc_encoder_matches_python_osc():
    from pythonosc.osc_bundle import OscBundle

    from lipmotion.export.arkit import ARKIT_NAMES

    w = np.linspace(0, 1, len(ARKIT_NAMES))
    enc = VmcEncoder(ARKIT_NAMES)
    data = enc.encode(w)
    assert data == vmc_bundle(ARKIT_NAMES, w)
    msgs = list(OscBundle(data))
    assert [m.address for m in msgs] == ["/VMC/Ext/Blend/Val"] * 52 + ["/VMC/Ext/Blend/Apply"]
    assert [m.params[0] for m in msgs[:-1]] == list(ARKIT_NAMES)
    assert np.allclose([m.params[1] for m in msgs[:-1]], w, atol=1e-7)
    assert enc.encode(w[::-1]) == vmc_bundle(ARKIT_NAMES, w[::-1])


def test_parse_host_port():
    assert parse_host_port("9000") == ("127.0.0.1", 9000)
    assert parse_host_port(":9000") == ("127.0.0.1", 9000)
    assert parse_host_port("192.168.1.5:39539") == ("192.168.1.5", 39539)
    assert parse_host_port("[::1]:80") == ("::1", 80)
    assert parse_host_port("0", allow_any=True) == ("127.0.0.1", 0)
    for bad in ("", "host:", "host:x", "70000", "0"):
        with pytest.raises(LipmotionError):
            parse_host_port(bad)


def test_running_stats_bounded():
    s = RunningStats(window=10)
    for v in range(100):
        s.add(float(v))
    s.add(float("nan"))
    assert s.count == 100 and s.max == 99 and s.mean == pytest.approx(49.5)
    assert s.percentile(0) == 90


def test_a_file_known_ahead_gives_the_offline_frames_breath_and_all(face, speech):
    """Offline, the pipeline with the file's first and last speech frames (as ``lipmotion play``
    gives them) shows what the offline mapping of the whole file shows: at rest through a
    breath before the first word and through a voiced murmur after the last."""
    from scipy.signal import butter, sosfilt

    from lipmotion.audio import Audio
    from lipmotion.mapping import first_speech_frame, last_speech_frame

    lead, b0, b1 = (int(s * ANALYSIS_RATE) for s in (0.6, 0.1, 0.4))
    breath = sosfilt(butter(2, [400, 3000], "bandpass", fs=ANALYSIS_RATE, output="sos"),
                     np.random.default_rng(2).standard_normal(b1 - b0))
    level = np.sqrt(np.mean(speech ** 2))
    tail = int(0.6 * ANALYSIS_RATE)
    x = np.concatenate([np.zeros(lead), speech, np.zeros(tail)])
    x[b0:b1] += (
        breath * np.hanning(breath.size) / np.sqrt(np.mean(breath ** 2)) * level * 10 ** (-30 / 20))
    # 0.3 s of a soft voiced murmur (150 Hz and its harmonics) 26 dB below the speech, 0.15 s
    # after the last word
    t = np.arange(int(0.3 * ANALYSIS_RATE)) / ANALYSIS_RATE
    hum = sum(np.sin(2 * np.pi * 150 * k * t) / k for k in range(1, 12)) * np.hanning(t.size)
    m0 = lead + speech.size + int(0.15 * ANALYSIS_RATE)
    x[m0: m0 + t.size] += hum / np.sqrt(np.mean(hum ** 2)) * level * 10 ** (-26 / 20)
    f = analyze(Audio(x.astype(np.float32), ANALYSIS_RATE))
    ref = map_features(f, mode="offline")
    during = (ref.times > 0.1) & (ref.times < 0.4)
    assert np.all(ref.jaw_angle[during] == 0.0)
    murmur = (ref.times > m0 / ANALYSIS_RATE) & (ref.times < m0 / ANALYSIS_RATE + 0.3)
    assert np.all(ref.jaw_angle[murmur] == 0.0) and np.all(ref.contractions[murmur] == 0.0)
    start, end = first_speech_frame(f), last_speech_frame(f)
    assert start >= 0.4 * f.frame_rate  # after the breath (the sample has its own lead-in too)
    assert end <= m0 / ANALYSIS_RATE * f.frame_rate
    frames = []
    p = LivePipeline(face, mode="offline", speech_start_frame=start, speech_end_frame=end)
    for i in range(0, x.size, 441):
        frames += p.push(x[i:i + 441])
    frames += p.flush()
    assert np.allclose(np.array([fr.contractions for fr in frames]), ref.contractions, atol=1e-9)
    assert np.allclose([fr.jaw_angle for fr in frames], ref.jaw_angle, atol=1e-9)
    # as live input (no first speech frame), the voiced-onset rule alone holds the breath at rest
    for mode in ("offline", "causal"):
        live = LivePipeline(face, mode=mode)
        frames = live.push(x) + live.flush()
        assert max(fr.jaw_angle for fr, d in zip(frames, during, strict=True) if d) == 0.0
    # without it, the breath moves the jaw
    from lipmotion.mapping.mapper import SpeechGate

    live = LivePipeline(face, mode="offline", gate=SpeechGate(voiced_onset_modes=()))
    frames = live.push(x) + live.flush()
    assert max(fr.jaw_angle for fr, d in zip(frames, during, strict=True) if d) > 1.0
