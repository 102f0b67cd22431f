"""Transcript-aided lip sync: real pocketsphinx, real espeak-ng, no mocks.

Speech with known phone times comes from espeak-ng's phoneme events (good to 10-20 ms), padded
with silence and a noise floor like the synthetic corpus (``tools/espeak_corpus.py``).
"""

from __future__ import annotations

import json
import subprocess
import sys
import warnings

import numpy as np
import pytest
import soundfile as sf

pytest.importorskip("pocketsphinx")

from lipmotion.audio import Audio  # noqa: E402
from lipmotion.errors import LipmotionError, LipmotionWarning  # noqa: E402
from lipmotion.mapping.phones import arpabet_target, espeak_target  # noqa: E402
from lipmotion.pipeline import lipsync, speech_to_track_aligned  # noqa: E402
from lipmotion.transcript import check_language, read_transcript  # noqa: E402
from lipmotion.transcript.align import dtw_path, espeak_to_arpabet  # noqa: E402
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
    assert at(0.20)[1] > 0.5  # the t, 80 ms before the u:, is rounded by it across the r
    assert at(0.15)[1] > 0.3 and at(0.05)[1] < 0.05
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


def test_espeak_binding_is_shared_with_the_corpus_tools():
    import espeak_corpus

    assert espeak_corpus.Espeak()._es is Espeak()
    x, rate, phones = espeak_corpus.Espeak().synthesize("papa", "en-us")
    assert rate == 22050 and phones[0][2] == "sil" and phones[1][2] == "p"
