"""The mapping f(c, l): silence, gain adaptation, vowels, closures, modes, chunking."""

from __future__ import annotations

import dataclasses

import espeak_corpus
import numpy as np
import pytest
from scipy.signal import lfilter

from lipmotion.audio import ANALYSIS_RATE, Audio, resample
from lipmotion.controls import MUSCLE_NAMES, ControlTrack
from lipmotion.errors import LipmotionError
from lipmotion.features import StreamingAnalyzer, analyze, formants
from lipmotion.mapping import (
    Mapper,
    default_model,
    first_speech_frame,
    last_speech_frame,
    map_features,
)
from lipmotion.mapping.articulation import COEFFICIENTS, control_targets
from lipmotion.mapping.dynamics import MuscleDynamics
from lipmotion.mapping.mapper import DEFAULT_VALLEY, ClosureValley, SpeechGate, closure_valleys
from lipmotion.mapping.model import EnvelopeDip, FrameModel, LevelParams, LevelTracker
from lipmotion.pipeline import speech_to_track

ORB = MUSCLE_NAMES.index("orbicularis_oris")
# held-out voices only: the tests never score the mapping on its training voices
VOICES = ("en-us+m7", "en-us+f4", "de+f5", "nl+m6")


def say(text: str, voice: str = "en-us+m7", wpm: int = 150, pad: float = 0.6, gain_db: float = 0.0,
        noise_db: float = -70.0, seed: int = 0):
    """espeak-ng speech at 11,025 Hz with pauses around it, and its phones."""
    samples, rate, phones = espeak_corpus.synthesize_fresh(text, voice, wpm)
    x = resample(samples, rate, ANALYSIS_RATE).astype(np.float64)
    n = int(pad * ANALYSIS_RATE)
    x = np.concatenate([np.zeros(n), x, np.zeros(n)]) * 10 ** (gain_db / 20)
    x += np.random.default_rng(seed).standard_normal(x.size) * 10 ** (noise_db / 20)
    phones = [(s + pad, e + pad, lab) for s, e, lab in phones]
    return Audio(x.astype(np.float32), ANALYSIS_RATE), phones


def track_of(audio: Audio, mode: str = "offline", profile=None, **gate) -> ControlTrack:
    """The track of ``audio``; ``gate``: SpeechGate settings changed from the defaults."""
    return map_features(analyze(audio), profile=profile, mode=mode, gate=SpeechGate(**gate))


@pytest.fixture(scope="module")
def sentence():
    return say("Bob bought a big map of the moon, maybe.", "en-us+f4")


def test_digital_silence_is_rest_exactly():
    audio = Audio(np.zeros(ANALYSIS_RATE), ANALYSIS_RATE)
    for mode in ("offline", "causal"):
        tr = track_of(audio, mode)
        assert tr.n_frames == analyze(audio).n_frames
        assert np.all(tr.contractions == 0.0) and np.all(tr.jaw_angle == 0.0)


@pytest.mark.parametrize("noise_db", [-90.0, -60.0, -40.0])
def test_noise_alone_is_rest_exactly(noise_db):
    x = np.random.default_rng(1).standard_normal(2 * ANALYSIS_RATE) * 10 ** (noise_db / 20)
    tr = track_of(Audio(x.astype(np.float32), ANALYSIS_RATE))
    assert np.all(tr.controls() == 0.0)


def test_pauses_around_speech_are_rest_exactly(sentence):
    audio, phones = sentence
    for mode in ("offline", "causal"):
        tr = track_of(audio, mode)
        first = min(s for s, e, lab in phones if lab != "sil")
        last = max(e for s, e, lab in phones if lab != "sil")
        lead = tr.times < first - 0.1
        tail = tr.times > last + 0.4  # the voice decays ~0.1 s, then the muscles relax
        assert lead.sum() > 10 and tail.sum() > 3
        assert np.all(tr.controls()[lead] == 0.0)
        assert np.all(tr.controls()[tail] == 0.0)
        assert tr.jaw_angle.max() > 4.0  # and the speech does move the jaw


def _with_tap(audio: Audio, at_s: float = 0.35) -> Audio:
    """audio with a faint tap (a 1-ms click at -30 dBFS) in its leading pause."""
    x = audio.samples.copy()
    i = int(at_s * ANALYSIS_RATE)
    x[i: i + 11] += 0.03 * np.hanning(11)
    return Audio(x, ANALYSIS_RATE)


@pytest.mark.parametrize("mode", ["offline", "causal"])
def test_a_tap_in_a_pause_leaves_the_mouth_at_rest(sentence, mode):
    audio, _ = sentence
    tapped = _with_tap(audio)
    times = analyze(tapped).times
    near = (times > 0.25) & (times < 0.5)
    assert np.all(track_of(tapped, mode).controls()[near] == 0.0)
    # the 3-frame rule alone holds it (offline, the leading gate would too, and so would the
    # voiced-onset rule, a tap being unvoiced: off here)
    only_clicks = dict(leading_gate_db=1000.0, voiced_onset_modes=())
    assert np.all(track_of(tapped, mode, **only_clicks).controls()[near] == 0.0)
    # the tap is loud enough to count as sound: without the 3-frame rule it moves the jaw
    assert track_of(tapped, mode, **only_clicks, min_speech_frames=1).jaw_angle[near].max() > 0.2
    # and the voiced-onset rule alone holds it too
    only_onset = dict(leading_gate_db=1000.0, min_speech_frames=1, voiced_onset_modes=(mode,))
    assert np.all(track_of(tapped, mode, **only_onset).controls()[near] == 0.0)


def _with_breath(audio: Audio, db: float = -45.0, start_s: float = 0.1, end_s: float = 0.4) -> Audio:
    """audio with a breath (band-passed noise at ``db`` dBFS rms, Hann envelope) in its leading pause."""
    from scipy.signal import butter, sosfilt

    x = audio.samples.astype(np.float64)
    i0, i1 = int(start_s * ANALYSIS_RATE), int(end_s * ANALYSIS_RATE)
    n = sosfilt(butter(2, [400, 3000], "bandpass", fs=ANALYSIS_RATE, output="sos"),
                np.random.default_rng(1).standard_normal(i1 - i0))
    x[i0:i1] += n * np.hanning(n.size) / np.sqrt(np.mean(n ** 2)) * 10 ** (db / 20)
    return Audio(x.astype(np.float32), ANALYSIS_RATE)


def test_a_breath_before_the_first_word_leaves_the_mouth_at_rest(sentence):
    audio, phones = sentence
    breathed = _with_breath(audio)  # 25-30 dB below the speech
    times = analyze(breathed).times
    during = (times > 0.1) & (times < 0.4)
    first = times >= phones[0][0] + 0.1
    for mode in ("offline", "causal"):
        tr = track_of(breathed, mode)
        assert np.all(tr.controls()[during] == 0.0), mode
        # and the speech itself is untouched: from the first word on, the same track as without it
        np.testing.assert_allclose(tr.controls()[first], track_of(audio, mode).controls()[first],
                                   rtol=0, atol=0.05 * tr.jaw_angle.max())
    # live, the level is not known yet: without the voiced-onset rule the breath reads as speech
    assert track_of(breathed, "causal", voiced_onset_modes=()).jaw_angle[during].max() > 1.0
    # offline, the leading gate alone holds it too (it knows the recording's level)
    assert np.all(track_of(breathed, "offline", voiced_onset_modes=()).controls()[during] == 0.0)


@pytest.mark.parametrize("mode", ["offline", "causal"])
def test_a_breath_between_sentences_leaves_the_mouth_at_rest(sentence, mode):
    audio, _ = sentence
    # two sentences, 1.2 s of silence between them, a breath in its middle
    twice = Audio(np.concatenate([audio.samples, audio.samples]), ANALYSIS_RATE)
    mid = audio.duration
    breathed = _with_breath(twice, start_s=mid - 0.15, end_s=mid + 0.15)
    tr = track_of(breathed, mode)
    during = (tr.times > mid - 0.15) & (tr.times < mid + 0.15)
    assert np.all(tr.controls()[during] == 0.0)
    # the level is known by then, but the breath is still loud enough to read as speech
    assert track_of(breathed, mode, voiced_onset_modes=(),
                    decay_gate_db=0.0).jaw_angle[during].max() > 0.5
    # and the decay gate alone holds it: after a second of silence it lies far below the speech
    assert np.all(track_of(breathed, mode, voiced_onset_modes=()).controls()[during] == 0.0)


@pytest.mark.parametrize("mode", ["offline", "causal"])
def test_a_breath_right_after_the_last_word_leaves_the_mouth_at_rest(sentence, mode):
    """A breath that starts before the last word's vowel has ended (no pause between them) is a
    pause for the breath rule (SpeechGate.breath_frames): the mouth is at rest through it, and
    the words before it move as without it."""
    audio, phones = sentence
    end = phones[-1][1] if phones[-1][2] != "sil" else phones[-1][0]
    breathed = _with_breath(audio, db=-40.0, start_s=end - 0.05, end_s=end + 0.5)
    tr = track_of(breathed, mode)
    tail = (tr.times > end + 0.2) & (tr.times < end + 0.45)
    assert tr.jaw_angle[tail].max() == 0.0 and tr.controls()[tail].max() <= 0.02
    words = tr.times < end - 0.1
    np.testing.assert_allclose(tr.controls()[words], track_of(audio, mode).controls()[words],
                               rtol=0, atol=0.02 * tr.jaw_angle.max())
    # without the rule, the decay gate (and, offline, the trailing gate: the breath lies 40 dB
    # below the speech) the breath, voiced speech's continuation, keeps the jaw open
    ungated = track_of(breathed, mode, breath_frames=0, trailing_gate_db=1000.0,
                       decay_gate_db=0.0)
    assert ungated.jaw_angle[tail].max() > 1.0
    # the decay gate alone rests it, live too, 150 ms into it
    assert track_of(breathed, mode, breath_frames=0,
                    trailing_gate_db=1000.0).jaw_angle[tail].max() == 0.0
    if mode == "offline":  # and so does the trailing gate alone
        assert track_of(breathed, mode, breath_frames=0,
                        decay_gate_db=0.0).jaw_angle[tail].max() == 0.0


def test_live_the_room_after_speech_rests_and_speech_after_a_shout_moves():
    """The decay gate (SpeechGate.decay_gate_db): live, a murmur 20-30 dB below the words that
    ends them rests the mouth after 150 ms, where without the gate it moves it; and speech
    20 dB quieter than a shout just before it moves the mouth again within a second."""
    audio, phones = say("Bob bought a big map of the moon, maybe.", "en-us+m3", pad=0.2)
    x = audio.samples.astype(np.float64)
    end = phones[-1][1] if phones[-1][2] != "sil" else phones[-1][0]
    murmur = _with_breath(Audio(np.concatenate([x, np.zeros(ANALYSIS_RATE)]).astype(np.float32),
                                ANALYSIS_RATE), db=-38.0, start_s=end - 0.05, end_s=end + 1.0)
    tr = track_of(murmur, "causal", breath_frames=0)
    tail = (tr.times > end + 0.25) & (tr.times < end + 0.9)
    assert tr.jaw_angle[tail].max() == 0.0
    assert track_of(murmur, "causal", breath_frames=0,
                    decay_gate_db=0.0).jaw_angle[tail].max() > 0.5
    # a shout (the sentence 20 dB louder), then the sentence as it is, twice: from 3 s after the
    # shout (the gate's window) on, the quieter speech moves the mouth as it does alone
    shout = Audio(np.concatenate([np.clip(x * 10.0, -1, 1), x, x]).astype(np.float32),
                  ANALYSIS_RATE)
    both = track_of(shout, "causal")
    alone = track_of(Audio(np.concatenate([x, x]).astype(np.float32), ANALYSIS_RATE), "causal")
    later = both.times > audio.duration + 3.1
    assert both.jaw_angle[later].max() > 0.5 * alone.jaw_angle[alone.times > 3.1].max()
    assert track_of(shout, "causal", decay_gate_db=0.0).jaw_angle[later].max() > 0


@pytest.mark.parametrize("voice", ["en-us+f3", "en-us+linda", "en-us+aunty"])
def test_a_womans_first_syllable_still_opens_the_mouth(voice):
    """Voiced, however little it resonates (these voices' vowels: 6-11 dB of LPC prediction gain)."""
    audio, phones = say("Anna ate an apple in the evening.", voice, pad=0.4)
    f = analyze(audio)
    for mode in ("offline", "causal"):
        with_rule = map_features(f, mode=mode).jaw_angle
        without = map_features(f, mode=mode, gate=SpeechGate(voiced_onset_modes=())).jaw_angle
        assert without.max() > 3.0
        assert np.sum(np.abs(with_rule - without) > 0.2) <= 1, mode


def test_features_without_voicing_count_every_frame_as_voiced(sentence):
    breathed = _with_breath(sentence[0])
    f = analyze(breathed)
    bare = dataclasses.replace(f, voicing=None)
    expected = map_features(f, mode="causal", gate=SpeechGate(voiced_onset_modes=())).controls()
    np.testing.assert_array_equal(map_features(bare, mode="causal").controls(), expected)


def test_a_soft_first_word_still_moves_the_mouth_offline():
    soft, soft_phones = say("Well,", "en-us+m7", pad=0.4, gain_db=-15.0)
    loud, _ = say("Bob bought a big map of the moon, maybe.", "en-us+m7", pad=0.4)
    audio = Audio(np.concatenate([soft.samples, loud.samples]), ANALYSIS_RATE)
    f = analyze(audio)
    # at most 30 ms into a first word 15 dB softer than the rest (its weak w)
    assert first_speech_frame(f) <= int((soft_phones[0][0] + 0.03) * f.frame_rate)
    off = map_features(f, mode="offline")
    word = (off.times > soft_phones[0][0]) & (off.times < soft_phones[-1][1])
    assert off.jaw_angle[word].max() > 0.5 * map_features(f, mode="causal").jaw_angle[word].max() > 0


def test_a_soft_first_sentence_before_louder_speech_still_moves_the_mouth_offline():
    """A resonant sound before the loud speech is speech, however quiet, not a breath."""
    soft, soft_phones = say("Mamma made a lemon pie for the boys.", "en-us+f4", pad=0.4, gain_db=-26.0)
    loud, _ = say("Bob bought a big map of the moon, maybe.", "en-us+f4", pad=0.4)
    f = analyze(Audio(np.concatenate([soft.samples, loud.samples]), ANALYSIS_RATE))
    assert first_speech_frame(f) <= int(soft_phones[0][0] * f.frame_rate)
    off = map_features(f, mode="offline")
    sentence = (off.times > soft_phones[0][0]) & (off.times < soft_phones[-1][1])
    assert off.jaw_angle[sentence].max() > 0.5 * map_features(f, mode="causal").jaw_angle[sentence].max() > 0
    # most of it lies more than 20 dB below the rest: by the level alone, its first half
    # second and more would be taken for a breath
    by_level = SpeechGate(leading_gate_resonance_db=1000.0)
    assert first_speech_frame(f, by_level) > int((soft_phones[0][0] + 0.5) * f.frame_rate)


def test_first_speech_frame_of_silence_and_of_speech_without_a_pause():
    assert first_speech_frame(analyze(Audio(np.zeros(ANALYSIS_RATE), ANALYSIS_RATE))) == 0
    audio, _ = say("Bob bought a big map.", "en-us+f4", pad=0.0)
    assert first_speech_frame(analyze(audio)) <= 3
    with pytest.raises(LipmotionError, match="speech_start_frame"):
        Mapper(speech_start_frame=-1)


def test_last_speech_frame_of_silence_and_after_the_last_word():
    silence = analyze(Audio(np.zeros(ANALYSIS_RATE), ANALYSIS_RATE))
    assert last_speech_frame(silence) == silence.n_frames
    audio, phones = say("Bob bought a big map.", "en-us+f4", pad=0.6)
    f = analyze(audio)
    word_end = max(e for s, e, lab in phones if lab not in ("_", "sil", "")) * f.frame_rate
    end = last_speech_frame(f)
    # the 5-frame margin after the last loud frame (the final p's burst may be the last one)
    assert word_end - 15 <= end <= word_end + 10 < f.n_frames
    assert last_speech_frame(f, SpeechGate(trailing_gate_margin_frames=0)) == end - 5
    off = map_features(f, mode="offline")
    # from there the jaw only closes (its 20-ms release), and rests within 100 ms
    assert np.all(np.diff(off.jaw_angle[end:]) <= 0.0) and np.all(off.jaw_angle[end + 10:] == 0.0)
    assert off.jaw_angle[: end].max() > 1.0
    with pytest.raises(LipmotionError, match="speech_end_frame"):
        Mapper(speech_end_frame=-1)


def test_loud_and_quiet_recordings_animate_alike(sentence):
    audio, _ = sentence
    loud = track_of(audio)
    quiet = track_of(Audio(audio.samples * 10 ** (-30 / 20), ANALYSIS_RATE))
    a, b = loud.controls(), quiet.controls()
    assert np.corrcoef(a[:, -1], b[:, -1])[0, 1] > 0.95
    assert 0.8 < b[:, -1].max() / a[:, -1].max() < 1.25
    assert np.corrcoef(a[:, ORB], b[:, ORB])[0, 1] > 0.9


def _vowel_means(text: str, voice: str) -> tuple[float, float]:
    audio, phones = say(text, voice, wpm=90)
    tr = track_of(audio)
    m = np.zeros(tr.n_frames, bool)
    for s, e, lab in phones:
        if lab != "sil":
            m |= (tr.times >= s) & (tr.times < e)
    return float(tr.jaw_angle[m].mean()), float(tr.contractions[m, ORB].mean())


@pytest.mark.parametrize("voice", VOICES)
def test_open_vowel_opens_more_than_close_vowel(voice):
    jaw_a, _ = _vowel_means("ah, ah, ah", voice)
    jaw_i, _ = _vowel_means("ee, ee, ee", voice)
    assert jaw_a > 1.3 * jaw_i


@pytest.mark.parametrize("voice", VOICES)
def test_rounded_vowel_rounds_more_than_spread_vowel(voice):
    _, orb_u = _vowel_means("ooh, ooh, ooh", voice)
    _, orb_i = _vowel_means("ee, ee, ee", voice)
    assert orb_u > 1.5 * orb_i + 0.02


@pytest.mark.parametrize("voice", ("en-us+m7", "en-us+f4"))
def test_papa_mama_closes_the_lips(voice):
    audio, phones = say("papa, mama, papa, mama", voice, wpm=140)
    tr = track_of(audio)
    jaw = tr.jaw_angle
    peak = np.percentile(jaw, 95)
    closures = [(s, e) for s, e, lab in phones if lab in ("p", "m")]
    assert len(closures) >= 6
    for s, e in closures:
        m = (tr.times >= s - 0.02) & (tr.times <= e + 0.02)
        assert jaw[m].min() <= 0.3 * peak, f"lips stay open at {s:.2f}-{e:.2f} s"


@pytest.mark.parametrize("tap", [False, True])
@pytest.mark.parametrize("mode", ["offline", "causal"])
def test_chunking_does_not_change_the_result(sentence, mode, tap):
    audio, _ = sentence
    f = analyze(_with_tap(audio) if tap else audio)
    whole = map_features(f, mode=mode)
    rng = np.random.default_rng(3)
    offline = mode == "offline"
    mapper = Mapper(mode=mode, speech_start_frame=first_speech_frame(f) if offline else 0,
                    speech_end_frame=last_speech_frame(f) if offline else None)
    parts, i = [], 0
    while i < f.n_frames:
        n = int(rng.integers(1, 23))
        parts.append(mapper.push(f.slice(i, i + n)))
        i += n
    parts.append(mapper.flush())
    times = np.concatenate([p.times for p in parts])
    controls = np.vstack([p.controls() for p in parts])
    np.testing.assert_array_equal(times, whole.times)
    np.testing.assert_allclose(controls, whole.controls(), rtol=0, atol=1e-12)


def test_streaming_audio_blocks_equal_offline(sentence):
    audio, _ = sentence
    whole = map_features(analyze(audio), mode="causal")
    an, mapper = StreamingAnalyzer(), Mapper(mode="causal")
    parts = []
    for block in np.array_split(audio.samples, 37):
        parts.append(mapper.push(an.push(block)))
    parts.append(mapper.push(an.flush()))
    parts.append(mapper.flush())
    controls = np.vstack([p.controls() for p in parts if p.n_frames])
    np.testing.assert_allclose(controls, whole.controls(), rtol=0, atol=1e-12)


def test_latency_and_lookahead_are_bounded():
    assert Mapper(mode="causal").latency_seconds() <= 0.050
    off = Mapper(mode="offline")
    look = 128 / 11025 + off.lookahead_frames / off.frame_rate
    assert 0.050 <= look <= 0.150


def test_each_mode_maps_with_its_own_shipped_network(sentence):
    causal, offline = default_model("causal"), default_model("offline")
    assert (causal.ahead, offline.ahead) == (2, 6)
    assert Mapper(mode="causal").model is causal and Mapper(mode="offline").model is offline
    # offline: 4 more frames of the network's look-ahead, and the 2 frames of anticipation
    assert Mapper(mode="offline").lookahead_frames == Mapper(mode="causal").lookahead_frames + 6
    # trained on the same frames: one cepstral reference, vowel space and dynamics, so a speaker
    # profile (calibrated against either) means the same to both
    np.testing.assert_array_equal(causal.lpcc_mean, offline.lpcc_mean)
    assert causal.vowel_prototypes.keys() == offline.vowel_prototypes.keys()
    for v in causal.vowel_prototypes:
        np.testing.assert_array_equal(causal.vowel_prototypes[v], offline.vowel_prototypes[v])
    assert causal.dynamics == offline.dynamics and causal.past == offline.past
    # a model given explicitly is used in both modes
    f = analyze(sentence[0])
    mine = map_features(f, mode="offline", model=causal).controls()
    assert not np.allclose(mine, map_features(f, mode="offline").controls())
    assert Mapper(mode="offline", model=causal).model is causal
    with pytest.raises(LipmotionError, match="unknown mapping mode 'live'"):
        default_model("live")


def test_offline_anticipates_causal(sentence):
    audio, _ = sentence
    f = analyze(audio)
    off, cau = map_features(f, mode="offline"), map_features(f, mode="causal")
    onset_off = np.argmax(off.jaw_angle > 1.0)
    onset_cau = np.argmax(cau.jaw_angle > 1.0)
    assert onset_off < onset_cau


def test_offline_leads_each_control_by_its_own_frames(sentence):
    """Offline, control j of frame m is the causal chain's control j of frame m + lead_j."""
    audio, _ = sentence
    f = analyze(audio)
    m = default_model()
    CONTROLS = [*MUSCLE_NAMES, "jaw_angle"]
    lead = {"orbicularis_oris": 3, "risorius": 2}
    dyn = {**m.dynamics, "anticipation_frames": 1, "anticipation_frames_by_muscle": lead}
    model = dataclasses.replace(m, dynamics=dyn)
    # the closure valleys (their look-ahead is each mode's own) and the offline gate after the
    # last word aside: the same chain but for the leads
    gate = SpeechGate(trailing_gate_db=1000.0)
    assert last_speech_frame(f, gate) == f.n_frames
    off = map_features(f, mode="offline", model=model, valley=None, gate=gate).controls()
    cau = map_features(f, mode="causal", model=model, valley=None, gate=gate).controls()
    n = off.shape[0]
    for j, name in enumerate(CONTROLS):
        a = 3 if name == "orbicularis_oris" else 2 if name.startswith("risorius") else 1
        np.testing.assert_allclose(off[: n - 3, j], cau[a: n - 3 + a, j], atol=1e-12, err_msg=name)
    assert Mapper(mode="offline", model=model).lookahead_frames == m.ahead + 3
    assert Mapper(mode="causal", model=model).lookahead_frames == m.ahead
    # chunked, the per-control leads give the same frames
    mapper, parts = Mapper(mode="offline", model=model, valley=None, gate=gate), []
    for i in range(0, f.n_frames, 7):
        parts.append(mapper.push(f.slice(i, i + 7)))
    parts.append(mapper.flush())
    np.testing.assert_allclose(np.vstack([p.controls() for p in parts]), off, rtol=0, atol=1e-12)
    bad = dataclasses.replace(m, dynamics={**m.dynamics, "anticipation_frames_by_muscle": {"jaw": 1}})
    with pytest.raises(LipmotionError, match="unknown control 'jaw'"):
        Mapper(mode="offline", model=bad)


def test_output_ranges(sentence):
    audio, _ = sentence
    tr = track_of(audio)
    assert np.all(tr.contractions >= 0) and np.all(tr.contractions <= 1)
    assert np.all(tr.jaw_angle >= 0) and tr.jaw_angle.max() <= 15.0


def test_speech_to_track_resamples_and_reads_files(tmp_path, sentence):
    audio, _ = sentence
    wav = tmp_path / "s.wav"
    espeak_corpus.write_wav(wav, resample(audio.samples, ANALYSIS_RATE, 22050), 22050)
    tr = speech_to_track(wav, fps=30)
    assert np.allclose(np.diff(tr.times), 1 / 30)
    direct = speech_to_track(Audio(resample(audio.samples, ANALYSIS_RATE, 16000), 16000))
    assert direct.jaw_angle.max() > 4.0


def test_wrong_feature_rate_is_a_clear_error(sentence):
    audio, _ = sentence
    with pytest.raises(LipmotionError, match="100 frames/s"):
        map_features(analyze(audio, frame_rate=50.0))
    with pytest.raises(LipmotionError, match="mode"):
        Mapper(mode="fast")


def test_level_tracker_gate_and_range():
    lt = LevelTracker()
    e = np.concatenate([np.full(50, -70.0), np.full(50, -20.0), np.full(50, -70.0)])
    loud, rel = lt.process(e)
    assert np.all(loud[:50] == 0) and np.all(loud[-40:] == 0)
    assert loud[60:100].min() > 0.9


def test_level_tracker_hysteresis_and_smoothed_floor():
    p = LevelParams(gate_db=8.0, onset_db=3.0, floor_smooth_s=0.05)
    rng = np.random.default_rng(0)
    noise = -60.0 + rng.uniform(-2, 2, 100)          # flickering noise: no speech
    weak = np.full(20, -60.0 + 8.0 + 2.5)              # above the gate, below gate + onset
    e = np.concatenate([noise, weak, np.full(20, -20.0), weak[:8], noise])
    loud, _ = LevelTracker(p).process(e)
    assert np.all(loud[:120] == 0)                     # a weak start does not open the mouth
    assert loud[125:140].min() > 0.9
    assert np.all(loud[140:144] > 0)                   # once speaking, weak frames go on
    assert np.all(loud[-80:] == 0)
    # chunked = whole
    lt = LevelTracker(p)
    parts = [lt.process(e[i:i + 7])[0] for i in range(0, e.size, 7)]
    np.testing.assert_array_equal(np.concatenate(parts), loud)


def _syllables(seconds: float, loud_db: float, dip_db: float, rng) -> np.ndarray:
    """Energy of continuous speech: 4 syllables/s at loud_db, dips to dip_db, no pause."""
    t = np.arange(int(seconds * 100)) / 100
    return np.where(np.sin(2 * np.pi * 4 * t) > -0.3, loud_db, dip_db) + rng.normal(0, 1.5, t.size)


def _shipped_level() -> LevelParams:
    return LevelParams(**default_model().dynamics["level"])


def test_level_tracker_learns_the_speech_level_after_a_noisy_start():
    # a file that opens with a handling noise: the floor the first frame gives is 30 dB too
    # high, and the speech level must not be guessed from it (the mouth would stay half-shut)
    rng = np.random.default_rng(1)
    e = np.concatenate([np.full(10, -30.0), -60.0 + rng.normal(0, 1, 90),
                        _syllables(2.0, -32.0, -50.0, rng)])
    loud, _ = LevelTracker(_shipped_level()).process(e)
    assert np.all(loud[:100] == 0)
    assert np.percentile(loud[100:200], 90) > 0.9


def test_level_tracker_keeps_long_unbroken_speech_open():
    # 6 s of speech with no pause whose dips stay 12 dB above the noise floor: the floor must
    # not creep up into the speech and shut the mouth on its quieter syllables
    rng = np.random.default_rng(2)
    e = np.concatenate([-62.0 + rng.normal(0, 1, 100), _syllables(6.0, -30.0, -50.0, rng),
                        -62.0 + rng.normal(0, 1, 100)])
    loud, _ = LevelTracker(_shipped_level()).process(e)
    syllable = e > -40
    first, last = syllable[100:300], syllable[500:700]
    assert np.median(loud[500:700][last]) > 0.8 * np.median(loud[100:300][first])
    assert np.all(loud[-50:] == 0)


def test_level_tracker_follows_a_lasting_rise_of_the_noise():
    # a fan switches on 25 dB above the old floor: within the 3 s window it is noise, not speech
    rng = np.random.default_rng(3)
    p = _shipped_level()
    e = np.concatenate([-60.0 + rng.normal(0, 1, 200), _syllables(3.0, -20.0, -50.0, rng),
                        -35.0 + rng.normal(0, 1, 1000)])
    lt = LevelTracker(p)
    loud, _ = lt.process(e)
    assert np.all(loud[500 + int(100 * (p.floor_window_s + 0.5)):] == 0)
    lt = LevelTracker(p)                               # chunked = whole, window state included
    parts = [lt.process(e[i:i + 13])[0] for i in range(0, e.size, 13)]
    np.testing.assert_array_equal(np.concatenate(parts), loud)


def test_envelope_dip_depth_and_chunking():
    x = np.concatenate([np.zeros(30), np.full(20, 0.9), np.full(6, 0.3), np.full(20, 0.9),
                        np.zeros(40)])
    dip = EnvelopeDip(100.0, 0.15).process(x)
    assert np.all(dip[:30] == 0) and np.allclose(dip[50:56], 0.6)
    assert np.all(dip[-20:] == 0)                      # a long pause is no dip
    ed = EnvelopeDip(100.0, 0.15)
    chunks = np.concatenate([ed.process(x[i:i + 4]) for i in range(0, x.size, 4)])
    np.testing.assert_array_equal(chunks, dip)


def test_dynamics_rest_and_smoothness():
    dyn = MuscleDynamics(frame_rate=100.0)
    x = np.zeros((100, 12))
    x[10:30] = 1.0
    y = dyn.process(x)
    assert np.all(y[:10] == 0) and np.all(y[-5:] == 0)  # back to rest exactly
    assert 0 < y[10, 0] < 1 and np.all(y[29] > 0.9)  # follows within a syllable
    assert np.all(np.diff(y[10:30], axis=0) >= 0) and np.all(np.diff(y[30:], axis=0) <= 0)


def test_articulation_rest_and_closure():
    z = control_targets(np.zeros((3, 4)))
    assert np.all(z == 0)
    art = np.array([[1.0, 0, 0, 0], [1.0, 0, 0, 1.0]])
    c = control_targets(art)
    assert c[0, -1] > 5 and c[1, -1] == 0.0  # a closure shuts the jaw
    # ... and leaves every muscle at rest: no press that would purse the lips (p/b/m are no pout)
    assert np.all(c[1, :-1] == 0.0)
    rounded = control_targets(np.array([[0.3, 1.0, 0.0, 1.0]]))
    # a rounded closure (m before u) stays round: the full rounding contraction
    assert rounded[0, ORB] == COEFFICIENTS["orbicularis_round"] > 0.5 and rounded[0, -1] == 0.0


def test_articulation_labiodental_bares_the_upper_teeth_on_a_nearly_shut_mouth():
    """f/v: the upper lip rises off a lower lip that does not drop, the jaw nearly shut; a p/b/m
    in the same frame wins (lips meet), and four columns read as no labiodental at all."""
    lev = MUSCLE_NAMES.index("levator_labii_superioris_left")
    dep = MUSCLE_NAMES.index("depressor_labii_inferioris_left")
    vowel, fv, both = control_targets(np.array([[0.6, 0, 0, 0, 0.0], [0.6, 0, 0, 0, 1.0],
                                                [0.6, 0, 0, 1.0, 1.0]]))
    assert fv[lev] >= 0.3 and fv[dep] == 0.0 and fv[-1] < 0.5 * vowel[-1]
    assert np.all(both == 0.0)
    art4 = np.array([[0.6, 0.2, 0.3, 0.05]])
    assert np.array_equal(control_targets(art4), control_targets(np.hstack([art4, [[0.0]]])))


def test_a_four_output_model_maps_with_no_labiodental(sentence):
    """A model file trained before the labiodental output still loads, maps and saves as it was."""
    m = default_model("offline")
    d = m.to_dict()
    d["w2"] = np.asarray(d["w2"])[:, :4].tolist()
    d["b2"] = d["b2"][:4]
    old = FrameModel.from_dict(d, source="old.json")
    assert old.to_dict()["targets"] == ["open", "round", "spread", "closure"]
    x = np.zeros((3, old.w1.shape[0]))
    y = old.forward(x)
    assert y.shape == (3, 5) and np.all(y[:, 4] == 0.0)
    track = map_features(analyze(sentence[0]), mode="offline", model=old)
    assert np.all(np.isfinite(track.jaw_angle)) and track.jaw_angle.max() > 2.0
    d["w2"] = np.asarray(d["w2"])[:, :3].tolist()
    with pytest.raises(LipmotionError, match="wrong shape"):
        FrameModel.from_dict(d, source="bad.json")


@pytest.mark.parametrize("mode", ["causal", "offline"])
def test_shipped_model_provenance(mode):
    m = default_model(mode)
    assert m.frame_rate == 100.0 and m.order == 12
    assert (m.meta["mode"], m.meta["ahead"]) == (mode, m.ahead)
    voices = set(m.meta["voices"])
    assert not voices & set(espeak_corpus.TEST_VARIANTS)
    assert "nl" not in m.meta["languages"]
    # no MBROLA voice of the dev set's (Italian) or the test set's unseen (Dutch) language
    assert not {v for v in voices if v.startswith(("mbrola:it", "mbrola:nl"))}
    assert set(m.vowel_prototypes) == {"a", "e", "i", "o", "u"}


def _vowel(f0: float, formant_hz: tuple, rate: int = ANALYSIS_RATE, seconds: float = 0.5):
    """A steady synthetic vowel: a pulse train through a -12 dB/octave glottal slope,
    three formant resonators (bandwidths 80, 100, 150 Hz) and lip radiation."""
    x = np.zeros(int(seconds * rate))
    x[:: int(rate / f0)] = 1.0
    x = lfilter([1.0], [1.0, -0.97], lfilter([1.0], [1.0, -0.97], x))
    for f, bw in zip(formant_hz, (80.0, 100.0, 150.0), strict=True):
        r = np.exp(-np.pi * bw / rate)
        x = lfilter([1.0], [1.0, -2 * r * np.cos(2 * np.pi * f / rate), r * r], x)
    x = lfilter([1.0, -1.0], [1.0], x)
    return Audio((0.3 * x / np.max(np.abs(x))).astype(np.float32), rate)


@pytest.mark.parametrize("f0, formant_hz", [(200, (300, 2300, 3000)), (260, (650, 1700, 2500)),
                                            (110, (800, 1300, 2600)), (200, (350, 800, 2400))])
def test_pre_emphasised_formants_are_the_vowels_formants(f0, formant_hz):
    f = analyze(_vowel(f0, formant_hz))
    est = 1000 * 2 ** np.median(formants(f.lpc, f.rate, pre_emphasis_hz=50.0)[10:-10], axis=0)
    assert np.all(np.abs(est / np.array(formant_hz) - 1) < 0.1), est


def test_without_pre_emphasis_the_glottal_slope_takes_a_formant_at_high_pitch():
    f = analyze(_vowel(200, (300, 2300, 3000)))  # [i] of a high voice
    plain = 1000 * 2 ** np.median(formants(f.lpc, f.rate)[10:-10], axis=0)
    assert plain[1] < 1000  # F2 reads far below 2300 Hz: a pole pair went to the slope


def test_closure_valleys_are_frames_below_both_sides():
    level = np.array([-60, -20, -20, -38, -40, -22, -20, -60, -60.0])
    # frame 3 and 4: 18 and 20 dB below the loudest frame of the 2 before and of the 2 after
    pad = np.full(2, -np.inf)
    got = closure_valleys(np.concatenate([pad, level, pad]), 2, 2, 15.0)
    np.testing.assert_array_equal(got, [False, False, False, True, True, False, False, False,
                                        False])
    # a fall with nothing louder after it (the end of a phrase) is no valley
    fall = np.array([-20, -20, -40, -40, -40.0])
    assert not closure_valleys(np.concatenate([pad, fall, pad]), 2, 2, 15.0).any()
    assert closure_valleys(np.zeros(3), 2, 2, 15.0).size == 0


@pytest.mark.parametrize("bad, needle", [
    (dict(depth_db=0.0), "depth_db"), (dict(depth_db=float("nan")), "depth_db"),
    (dict(depth_db="15"), "depth_db"), (dict(before_frames=0), "before_frames"),
    (dict(before_frames=2.5), "before_frames"), (dict(modes=("live",)), "modes"),
    (dict(modes="offline"), "modes")])
def test_a_closure_valley_says_which_setting_is_wrong(bad, needle):
    with pytest.raises(LipmotionError, match=needle):
        ClosureValley(**bad)
    with pytest.raises(TypeError, match="ClosureValley or None"):
        Mapper(valley="deep")


def _with_gains(audio: Audio, spans: list[tuple[float, float, float]], pad_s: float = 0.3) -> Audio:
    """``audio`` with each (start_s, end_s, gain_db) span scaled, ``pad_s`` of silence around."""
    x = audio.samples.astype(np.float64)
    t = np.arange(x.size) / audio.rate
    for start, end, gain_db in spans:
        x[(t >= start) & (t < end)] *= 10 ** (gain_db / 20)
    pad = np.zeros(int(pad_s * audio.rate))
    return Audio(np.concatenate([pad, x, pad]).astype(np.float32), audio.rate)


@pytest.mark.parametrize("mode", ["offline", "causal"])
def test_an_energy_valley_closes_the_lips(mode):
    """A natural p or m between vowels: 70 ms 20 dB below them, not silent. The lips close
    there (ClosureValley; live in the 20 ms before the release its look-ahead sees); without
    the rule the jaw stays half open."""
    vowel = _vowel(130, (750, 1250, 2500), seconds=1.2)
    f = analyze(_with_gains(vowel, [(0.5, 0.57, -20.0)]))
    dip = (f.times >= 0.78) & (f.times < 0.89)  # +- 20 ms, as benchmarks/accuracy.py scores it
    steady = (f.times >= 0.5) & (f.times < 0.7)
    track = map_features(f, mode=mode)
    open_jaw = track.jaw_angle[steady].mean()
    assert open_jaw > 5.0
    assert track.jaw_angle[dip].min() < (0.1 if mode == "offline" else 0.3) * open_jaw
    without = map_features(f, mode=mode, valley=None)
    assert without.jaw_angle[dip].min() > max(0.45 * open_jaw, 2 * track.jaw_angle[dip].min())
    np.testing.assert_array_equal(without.jaw_angle[steady], track.jaw_angle[steady])
    # a shallower dip (10 dB) or a fall into quieter speech is no closure
    for spans in ([(0.5, 0.57, -10.0)], [(0.6, 1.2, -20.0)]):
        g = analyze(_with_gains(vowel, spans))
        np.testing.assert_array_equal(map_features(g, mode=mode).jaw_angle,
                                      map_features(g, mode=mode, valley=None).jaw_angle)
    assert ClosureValley(modes=("offline",)) != DEFAULT_VALLEY
    if mode == "causal":  # a valley rule for one mode leaves the other as it was
        np.testing.assert_array_equal(
            map_features(f, mode=mode, valley=ClosureValley(modes=("offline",))).jaw_angle,
            without.jaw_angle)


def test_frame_model_format_keeps_the_formant_pre_emphasis():
    m = default_model()
    assert m.formant_pre_emphasis_hz == 50.0  # the shipped model reads pre-emphasised formants
    d = m.to_dict()
    assert FrameModel.from_dict(d).formant_pre_emphasis_hz == 50.0
    del d["formant_pre_emphasis_hz"]  # a model file from before the field: no pre-emphasis
    assert FrameModel.from_dict(d).formant_pre_emphasis_hz == 0.0
    d["formant_pre_emphasis_hz"] = -3
    with pytest.raises(LipmotionError, match="formant_pre_emphasis_hz"):
        FrameModel.from_dict(d, source="bad.json")


def test_the_mapping_takes_built_models_and_profiles_not_paths(tmp_path):
    """Paths are read once at the front door (pipeline, CLI); the stages below take objects."""
    f = analyze(Audio(np.zeros(11025, np.float32), ANALYSIS_RATE))
    with pytest.raises(TypeError, match="load_model"):
        map_features(f, model=str(tmp_path / "model.json"))
    with pytest.raises(TypeError, match="load_profile"):
        Mapper(profile=str(tmp_path / "me.json"))


@pytest.mark.parametrize("field,value", [("decay_gate_frames", 0), ("decay_gate_window_frames", 2.5),
                                         ("decay_gate_db", -1.0), ("decay_gate_db", True)])
def test_a_decay_gate_out_of_range_is_one_line(field, value):
    with pytest.raises(LipmotionError, match=f"SpeechGate {field} must be"):
        SpeechGate(**{field: value})


def test_running_max_is_the_sliding_windows_max():
    from lipmotion.mapping.mapper import running_max

    rng = np.random.default_rng(0)
    for n, w in [(10, 3), (4395, 300), (5, 5), (7, 1), (1000, 37), (3, 4)]:
        x = rng.normal(size=n)
        x[rng.random(n) < 0.1] = -np.inf
        want = (np.lib.stride_tricks.sliding_window_view(x, w).max(axis=1) if n >= w
                else np.zeros(0))
        np.testing.assert_array_equal(running_max(x, w), want)


def test_the_decay_gates_runs_are_the_frame_by_frame_count():
    """Mapper._decayed (vectorised) against the rule frame by frame: a run of frames below the
    level, carried over from the block before, plus the look-ahead's frames below."""
    rng = np.random.default_rng(1)
    mapper = Mapper(mode="causal")
    need = mapper.gate.decay_gate_frames
    for _ in range(300):
        n_ready, n_after = int(rng.integers(1, 60)), int(rng.integers(0, 8))
        below = rng.random(n_ready + n_after) < rng.uniform(0.3, 0.98)
        run = mapper._deep = int(rng.integers(0, 20))
        ahead, want = min(mapper.model.ahead, n_after), []
        for m in range(n_ready):
            run = run + 1 if below[m] else 0
            k = 0
            while run + k < need and k < ahead and below[m + 1 + k]:
                k += 1
            want.append(run + k >= need)
        np.testing.assert_array_equal(mapper._decayed(n_ready, n_after, below), want)
        assert mapper._deep == run
