"""Live mode through a real (virtual) sound device: a PulseAudio null sink as microphone.

Speech played into the sink ``vsink`` (paplay) is captured from ``vmic`` through
PortAudio's ``pulse`` device, as a microphone would be. If no PulseAudio with
vsink/vmic is running (CI starts one with .ci/start-audio.sh), a private one is
started for this module, as shared/PLATFORM.md describes.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import threading
import time
import warnings

import numpy as np
import pytest
import soundfile as sf

from lipmotion.audio import Audio
from lipmotion.errors import LipmotionWarning
from lipmotion.features import analyze
from lipmotion.mapping.mapper import DEFAULT_GATE

from .conftest import write_speech_clip


def _pactl(env, *args, check=False):
    return subprocess.run(["pactl", *args], env=env, capture_output=True, text=True, timeout=10,
                          check=check)


def _has_virtual_mic(env) -> bool:
    if _pactl(env, "info").returncode != 0:
        return False
    sinks = _pactl(env, "list", "short", "sinks").stdout
    sources = _pactl(env, "list", "short", "sources").stdout
    return "vsink" in sinks and "vmic" in sources


@pytest.fixture(scope="module")
def virtual_mic(tmp_path_factory):
    """A running PulseAudio with the null sink vsink and its recording source vmic."""
    missing = [t for t in ("pulseaudio", "pactl", "paplay", "pacat") if shutil.which(t) is None]
    if missing:
        pytest.skip(f"PulseAudio is not installed ({', '.join(missing)} missing; apt-get install "
                    "pulseaudio pulseaudio-utils libasound2-plugins libportaudio2)")
    import sounddevice as sd

    saved = {k: os.environ.get(k) for k in ("XDG_RUNTIME_DIR", "PULSE_SINK", "PULSE_SOURCE")}
    env = dict(os.environ)
    started = None
    keeper = None
    if not _has_virtual_mic(env):
        runtime = tmp_path_factory.mktemp("pulse")
        runtime.chmod(0o700)
        env["XDG_RUNTIME_DIR"] = str(runtime)
        subprocess.run(
            ["pulseaudio", "-D", "-n", "--exit-idle-time=-1", "--disallow-exit",
             "--load=module-native-protocol-unix",
             "--load=module-null-sink sink_name=vsink rate=48000 channels=1",
             "--load=module-remap-source master=vsink.monitor source_name=vmic"],
            env=env, capture_output=True, timeout=30)
        deadline = time.time() + 10
        while not _has_virtual_mic(env) and time.time() < deadline:
            time.sleep(0.1)
        assert _has_virtual_mic(env), "PulseAudio did not start with the null sink"
        started = env
        # an idle null sink runs at 2 s latency and stalls new streams; a silent
        # low-latency stream keeps it responsive (as .ci/start-audio.sh does)
        keeper = subprocess.Popen(
            ["pacat", "--playback", "--device=vsink", "--latency-msec=20", "--rate=48000",
             "--channels=1", "--format=s16le", "/dev/zero"], env=env,
            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        time.sleep(0.5)
    _pactl(env, "set-default-sink", "vsink")
    _pactl(env, "set-default-source", "vmic")
    os.environ["XDG_RUNTIME_DIR"] = env["XDG_RUNTIME_DIR"]
    os.environ["PULSE_SINK"] = "vsink"
    os.environ["PULSE_SOURCE"] = "vmic"
    sd._terminate()  # re-scan the devices now that the server is there
    sd._initialize()
    yield dict(os.environ)
    if keeper is not None:
        keeper.terminate()
        keeper.wait(5)
    if started is not None:  # --disallow-exit: ask the daemon through its PID file
        subprocess.run(["pulseaudio", "-k"], env=started, capture_output=True, timeout=10)
    for k, v in saved.items():
        if v is None:
            os.environ.pop(k, None)
        else:
            os.environ[k] = v
    sd._terminate()
    sd._initialize()


@pytest.fixture(scope="module")
def speech_clip(tmp_path_factory):
    """0.6 s silence, 1.8 s of the bundled speech, 1.0 s silence (22,050 Hz WAV)."""
    return write_speech_clip(tmp_path_factory.mktemp("speech") / "clip.wav", 0.6, 0.4, 2.2, 1.0)


def _paplay(path, env):
    subprocess.run(["paplay", "--device=vsink", str(path)], env=env, check=True, timeout=30)


def test_microphone_speech_opens_the_mouth_and_silence_rests_it(virtual_mic, face, speech_clip):
    from lipmotion.live.loop import LiveLoop
    from lipmotion.live.sources import MicrophoneSource

    blocks = []
    frames = []
    src = MicrophoneSource("pulse")
    assert src.rate == 11025  # PulseAudio resamples; no resampler in our path
    loop = LiveLoop(src, face, on_block=blocks.append, on_frame=frames.append)
    loop.start()
    try:
        time.sleep(0.4)
        _paplay(speech_clip, virtual_mic)
        time.sleep(0.4)
    finally:
        loop.stop()
    assert src.stats.dropped_blocks == 0
    # where speech is in what was captured (stream time)
    t_blocks = np.concatenate([b.start + np.arange(b.samples.size) for b in blocks]) / src.rate
    x = np.concatenate([b.samples for b in blocks])
    loud = np.abs(x) > 1e-3
    assert loud.any(), "nothing was captured from the virtual microphone"
    t_on, t_off = t_blocks[loud][0], t_blocks[loud][-1]
    assert 1.5 < t_off - t_on < 2.0
    times = np.array([f.time for f in frames])
    gap = np.array([f.lip_gap_norm for f in frames])
    controls = np.array([np.append(f.contractions, f.jaw_angle) for f in frames])
    rest_gap = gap[0]
    before = times < t_on - 0.02
    after = times > t_off + 0.25
    during = (times >= t_on) & (times <= t_off)
    assert before.sum() > 20 and after.sum() > 20
    # silence: the face at rest, exactly
    assert np.all(controls[before] == 0) and np.allclose(gap[before], rest_gap)
    assert np.allclose(gap[after], rest_gap, atol=1e-6)
    # speech: the mouth opens, and starts opening with the first voiced sound (the clip opens
    # on 60 ms of an unvoiced consonant, at rest live: lipmotion.mapping.mapper.SpeechGate)
    assert gap[during].max() > rest_gap + 0.1
    first_open = times[gap > rest_gap + 0.01][0]
    f = analyze(Audio(x, src.rate))
    t_voiced = t_blocks[0] + f.times[(f.voicing >= DEFAULT_GATE.voiced_onset) & (f.energy_db > -50)][0]
    assert t_on < t_voiced < t_on + 0.1
    assert t_voiced - 0.03 <= first_open <= t_voiced + 0.05
    # within the latency bound: algorithmic <= 50 ms; measured capture -> frame, median
    assert loop.stats.algorithmic_latency_ms <= 50
    lat = np.array([f.latency for f in frames]) * 1e3
    assert np.median(lat) <= 50, f"median measured latency {np.median(lat):.1f} ms"


def test_playback_follows_the_device_clock(virtual_mic, face, tmp_path):
    """play: frames reach the sinks when their sound is heard (recorded back from vmic)."""
    from lipmotion.live.playback import FilePlayer
    from lipmotion.live.sources import MicrophoneSource

    rate = 22050
    onsets = np.arange(0.5, 3.0, 0.5)
    x = np.zeros(int(3.3 * rate), np.float32)
    n = int(0.04 * rate)
    for o in onsets:
        i = int(o * rate)
        x[i:i + n] = 0.5 * np.sin(2 * np.pi * 700 * np.arange(n) / rate)
    path = tmp_path / "bursts.wav"
    sf.write(path, x, rate)

    class Recorder:  # a sink: when each frame left, against its time in the file
        def __init__(self):
            self.sent = []

        def send(self, frame, names):
            self.sent.append((time.perf_counter(), frame.time))

    sink = Recorder()
    rec = []
    mic = MicrophoneSource("pulse", block_seconds=0.004)
    mic.start()
    stop = threading.Event()

    def drain():
        while not stop.is_set():
            b = mic.read(0.1)
            if b is not None:
                rec.append(b)

    th = threading.Thread(target=drain)
    th.start()
    try:
        player = FilePlayer(path, face, device="pulse", sinks=[sink])
        player.start()
        assert player.wait(15)
        player.stop()
    finally:
        stop.set()
        th.join(5)
        mic.stop()
    assert player.stats.underflows <= 2
    # heard: capture time of each burst's onset, from the recording
    cap = np.concatenate([b.capture_time + np.arange(b.samples.size) / mic.rate for b in rec])
    y = np.concatenate([b.samples for b in rec])
    loud = np.flatnonzero(np.abs(y) > 0.05)
    heard = [cap[loud[0]]]
    for i in loud[1:]:
        if cap[i] - heard[-1] > 0.25:
            heard.append(cap[i])
    assert len(heard) == onsets.size
    heard = np.array(heard)
    # what the device clock predicted, and when the frame of that sound went out
    predicted = np.array([player.clock.time_of(o * player.rate) for o in onsets])
    sent = np.array(sink.sent)
    sent_at = np.array([sent[np.searchsorted(sent[:, 1], o), 0] for o in onsets])
    clock_err = (heard - predicted) * 1e3
    sync_err = (sent_at - heard) * 1e3
    assert np.median(np.abs(clock_err)) <= 20, clock_err
    assert np.median(np.abs(sync_err)) <= 20, sync_err


def test_cli_live_and_play_without_window(virtual_mic, speech_clip, capsys):
    from lipmotion.cli import main

    assert main(["live", "--no-window", "--quiet", "--device", "pulse", "--duration", "1"]) == 0
    out = capsys.readouterr().out
    assert "live from pulse at 11025 Hz" in out and "overflows" in out
    assert main(["play", str(speech_clip), "--no-window", "--quiet", "--device", "pulse"]) == 0
    out = capsys.readouterr().out
    assert "in sync with the device clock" in out and "underflows" in out


#: The words of the bundled sample's first 2.3 s (tools/make_sample.py); pocketsphinx aligns
#: about half of this synthetic voice, the audio-only mapping takes the rest (with a warning).
WORDS = "Hello, I am lipmotion."


@pytest.fixture(scope="module")
def words_clip(tmp_path_factory):
    return write_speech_clip(tmp_path_factory.mktemp("words") / "hello.wav", 0.3, 0.0, 2.3, 0.5)


def test_play_with_a_transcript_plays_the_words_track(virtual_mic, face, words_clip, capsys):
    """play --text: the track made from the words is what the sinks get, in sync."""
    from lipmotion.cli import main
    from lipmotion.live.app import run_play
    from lipmotion.live.loop import frames_from_track
    from lipmotion.pipeline import speech_to_track_aligned

    class Sink:
        def __init__(self):
            self.frames = []

        def send(self, frame, names):
            self.frames.append(frame)

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", LipmotionWarning)
        track, al = speech_to_track_aligned(words_clip, transcript=WORDS)
    assert al is not None and al.method
    sink = Sink()
    import lipmotion.live.app as app

    real = app.make_sinks
    app.make_sinks = lambda *a, **k: [sink]
    try:
        summary = run_play(words_clip, face, window=False, device="pulse", track=track)
    finally:
        app.make_sinks = real
    assert summary.frames > 0
    expected = {round(f.time, 4): f.jaw_angle for f in frames_from_track(face, track)[1]}
    sent = [(round(f.time, 4), f.jaw_angle) for f in sink.frames]
    assert len(sent) > 0.8 * track.n_frames
    assert all(expected[t] == jaw for t, jaw in sent)  # the given track's frames, not a remap
    assert main(["play", str(words_clip), "--no-window", "--quiet", "--device", "pulse",
                 "--text", WORDS]) == 0
    got = capsys.readouterr()
    assert "in sync with the device clock" in got.out and al.method in got.out
    assert "aligning the transcript" not in got.err  # --quiet
    assert main(["play", str(words_clip), "--no-window", "--device", "pulse", "--text", WORDS]) == 0
    assert "aligning the transcript to 3.1 s of audio before playing" in capsys.readouterr().err
