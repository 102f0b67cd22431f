"""Transcript-aided lip sync: real pocketsphinx, real espeak-ng, no mocks.

Speech with known phone times comes from espeak-ng's phoneme events (good to 10-20 ms), padded
with silence and a noise floor like the synthetic corpus (``tools/espeak_corpus.py``).
"""

from __future__ import annotations

import contextlib
import json
import subprocess
import sys
import warnings

import numpy as np
import pytest
import soundfile as sf

pytest.importorskip("pocketsphinx")

from lipmotion.audio import ANALYSIS_RATE, Audio, resample  # noqa: E402
from lipmotion.errors import LipmotionError, LipmotionWarning  # noqa: E402
from lipmotion.mapping.phones import arpabet_target, espeak_target  # noqa: E402
from lipmotion.pipeline import lipsync, speech_to_track_aligned  # noqa: E402
from lipmotion.transcript import _pocketsphinx, check_language, read_transcript  # noqa: E402
from lipmotion.transcript.align import (  # noqa: E402
    FRAME_RATE,
    MIN_PIECE_S,
    PIECES_ABOVE_S,
    PS_RATE,
    align_in_pieces,
    dtw_path,
    espeak_to_arpabet,
    plan_pieces,
    warp,
    words_of,
)
from lipmotion.transcript.coarticulation import articulate  # noqa: E402
from lipmotion.transcript.espeak import Espeak  # noqa: E402

try:
    Espeak()
except LipmotionError as exc:  # libespeak-ng not installed
    pytest.skip(str(exc), allow_module_level=True)

EN_TEXT = "Bob bought a pumpkin pie for the party."
DE_TEXT = "Der Mann baut eine Mauer um den Baum."
PAD_S = 0.4


def spoken(text: str, voice: str, seed: int) -> tuple[Audio, list[tuple[float, float, str]]]:
    """espeak-ng's speech of ``text`` between 0.4 s of silence (noise at -65 dBFS), and its phones
    on that timeline (espeak-ng mnemonics)."""
    x, rate, phones = Espeak().synthesize(text, voice=voice)
    pad = np.zeros(int(PAD_S * rate), np.float32)
    y = np.concatenate([pad, 0.5 * x, pad])
    y = y + np.random.default_rng(seed).standard_normal(y.size).astype(np.float32) * 10 ** (-65 / 20)
    shifted = [(s + PAD_S, e + PAD_S, lab) for s, e, lab in phones]
    return Audio(y.astype(np.float32), rate), shifted


def closure_midpoints(phones, labels: str) -> list[float]:
    lookup = arpabet_target if labels == "arpabet" else espeak_target
    return [0.5 * (s + e) for s, e, lab in phones if lookup(lab).closure]


@pytest.fixture(scope="module")
def english():
    return spoken(EN_TEXT, "en-us+m6", 1)


@pytest.fixture(scope="module")
def german():
    return spoken(DE_TEXT, "de+f4", 2)


@pytest.fixture(scope="module")
def english_result(english, face):
    audio, _ = english
    with warnings.catch_warnings():
        warnings.simplefilter("error", LipmotionWarning)  # a right transcript: no fallback
        return lipsync(audio, transcript=EN_TEXT, face=face)


def test_pocketsphinx_alignment_matches_known_phone_times(english, english_result):
    _, truth = english
    al = english_result.alignment
    assert al.method == "pocketsphinx" and al.labels == "arpabet"
    assert al.unknown_words == ()
    got, want = closure_midpoints(al.phones, "arpabet"), closure_midpoints(truth, "espeak")
    # b b b p m p p p; espeak-ng may write the b-b of "Bob bought" as one segment or two
    assert 7 <= len(want) <= 8 and 7 <= len(got) <= 8
    err = [min(abs(g - w) for g in got) for w in want]  # each true closure has one nearby
    assert np.median(err) < 0.03 and max(err) < 0.06, err
    speech = [p for p in al.phones if p[2] != "sil"]
    assert abs(speech[0][0] - PAD_S) < 0.05
    assert abs(speech[-1][1] - truth[-2][1]) < 0.08


def test_an_alignment_does_not_depend_on_what_was_aligned_before(english, german):
    """pocketsphinx's front end keeps a noise estimate from one utterance to the next; each
    alignment starts afresh, so a file of a batch aligns as it does alone on the command line."""
    rng = np.random.default_rng(3)
    x, y = (resample(a.samples, a.rate, PS_RATE).astype(np.float32) for a in (english[0], german[0]))
    x = x + rng.standard_normal(x.size).astype(np.float32) * 3e-5  # as align_transcript dithers
    aligner = _pocketsphinx()
    words = EN_TEXT.lower().replace(".", "").split()
    got = []
    for z in (x, 0.3 * y + 0.01 * rng.standard_normal(y.size).astype(np.float32), x, x):
        got.append(aligner.align(z, words))
    for again in got[2:]:
        assert got[0].phones == again.phones
        np.testing.assert_array_equal(got[0].frame_cost, again.frame_cost)


def test_pbm_close_the_lips(english, english_result):
    """Every true p/b/m (espeak-ng's times) closes the lips within 20 ms, as the benchmark's
    ``closures`` scores it; the open vowels open them."""
    _, truth = english
    mouth = english_result.mouth
    opening = mouth.lip_gap_norm - mouth.rest_lip_gap / mouth.face_size
    ref = np.percentile(opening[opening > 0], 95)
    closures = [(s, e) for s, e, lab in truth if espeak_target(lab).closure]
    assert len(closures) >= 7
    for s, e in closures:
        m = (mouth.times >= s - 0.02) & (mouth.times <= e + 0.02)
        assert opening[m].min() <= 0.15 * ref, (s, e)
    vowels = [(s, e) for s, e, lab in truth
              if espeak_target(lab).vowel and espeak_target(lab).open_start >= 0.5 and e - s >= 0.06]
    assert len(vowels) >= 3
    for s, e in vowels:
        m = (mouth.times >= s) & (mouth.times < e)
        assert opening[m].max() >= 0.3 * ref, (s, e)


def test_the_audio_mappings_own_outputs_stand_in_for_the_frame_model_run(english):
    """Offline with the shipped model, the pipeline hands transcript mode the frame model's
    outputs that came with the audio-only track: the same track as computing them again."""
    from lipmotion.features import analyze
    from lipmotion.mapping.mapper import map_features
    from lipmotion.mapping.model import default_model
    from lipmotion.mapping.profile import Profile
    from lipmotion.transcript import transcript_track

    audio, _ = english
    got, _ = speech_to_track_aligned(audio, transcript=EN_TEXT)
    features = analyze(audio.at_rate(ANALYSIS_RATE))
    model = default_model("offline")
    alone, _ = transcript_track(audio, features, map_features(features, model=model), EN_TEXT,
                                "en-us", model, Profile())
    np.testing.assert_allclose(got.jaw_angle, alone.jaw_angle, rtol=0, atol=1e-9)
    np.testing.assert_allclose(got.contractions, alone.contractions, rtol=0, atol=1e-9)


def test_wrong_transcript_falls_back_to_audio_only(english):
    audio, _ = english
    audio_only, none = speech_to_track_aligned(audio)
    assert none is None
    with pytest.warns(LipmotionWarning, match=r"did not fit the speech at \d+\.\d\d-\d+\.\d\d s"):
        track, al = speech_to_track_aligned(audio, transcript="The quiet river sang to itself all evening long.")
    assert al.coverage < 0.2 and al.fallback
    poor = al.weight == 0
    assert np.allclose(track.jaw_angle[poor], audio_only.jaw_angle[poor])
    assert np.allclose(track.contractions[poor], audio_only.contractions[poor])


@pytest.mark.parametrize("missing", ["not installed", "could not place"])
def test_english_by_dtw_says_why(english, monkeypatch, missing):
    """US English goes to pocketsphinx; when DTW aligns it instead, the report says why."""
    import lipmotion.transcript as transcript

    audio, _ = english
    if missing == "not installed":
        def absent():
            raise LipmotionError("transcript mode for US English needs pocketsphinx")
        monkeypatch.setattr(transcript, "_pocketsphinx", absent)
        reason = 'pocketsphinx is not installed: pip install "lipmotion[transcript]"'
    else:
        monkeypatch.setattr(transcript, "_align_english", lambda *args, **kwargs: None)
        reason = "pocketsphinx could not place the words"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", LipmotionWarning)
        _, al = speech_to_track_aligned(audio, transcript=EN_TEXT)
    assert al.method == "dtw" and al.instead == reason
    assert f"aligned by dtw ({reason})" in al.describe()


def test_english_by_pocketsphinx_gives_no_reason(english_result):
    al = english_result.alignment
    assert al.method == "pocketsphinx" and al.instead == "" and "aligned by pocketsphinx," in al.describe()


def test_partly_wrong_transcript_falls_back_only_where_it_is_wrong():
    audio, phones = spoken(EN_TEXT + " Maybe my brother will bake some bread.", "en-us+m6", 5)
    pause = [(s, e) for s, e, lab in phones if lab == "sil" and 1.0 < s < 4.0 and e - s > 0.1]
    assert len(pause) == 1  # between the two sentences
    with pytest.warns(LipmotionWarning, match="did not fit the speech at"):
        _, al = speech_to_track_aligned(audio, transcript=EN_TEXT + " The quiet river sang all evening.")
    assert len(al.fallback) == 1
    start, end = al.fallback[0]
    assert pause[0][0] - 0.5 < start < pause[0][1] and end > phones[-2][1] - 0.05  # the second one
    first = (np.arange(al.weight.size) / 100.0) < pause[0][0] - 0.5
    assert np.all(al.weight[first] == 1.0)


def test_german_through_dtw(german, face):
    audio, truth = german
    with warnings.catch_warnings():
        warnings.simplefilter("error", LipmotionWarning)
        result = lipsync(audio, transcript=DE_TEXT, language="de", face=face)
    al = result.alignment
    assert al.method == "dtw" and al.labels == "espeak" and al.coverage > 0.9
    got, want = closure_midpoints(al.phones, "espeak"), closure_midpoints(truth, "espeak")
    assert len(got) >= len(want) - 1 >= 3
    err = [min(abs(g - w) for g in got) for w in want]  # each true closure has one nearby
    assert np.median(err) < 0.04 and max(err) < 0.1, err


def test_unknown_words_are_spelt_by_espeak(face):
    text = "Bob bought a zorblax pie."
    audio, _ = spoken(text, "en-us+m7", 3)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", LipmotionWarning)  # see the report: may fall back at the end
        result = lipsync(audio, transcript=text, face=face)
    al = result.alignment
    assert al.method == "pocketsphinx" and al.unknown_words == ("zorblax",)
    labels = [lab for _, _, lab in al.phones]
    k = labels.index("Z")
    assert labels[k: k + 8] == ["Z", "AO", "R", "B", "L", "AE", "K", "S"]
    assert 0.9 < al.phones[k][0] < 1.2 and 1.4 < al.phones[k + 7][1] < 1.7  # where it is said
    assert espeak_to_arpabet(Espeak().phonemes("zorblax")) == ["Z", "AO", "R", "B", "L", "AE", "K", "S"]


def test_read_transcript_and_language_errors(tmp_path):
    p = tmp_path / "line.txt"
    p.write_text("Hello, world!\n", encoding="utf-8")
    assert read_transcript(p) == "Hello, world!\n"
    assert read_transcript("  words  ") == "  words  "
    (tmp_path / "empty.txt").write_text(" ,. \n", encoding="utf-8")
    with pytest.raises(LipmotionError, match="no words"):
        read_transcript(tmp_path / "empty.txt")
    with pytest.raises(LipmotionError, match="cannot read"):
        read_transcript(tmp_path / "missing.txt")
    (tmp_path / "bad.txt").write_bytes(b"\xff\xfe\x00abc")
    with pytest.raises(LipmotionError, match="not UTF-8"):
        read_transcript(tmp_path / "bad.txt")
    assert check_language("de") == "de" and check_language("en-us+f4") == "en-us+f4"
    with pytest.raises(LipmotionError, match="espeak-ng --voices"):
        check_language("xx-nonsense")


def test_rounding_is_anticipated_across_consonants_and_pbm_close():
    # s t r u: ("strew"): the rounding of u: starts before it, across s, t and r
    phones = [(0.0, 0.1, "sil"), (0.1, 0.18, "S"), (0.18, 0.22, "T"), (0.22, 0.28, "R"),
              (0.28, 0.5, "UW"), (0.5, 0.6, "sil")]
    t = np.arange(60) / 100.0
    a = articulate(phones, t, "arpabet")
    at = lambda s: a.art[int(round(s * 100))]  # noqa: E731
    # the t, 80 ms before the u:, is rounded by it across the r, the s less, the pause not
    assert at(0.20)[1] > 0.25 and at(0.20)[1] > at(0.15)[1] > 0.1 and at(0.05)[1] < 0.05
    assert at(0.40)[1] > 0.9
    b = articulate([(0.0, 0.1, "sil"), (0.1, 0.2, "AA"), (0.2, 0.28, "P"), (0.28, 0.4, "AA")], t)
    inside = (t >= 0.2) & (t < 0.28)
    assert np.all(b.art[inside, 3] == 1.0) and np.all(b.art[~inside, 3] == 0.0)
    assert b.art[15, 0] > 0.9
    from lipmotion.mapping.articulation import control_targets

    jaw = control_targets(b.art)[:, -1]  # the closure shuts the jaw however open the vowels are
    assert np.all(jaw[inside] == 0.0) and jaw[15] > 9.0


def test_dtw_path_recovers_a_known_warp():
    rng = np.random.default_rng(0)
    y = np.cumsum(rng.standard_normal((120, 3)), axis=0)
    src = np.clip(np.round(np.linspace(0, 119, 180) + 6 * np.sin(np.linspace(0, 3, 180))), 0, 119).astype(int)
    x = y[src] + 0.05 * rng.standard_normal((180, 3))
    j, cost, free = dtw_path(x, y, band=60)
    assert j[0] == 0 and j[-1] == 119 and np.all(np.diff(j) >= 0)
    assert np.mean(np.abs(j - src)) < 1.5
    assert np.all(cost >= free - 1e-9)


@pytest.mark.parametrize("n, m", [(100, 400), (400, 100), (50, 2000), (3000, 20)])
def test_dtw_path_of_sequences_too_unequal_for_its_slopes(n, m):
    """Another text's speech can be 4-40 times as long or short as the recording's: no path
    fits the slopes 1/2..2, and the DTW still returns an in-range, monotone match."""
    rng = np.random.default_rng(n)
    j, cost, free = dtw_path(rng.standard_normal((n, 3)), rng.standard_normal((m, 3)),
                             band=max(8, int(0.15 * m)))
    assert j.shape == (n,) and j.min() >= 0 and j.max() <= m - 1 and np.all(np.diff(j) >= 0)
    assert np.all(np.isfinite(cost)) and np.all(np.isfinite(free))


def test_espeak_says_the_same_text_the_same_way_whatever_it_said_before():
    """libespeak-ng's state moves on with every utterance: said in a fresh child each time, the
    same call gives the same audio and phoneme times, after any other voice or text."""
    text = "Maybe my brother will bake some bread."
    first = Espeak().synthesize_words(text, "en-us", 175)
    Espeak().synthesize_words("Der Mann baut eine Mauer.", "de+f4", 320)
    Espeak().phonemes("zyzzyva", "en-us")
    again = Espeak().synthesize_words(text, "en-us", 175)
    assert np.array_equal(first[0], again[0]) and first[2:] == again[2:]
    code = ("import sys, numpy as np; from lipmotion.transcript.espeak import Espeak; "
            f"x = Espeak().synthesize_words({text!r}, 'en-us', 175)[0]; "
            "sys.stdout.write(str(x.size) + ' ' + repr(float(np.abs(x).sum())))")
    fresh = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert fresh.stdout == f"{first[0].size} {float(np.abs(first[0]).sum())!r}"


def test_the_dtw_track_is_the_same_on_a_second_run(german):
    """A transcript in another language, aligned twice in one process: the same track."""
    audio, _ = german
    runs = [speech_to_track_aligned(audio, transcript=DE_TEXT, language="de") for _ in range(2)]
    assert runs[0][1].method == "dtw"
    assert np.array_equal(runs[0][0].contractions, runs[1][0].contractions)
    assert runs[0][1].phones == runs[1][1].phones


def test_after_dtw_part_of_the_opening_is_the_audio_models(german, monkeypatch):
    """DTW's alignment takes AUDIO_OPEN_SHARE of the opening from the audio-only frame model:
    the jaw moves from the phones-only track toward the audio-only one."""
    import lipmotion.transcript as transcript

    audio, _ = german
    assert transcript.AUDIO_OPEN_SHARE["dtw"] > 0
    shared = speech_to_track_aligned(audio, transcript=DE_TEXT, language="de")[0].jaw_angle
    monkeypatch.setitem(transcript.AUDIO_OPEN_SHARE, "dtw", 0.0)
    phones_only = speech_to_track_aligned(audio, transcript=DE_TEXT, language="de")[0].jaw_angle
    heard = speech_to_track_aligned(audio)[0].jaw_angle
    assert np.abs(shared - phones_only).max() > 0.5  # degrees
    assert np.corrcoef(shared, heard)[0, 1] > np.corrcoef(phones_only, heard)[0, 1] + 0.02


def test_after_dtw_a_breath_in_a_pause_leaves_the_mouth_at_rest(monkeypatch):
    """DTW gives every frame with sound a phone; a breath (-20 dB) in the pause between two
    sentences, which the audio-only mapping rests through, rests the mouth here too."""
    import lipmotion.transcript as transcript

    first, second = "Der Mann baut eine Mauer.", "Die Frau malt ein Bild."
    said = []
    for text in (first, second):
        x, rate, phones = Espeak().synthesize(text, voice="de+f4")
        said.append(x[: int(max(e for _, e, lab in phones if lab != "sil") * rate)])
    rng = np.random.default_rng(0)
    pause = np.zeros(int(0.9 * rate), np.float32)
    k = int(0.3 * rate)
    at = (pause.size - k) // 2
    breath = np.convolve(rng.standard_normal(k), np.ones(6) / 6, mode="same") * np.hanning(k)
    pause[at: at + k] = breath / np.sqrt(np.mean(breath ** 2)) * np.sqrt(np.mean(said[0] ** 2)) * 0.1
    pad = np.zeros(int(PAD_S * rate), np.float32)
    y = np.concatenate([pad, said[0], pause, said[1], pad])
    audio = Audio((y + rng.standard_normal(y.size) * 10 ** (-65 / 20)).astype(np.float32), rate)
    t0 = (pad.size + said[0].size + at) / rate
    heard = speech_to_track_aligned(audio)[0]
    inside = (heard.times >= t0) & (heard.times < t0 + 0.3)
    assert heard.at_rest()[inside].all()
    text = f"{first} {second}"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", LipmotionWarning)
        track, al = speech_to_track_aligned(audio, transcript=text, language="de")
        monkeypatch.setattr(transcript, "AUDIO_REST_METHODS", ())
        moved = speech_to_track_aligned(audio, transcript=text, language="de")[0]
    assert al.method == "dtw" and al.coverage > 0.8
    assert track.at_rest()[inside].all()
    assert moved.jaw_angle[inside].max() > 1.0  # degrees: the phones DTW put on the breath
    speech = heard.times < t0 - 0.2
    assert track.jaw_angle[speech].max() > 5.0  # the words still open the mouth


def test_a_track_at_rest_is_where_every_control_is_zero():
    from lipmotion.controls import N_MUSCLES, ControlTrack

    c = np.zeros((4, N_MUSCLES))
    c[1, 3] = 0.2
    track = ControlTrack(np.arange(4) / 100, c, np.array([0.0, 0.0, 1.5, 0.0]), 0.04)
    assert track.at_rest().tolist() == [True, False, False, True]


def test_a_voice_is_checked_in_a_child_once_per_process(monkeypatch):
    """Every check of a language forked a child; a batch of short lines checks it twice a file."""
    espeak = Espeak()
    monkeypatch.setattr(espeak, "_has_voice", {}, raising=False)
    children = []
    in_child = Espeak._in_child
    monkeypatch.setattr(Espeak, "_in_child", lambda self, work: (children.append(1), in_child(self, work))[1])
    assert check_language("de") == "de" and check_language("de") == "de"
    assert espeak.has_voice("de+f4") and not espeak.has_voice("xx-nonesuch")
    assert len(children) == 2  # de, de+f4; a name espeak-ng does not list needs no child
    assert check_language("de") == "de" and len(children) == 2


def test_espeak_ng_speaks_the_transcript_while_the_recording_is_analysed(german, english, monkeypatch):
    """DTW's first synthesis is said by a child forked before the analysis, from the calling
    thread (a fork from another thread can leave a BLAS call of the analysis waiting for good),
    and taken from there: the same track as when said afterwards. A short US English recording
    needs none (no anchors)."""
    import os
    import threading

    import lipmotion.pipeline as pipeline
    import lipmotion.transcript as transcript
    import lipmotion.transcript.align as align_module

    audio, _ = german
    events = []
    fork = os.fork
    monkeypatch.setattr(os, "fork", lambda: (events.append(("fork", threading.current_thread())),
                                             fork())[1])
    at_rate = type(audio).at_rate
    monkeypatch.setattr(type(audio), "at_rate", lambda self, rate: (events.append(("analysis", None)),
                                                                    at_rate(self, rate))[1])
    ahead = speech_to_track_aligned(audio, transcript=DE_TEXT, language="de")[0]
    kinds = [kind for kind, _ in events]  # (the language's check may fork a child first)
    assert kinds.index("analysis") > 0 and kinds[kinds.index("analysis") - 1] == "fork"
    assert not align_module._AHEAD
    assert all(t is threading.main_thread() for kind, t in events if kind == "fork")
    monkeypatch.setattr(pipeline, "speech_ahead", lambda *a, **k: contextlib.nullcontext())
    events.clear()
    after = speech_to_track_aligned(audio, transcript=DE_TEXT, language="de")[0]
    assert [kind for kind, _ in events][:2] == ["analysis", "fork"]  # said when needed
    np.testing.assert_array_equal(ahead.contractions, after.contractions)
    np.testing.assert_array_equal(ahead.jaw_angle, after.jaw_angle)
    monkeypatch.undo()
    assert isinstance(transcript.speech_ahead(english[0], EN_TEXT, "en-us"), contextlib.nullcontext)


def test_a_synthesis_said_ahead_and_not_needed_leaves_no_child(german):
    """synthesis_ahead: left without its speech taken, the child is stopped and waited for."""
    import os

    import lipmotion.transcript.align as align_module

    with align_module.synthesis_ahead(DE_TEXT, "de"):
        pending = next(iter(align_module._AHEAD.values()))
        pid = pending.pid
        assert pid is not None
    assert not align_module._AHEAD
    with pytest.raises(ChildProcessError):
        os.waitpid(pid, os.WNOHANG)


def test_a_language_espeak_lists_without_a_voice_of_its_name():
    """``en-gb`` is a language of the voice file gmw/en (``espeak-ng --voices`` lists it so):
    it is chosen by that language, and speaks otherwise than en-us."""
    if not Espeak().has_voice("en-gb"):
        pytest.skip("this espeak-ng has no British English")
    assert check_language("en-gb") == "en-gb"
    assert Espeak().phonemes("water", "en-gb") != Espeak().phonemes("water", "en-us")


def test_warp_follows_a_long_warp_coarse_to_fine():
    """Past its cell budget, warp() refines the coarse path; it finds the same warp as the exact
    DTW, in a band of 201 columns instead of 2001."""
    rng = np.random.default_rng(1)
    y = np.cumsum(rng.standard_normal((3000, 3)), axis=0)
    t = np.linspace(0, 2999, 4000)
    src = np.clip(np.round(t + 40 * np.sin(np.linspace(0, 9, 4000))), 0, 2999).astype(int)
    x = y[src] + 0.05 * rng.standard_normal((4000, 3))
    j, cost, free = warp(x, y, band=1000, max_cells=1_000_000)
    exact, _, _ = dtw_path(x, y, band=1000)
    assert np.array_equal(j, exact)
    assert j[0] == 0 and j[-1] == 2999 and np.all(np.diff(j) >= 0) and np.mean(np.abs(j - src)) < 1.5
    assert np.all(cost >= free - 1e-6)


def test_plan_pieces_cuts_in_the_middle_of_pauses():
    speaking = np.ones(3000, bool)
    speaking[:50] = speaking[2950:] = False  # the recording's own lead-in and tail: no cuts
    speaking[400:430] = False  # 0.3 s after 4 s: cut at 415
    speaking[500:530] = False  # 0.3 s, but the piece would be 0.85 s (< MIN_PIECE_S)
    speaking[700:712] = False  # 0.12 s: too short while the piece is short
    speaking[2700:2712] = False  # 0.12 s once the piece passes LONG_PIECE_S: cut at 2706
    assert (500 - 415) / FRAME_RATE < MIN_PIECE_S
    words = np.array([60, 200, 450, 600, 2800])
    assert plan_pieces(speaking, words) == [(0, 415, 0, 2), (415, 2706, 2, 4), (2706, 3000, 4, 5)]
    assert plan_pieces(np.ones(500, bool), words[:2]) == [(0, 500, 0, 2)]


LONG_LINES = [("Bob bought a big bag of plums.", "en-us+m6"),
              ("Maybe my mother will make some bread.", "en-us+f4"),
              ("The puppy jumped up to the top step.", "en-us+m3"),
              ("Please bring the blue umbrella back.", "en-us+f2"),
              ("A small boy paints a map of the moon.", "en-us+m1"),
              ("We met by the lamp post at about nine.", "en-us+f3")]


@pytest.fixture(scope="module")
def long_recording():
    """Six lines by six voices, 0.5-0.9 s apart (over PIECES_ABOVE_S), and their phones."""
    rng = np.random.default_rng(7)
    parts, phones, t, rate = [], [], 0.4, None
    for text, voice in LONG_LINES:
        x, rate, ph = Espeak().synthesize(text, voice=voice)
        if not parts:
            parts.append(np.zeros(int(0.4 * rate), np.float32))
        gap = float(rng.uniform(0.5, 0.9))
        parts += [0.5 * x, np.zeros(int(gap * rate), np.float32)]
        phones += [(s + t, e + t, lab) for s, e, lab in ph if lab != "sil"]
        t += x.size / rate + gap
    y = np.concatenate(parts)
    y = y + rng.standard_normal(y.size).astype(np.float32) * 10 ** (-65 / 20)
    assert y.size / rate > PIECES_ABOVE_S
    return Audio(y.astype(np.float32), rate), phones


def test_a_long_recording_is_aligned_in_pieces(long_recording):
    audio, truth = long_recording
    text = " ".join(line for line, _ in LONG_LINES)
    with warnings.catch_warnings():
        # pocketsphinx's acoustic score of some espeak-ng variants passes MAX_COST in places
        # (the alignment there is right: the closures below), so part goes to the audio
        warnings.simplefilter("ignore", LipmotionWarning)
        _, al = speech_to_track_aligned(audio, transcript=text)
    assert al.method == "pocketsphinx" and al.pieces >= 3 and al.coverage > 0.7
    assert f"in {al.pieces} pieces" in al.describe() and al.placed_by == "espeak-ng"
    got, want = closure_midpoints(al.phones, "arpabet"), closure_midpoints(truth, "espeak")
    err = np.array([min(abs(g - w) for g in got) for w in want])
    assert len(want) >= 25 and np.median(err) < 0.03 and np.mean(err < 0.06) >= 0.9 and err.max() < 0.1, err


def _subrip(cues) -> str:
    def stamp(s):
        ms = int(round(max(s, 0.0) * 1000))
        return f"{ms // 3600000:02d}:{ms // 60000 % 60:02d}:{ms // 1000 % 60:02d},{ms % 1000:03d}"
    return "".join(f"{i + 1}\n{stamp(a)} --> {stamp(b)}\n{said}\n\n" for i, (a, b, said) in enumerate(cues))


def _line_cues(truth, shift: float = 0.0):
    """A cue per line of LONG_LINES, from its first to its last phone, 0.2 s wider either side."""
    starts = [s for s, _, _ in truth]
    gaps = np.flatnonzero(np.diff(starts) > 0.45) + 1  # the pauses between the lines
    bounds = np.split(np.arange(len(truth)), gaps)
    assert len(bounds) == len(LONG_LINES)
    return [(truth[b[0]][0] - 0.2 + shift, truth[b[-1]][1] + 0.2 + shift, line)
            for b, (line, _) in zip(bounds, LONG_LINES, strict=True)]


def test_windows_1252_subtitles_are_read(tmp_path):
    srt = tmp_path / "cafe.srt"
    srt.write_bytes("1\n00:00:01,000 --> 00:00:02,000\nThe caf\u00e9\u2019s na\u00efve owner\n\n"
                    .encode("cp1252"))
    assert read_transcript(srt) == "The caf\u00e9\u2019s na\u00efve owner"
    txt = tmp_path / "cafe.txt"  # a plain transcript stays UTF-8 only
    txt.write_bytes("The caf\u00e9".encode("cp1252"))
    with pytest.raises(LipmotionError, match="not UTF-8"):
        read_transcript(txt)


def test_subtitle_cues_keep_their_times():
    from lipmotion.transcript import subtitle_cues

    cues = subtitle_cues(SUBRIP)
    assert [(a, b) for a, b, _ in cues] == [(0.4, 1.6), (1.7, 3.0)]
    assert [(a, b) for a, b, _ in subtitle_cues(WEBVTT)] == [(0.4, 1.6), (1.7, 3.0)]
    assert subtitle_cues("1\n01:02:03,5 --> 01:02:04,250\nHello\n")[0][:2] == (3723.5, 3724.25)


def test_subtitles_place_a_long_recordings_pieces_without_espeak(long_recording, tmp_path, monkeypatch):
    """Cue times that fit the speech put each piece's words (no DTW of espeak-ng's speech);
    cues that miss it (here 30 s late, past the recording's end) do not fit, and the DTW
    anchors are used as for a text."""
    from lipmotion.transcript import align as align_module
    from lipmotion.transcript.align import cue_anchors

    audio, truth = long_recording
    n = int(np.ceil(audio.samples.size / audio.rate * FRAME_RATE))
    speaking = np.zeros(n, bool)
    for s, e, _ in truth:
        speaking[int(s * FRAME_RATE): int(np.ceil(e * FRAME_RATE))] = True
    anchors = cue_anchors(_line_cues(truth), speaking)
    words = sum(len(words_of(line)) for line, _ in LONG_LINES)
    assert anchors is not None and anchors.size == words and np.all(speaking[anchors])
    assert np.all(np.diff(anchors) >= 0)
    assert cue_anchors(_line_cues(truth, shift=30.0), speaking) is None
    srt = tmp_path / "lines.srt"
    srt.write_text(_subrip(_line_cues(truth)), encoding="utf-8")

    def no_dtw(*args, **kwargs):
        raise AssertionError("the DTW anchors were computed")

    monkeypatch.setattr(align_module, "word_anchors", no_dtw)
    import lipmotion.transcript as transcript_module

    monkeypatch.setattr(transcript_module, "word_anchors", no_dtw)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", LipmotionWarning)
        _, al = speech_to_track_aligned(audio, transcript=srt)
    assert al.method == "pocketsphinx" and al.pieces >= 3 and al.coverage > 0.7
    assert al.placed_by == "subtitles" and "placed by the subtitles' times" in al.describe()
    got, want = closure_midpoints(al.phones, "arpabet"), closure_midpoints(truth, "espeak")
    err = np.array([min(abs(g - w) for g in got) for w in want])
    assert np.median(err) < 0.03 and np.mean(err < 0.06) >= 0.9 and err.max() < 0.1, err
    # the cuts fall between the cues, so each piece is aligned with its own words: two
    # pocketsphinx passes a piece (words, phones), not three (where it ends, words, phones)
    passes = []
    original = align_module.PocketsphinxAligner._decode
    monkeypatch.setattr(align_module.PocketsphinxAligner, "_decode",
                        lambda self, pcm: passes.append(1) or original(self, pcm))
    monkeypatch.setattr(align_module, "PARALLEL_PIECES", 10**6)  # count them in this process
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", LipmotionWarning)
        _, again = speech_to_track_aligned(audio, transcript=srt)
    assert again.phones == al.phones and len(passes) == 2 * again.pieces
    srt.write_text(_subrip(_line_cues(truth, shift=30.0)), encoding="utf-8")
    with pytest.raises(AssertionError, match="DTW anchors"):
        speech_to_track_aligned(audio, transcript=srt)


def test_subtitles_fix_the_last_word_of_a_piece_cut_between_their_cues():
    from lipmotion.transcript.align import known_ends

    cues = [(0.0, 1.0, "Bob bought"), (1.4, 2.2, "a map."), (2.5, 2.6, "..."), (3.0, 4.0, "Yes.")]
    pieces = [(0, 120, 0, 2), (120, 180, 2, 4), (180, 330, 4, 4), (330, 400, 4, 5)]
    # 120: between the first two cues; 180: inside the second; 330: inside the fourth
    # ("..." holds no words, so a cut inside it is between cues)
    assert known_ends(cues, pieces) == [True, False, False, True]
    assert known_ends(cues, [(0, 250, 0, 4), (250, 400, 4, 5)]) == [True, True]


def test_sentence_ends_count_the_words_before_each_stop_and_line_break():
    from lipmotion.transcript.align import sentence_ends

    assert sentence_ends("Hello there. How are you?\nFine, thanks") == [2, 5, 7]
    assert sentence_ends("Wait... what!  No… yes") == [1, 2, 3, 4]
    assert sentence_ends("one two, three") == [3]  # a comma ends no sentence
    assert sentence_ends("  ") == []


def test_a_piece_cut_near_a_sentence_end_is_planned_to_end_there():
    from lipmotion.transcript.align import snap_to_sentences

    pieces = [(0, 100, 0, 9), (100, 200, 9, 18), (200, 300, 18, 30), (300, 400, 30, 40)]
    # 8 and 17: one word before the guesses; 24: six words from 30, out of reach
    got, known = snap_to_sentences(pieces, [8, 17, 24, 40])
    assert got == [(0, 100, 0, 8), (100, 200, 8, 17), (200, 300, 17, 30), (300, 400, 30, 40)]
    assert known == [True, True, False, True]
    # a sentence end that would leave the next piece without a word stays unused (the
    # second piece's end is one already)
    got, known = snap_to_sentences([(0, 100, 0, 5), (100, 200, 5, 6), (200, 300, 6, 9)], [6, 9])
    assert got == [(0, 100, 0, 5), (100, 200, 5, 6), (200, 300, 6, 9)] and known == [False, True, True]
    assert snap_to_sentences([(0, 100, 0, 3)], [3]) == ([(0, 100, 0, 3)], [True])


def test_sentence_ends_save_a_pocketsphinx_pass_a_piece_with_the_same_alignment(
        long_recording, monkeypatch):
    """Pieces planned to end at a sentence end are aligned with exactly their words (two
    passes); without the stops every piece's end is searched for (three passes)."""
    from lipmotion.transcript import align as align_module

    audio, truth = long_recording
    monkeypatch.setattr(align_module, "PARALLEL_PIECES", 10 ** 6)  # count the passes here
    passes = []
    decode = align_module.PocketsphinxAligner._decode
    monkeypatch.setattr(align_module.PocketsphinxAligner, "_decode",
                        lambda self, pcm: (passes.append(1), decode(self, pcm)))
    got = {}
    for label, text in (("stops", " ".join(line for line, _ in LONG_LINES)),
                        ("none", " ".join(line.rstrip(".") for line, _ in LONG_LINES))):
        passes.clear()
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", LipmotionWarning)
            _, al = speech_to_track_aligned(audio, transcript=text)
        got[label] = (len(passes), al)
    (n_stops, stops), (n_none, none) = got["stops"], got["none"]
    assert stops.pieces == none.pieces >= 3
    assert n_stops <= 2 * stops.pieces < 3 * none.pieces - 2 <= n_none, (n_stops, n_none)
    a, b = closure_midpoints(stops.phones, "arpabet"), closure_midpoints(none.phones, "arpabet")
    assert len(a) == len(b) and np.max(np.abs(np.subtract(a, b))) < 0.02


def test_pieces_find_their_own_ends_when_the_word_guesses_are_off(long_recording):
    """Each piece's end words are pocketsphinx's choice: guesses two words off either way
    still put every line's words in its own piece."""
    audio, truth = long_recording
    text = " ".join(line for line, _ in LONG_LINES)
    words = words_of(text)
    x16 = np.asarray(resample(audio.samples, audio.rate, PS_RATE), np.float32)
    x16 = x16 + np.random.default_rng(0).standard_normal(x16.size).astype(np.float32) * 3e-5
    n = int(np.ceil(x16.size / PS_RATE * FRAME_RATE))
    speaking = np.zeros(n, bool)
    for s, e, _ in truth:
        speaking[int(s * FRAME_RATE): int(np.ceil(e * FRAME_RATE))] = True
    ends = np.cumsum([len(words_of(line)) for line, _ in LONG_LINES])
    pieces = plan_pieces(speaking, np.zeros(len(words), int))  # the cuts; the words set below
    assert len(pieces) == len(LONG_LINES)
    off = [(f0, f1, 0, int(ends[k] + (2 if k % 2 else -2))) for k, (f0, f1, _, _) in enumerate(pieces)]
    got = align_in_pieces(_pocketsphinx(), x16, words, off)
    assert got is not None and got.pieces == len(LONG_LINES)
    got_c, want_c = closure_midpoints(got.phones, "arpabet"), closure_midpoints(truth, "espeak")
    err = np.array([min(abs(g - w) for g in got_c) for w in want_c])
    assert np.median(err) < 0.03 and np.mean(err < 0.06) >= 0.9 and err.max() < 0.1, err


@pytest.mark.parametrize("guess", ["right", "off"])
def test_pieces_aligned_in_two_processes_are_those_of_one(long_recording, monkeypatch, guess):
    """On two cores the second half of the pieces is aligned in a forked child from the guessed
    first word: the same alignments as one process, with the guess right (the child's pieces
    are used: this process aligns fewer) or wrong (this process realigns until it agrees)."""
    from lipmotion import threads
    from lipmotion.transcript import align as align_module

    audio, truth = long_recording
    words = words_of(" ".join(line for line, _ in LONG_LINES))
    x16 = np.asarray(resample(audio.samples, audio.rate, PS_RATE), np.float32)
    x16 = x16 + np.random.default_rng(0).standard_normal(x16.size).astype(np.float32) * 3e-5
    speaking = np.zeros(int(np.ceil(x16.size / PS_RATE * FRAME_RATE)), bool)
    for s, e, _ in truth:
        speaking[int(s * FRAME_RATE): int(np.ceil(e * FRAME_RATE))] = True
    ends = np.cumsum([0] + [len(words_of(line)) for line, _ in LONG_LINES])
    pieces = [(f0, f1, int(ends[k]) if guess == "right" else 0, int(ends[k + 1]))
              for k, (f0, f1, _, _) in enumerate(plan_pieces(speaking, np.zeros(len(words), int)))]
    assert len(pieces) >= align_module.PARALLEL_PIECES
    aligner = _pocketsphinx()
    calls = []
    real_align = type(aligner).align
    monkeypatch.setattr(type(aligner), "align", lambda self, *a: calls.append(1) or real_align(self, *a))
    got = {}
    for n in (1, 2):
        monkeypatch.setattr(threads, "THREADS", n)
        calls.clear()
        got[n] = align_module.align_in_pieces(aligner, x16, words, pieces)
        got[n, "calls"] = len(calls)
    assert got[1].phones == got[2].phones and np.array_equal(got[1].frame_cost, got[2].frame_cost)
    assert got[1, "calls"] == len(pieces)
    assert got[2, "calls"] < len(pieces) if guess == "right" else got[2, "calls"] > len(pieces) / 2


def test_the_synthesis_frames_are_the_analysis_frames():
    """The DTW judges espeak-ng's speaking rate from its phone events on the analysis's frame
    grid before analysing it: the grid is the one analyze() then gives that speech."""
    from lipmotion.features import analyze
    from lipmotion.transcript import align as align_module

    text = "Maybe my mother will make some bread."
    (x, rate), phones, frame_phone, word_frame = align_module._synth(text, "en-us", 175)
    f = analyze(Audio(resample(x, rate, ANALYSIS_RATE), ANALYSIS_RATE))
    assert frame_phone.size == f.n_frames and (frame_phone >= 0).sum() > 100
    speech = np.zeros(f.n_frames, bool)
    for s, e, lab in phones:
        if lab != "sil":
            speech |= (f.times >= s) & (f.times < e)
    np.testing.assert_array_equal(frame_phone >= 0, speech)
    known = word_frame[word_frame >= 0]
    assert len(word_frame) == len(words_of(text)) and known.size and np.all(np.diff(known) >= 0)


def run_cli(*args, cwd):
    return subprocess.run([sys.executable, "-m", "lipmotion", *map(str, args)],
                          capture_output=True, text=True, cwd=cwd, timeout=300)


@pytest.fixture(scope="module")
def clip(tmp_path_factory, english):
    folder = tmp_path_factory.mktemp("transcript_cli")
    audio, _ = english
    sf.write(folder / "line.wav", audio.samples, audio.rate, subtype="PCM_16")
    (folder / "line.txt").write_text(EN_TEXT + "\n", encoding="utf-8")
    (folder / "empty.txt").write_text("\n", encoding="utf-8")
    return folder


@pytest.mark.parametrize("args, needle", [
    (["--transcript", "empty.txt"], "no words"),
    (["--transcript", "missing.txt"], "cannot read the transcript"),
    (["--text", "hello", "--language", "xx-nonsense"], "espeak-ng --voices"),
])
def test_cli_errors_are_one_line(clip, args, needle):
    proc = run_cli("analyze", "line.wav", "-o", "out.csv", *args, cwd=clip)
    assert proc.returncode == 1, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in proc.stderr and needle in lines[0], proc.stderr
    assert not (clip / "out.csv").exists()


def test_cli_analyze_reports_the_method_and_batch_finds_transcripts(clip):
    proc = run_cli("analyze", "line.wav", "-o", "out.rhubarb.tsv", "--transcript", "line.txt", cwd=clip)
    assert proc.returncode == 0, proc.stderr
    assert "aligned by pocketsphinx" in proc.stdout
    cues = [line.split("\t")[1] for line in (clip / "out.rhubarb.tsv").read_text().splitlines()]
    assert "A" in cues and "G" in cues  # p/b/m and the f of "for"
    proc = run_cli("batch", "line.wav", "-o", "batch", "--transcripts", "-j", "1", cwd=clip)
    assert proc.returncode == 0, proc.stderr
    report = json.loads((clip / "batch" / "batch-report.json").read_text())
    assert "aligned by pocketsphinx" in report["results"][0]["transcript"]
    both = run_cli("analyze", "line.wav", "-o", "x.csv", "--transcript", "line.txt", "--text", "a", cwd=clip)
    assert both.returncode == 2 and "Traceback" not in both.stderr


SUBRIP = """1
00:00:00,400 --> 00:00:01,600
<i>Bob bought</i> a [chuckles]
- BOB: pumpkin pie

2
00:00:01,700 --> 00:00:03,000
{\\an8}for the party. ♪

"""
WEBVTT = """WEBVTT
Kind: captions

NOTE the --> in a note is no cue

STYLE
::cue { color: yellow }

line-1
00:00.400 --> 00:01.600 align:start
<v Bob>Bob <00:00.900>bought</v> a (door slams)

00:01.700 --> 00:03.000
pumpkin pie for the party.
"""


@pytest.mark.parametrize("subtitles", [SUBRIP, WEBVTT])
def test_subtitles_give_their_spoken_words(subtitles):
    from lipmotion.transcript import subtitle_text

    assert words_of(subtitle_text(subtitles)) == words_of(EN_TEXT)


def test_cli_takes_subtitles_as_the_transcript_and_batch_finds_them(clip):
    (clip / "line.srt").write_text(SUBRIP, encoding="utf-8")
    (clip / "nocues.vtt").write_text("WEBVTT\n\nNOTE nothing said\n", encoding="utf-8")
    proc = run_cli("analyze", "line.wav", "-o", "srt.rhubarb.tsv", "--transcript", "line.srt",
                   cwd=clip)
    assert proc.returncode == 0, proc.stderr
    assert "transcript: 8 words" in proc.stdout and "aligned by pocketsphinx" in proc.stdout
    bad = run_cli("analyze", "line.wav", "-o", "bad.csv", "--transcript", "nocues.vtt", cwd=clip)
    assert bad.returncode == 1 and "no subtitle cue" in bad.stderr and "Traceback" not in bad.stderr
    assert not (clip / "bad.csv").exists()
    folder = clip / "subtitled"
    folder.mkdir()
    sf.write(folder / "take.wav", *sf.read(clip / "line.wav"), subtype="PCM_16")
    (folder / "take.srt").write_text(SUBRIP, encoding="utf-8")
    proc = run_cli("batch", folder, "-o", "batch-srt", "--transcripts", "-j", "1", cwd=clip)
    assert proc.returncode == 0, proc.stderr
    report = json.loads((clip / "batch-srt" / "batch-report.json").read_text())
    assert "take.srt" in report["results"][0]["transcript"]
    assert "aligned by pocketsphinx" in report["results"][0]["transcript"]


def test_espeak_binding_is_shared_with_the_corpus_tools():
    import espeak_corpus

    assert espeak_corpus.Espeak()._es is Espeak()
    x, rate, phones = espeak_corpus.Espeak().synthesize("papa", "en-us")
    assert rate == 22050 and phones[0][2] == "sil" and phones[1][2] == "p"
