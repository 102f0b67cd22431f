"""Rhubarb Lip Sync mouth cues and files, the exporter registry and atomic writes."""

from __future__ import annotations

import csv
import dataclasses
import json
import re
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

from lipmotion.controls import MUSCLE_NAMES, N_MUSCLES, ControlTrack
from lipmotion.errors import LipmotionError
from lipmotion.export import (
    EXPORTERS,
    LipSyncResult,
    MohoDatExporter,
    export,
    format_for_path,
    format_names,
    get_writer,
    mouth_cues,
    rhubarb,
)
from lipmotion.export.base import Exporter
from lipmotion.face.measures import MouthTrack
from lipmotion.io import atomic_output

FACE = 50.0  # mouth width at rest, mesh units (mm)

# (contractions, jaw degrees, lip gap / face, mouth width / rest, protrusion / face)
SILENCE = ({}, 0.0, 0.01, 1.0, 0.0)
CLOSURE = ({"orbicularis_oris": 0.3}, 0.5, 0.0, 0.97, 0.01)
OPEN = ({"depressor_labii_inferioris_left": 0.4, "depressor_labii_inferioris_right": 0.4}, 15.0, 0.35, 1.02, 0.0)
ROUNDED = ({"orbicularis_oris": 0.8}, 4.0, 0.08, 0.80, 0.12)
FV = ({"levator_labii_superioris_left": 0.5, "levator_labii_superioris_right": 0.5}, 2.0, 0.06, 1.0, 0.0)
SPREAD_OPEN = ({"risorius_left": 0.5, "risorius_right": 0.5}, 8.0, 0.18, 1.10, 0.0)
SLIGHT = ({"risorius_left": 0.2, "risorius_right": 0.2}, 3.0, 0.08, 1.02, 0.0)
MID = ({"depressor_labii_inferioris_left": 0.3, "depressor_labii_inferioris_right": 0.3}, 8.0, 0.18, 1.0, 0.0)


def build(segments, fps=100, ramp=0.04, sound="speech.wav", duration=None):
    """A result from piecewise-constant lip states: [(seconds, state), ...], smoothed by ``ramp`` s."""
    total = sum(d for d, _ in segments)
    n = int(round(total * fps)) + 1
    t = np.arange(n) / fps
    cols = np.zeros((n, N_MUSCLES + 4))
    ends = np.cumsum([d for d, _ in segments])
    index = np.minimum(np.searchsorted(ends, t + 1e-9, side="right"), len(segments) - 1)
    for k, (_, (mus, jaw, gap, width, prot)) in enumerate(segments):
        rows = index == k
        for name, value in mus.items():
            cols[rows, MUSCLE_NAMES.index(name)] = value
        cols[rows, N_MUSCLES:] = (jaw, gap, width, prot)
    if ramp:
        k = max(1, int(round(ramp * fps)))
        padded = np.pad(cols, ((k // 2, k - 1 - k // 2), (0, 0)), mode="edge")
        cols = np.stack([np.convolve(padded[:, j], np.ones(k) / k, "valid") for j in range(cols.shape[1])], 1)
    track = ControlTrack(t, cols[:, :N_MUSCLES], cols[:, N_MUSCLES], total)
    mouth = MouthTrack(
        t, cols[:, N_MUSCLES + 1] * FACE, cols[:, N_MUSCLES + 2] * FACE, cols[:, N_MUSCLES + 3] * FACE,
        FACE, 0.01 * FACE, FACE,
    )
    return LipSyncResult(track, mouth, sound, total if duration is None else duration)


def standard():
    """Silence, a closure, an open vowel, a rounded vowel, silence: 2.5 s."""
    return build([(0.5, SILENCE), (0.3, CLOSURE), (0.5, OPEN), (0.5, ROUNDED), (0.7, SILENCE)])


def random_result(seed=0, seconds=4.0):
    """A jittery lip state (random walks) to stress the timing rules."""
    rng = np.random.default_rng(seed)
    fps = 100
    n = int(seconds * fps) + 1
    t = np.arange(n) / fps
    walk = lambda scale: np.cumsum(rng.normal(0, scale, n))  # noqa: E731
    gap = np.clip(0.15 + walk(0.03), 0, 0.5)
    width = np.clip(1.0 + walk(0.02), 0.7, 1.2)
    prot = np.clip(walk(0.01), 0, 0.2)
    c = np.clip(rng.uniform(0, 0.6, (n, N_MUSCLES)) * (rng.uniform(0, 1, n) > 0.2)[:, None], 0, 1)
    jaw = np.clip(gap * 50, 0, 25)
    track = ControlTrack(t, c, jaw, seconds + 0.003)
    mouth = MouthTrack(t, gap * FACE, width * FACE, prot * FACE, FACE, 0.5, FACE)
    return LipSyncResult(track, mouth, "noise.wav")


def value_at(cues, time):
    return next(c.value for c in cues if c.start <= time < c.end)


def check_tiling(cues, duration):
    end_cs = int(np.floor(duration * 100 + 1e-6))
    assert cues[0].start == 0.0
    assert round(cues[-1].end * 100) == end_cs
    for a, b in zip(cues, cues[1:], strict=False):
        assert a.end == b.start
        assert a.value != b.value
    for c in cues:
        assert abs(c.start * 100 - round(c.start * 100)) < 1e-9
        assert c.end > c.start
    if len(cues) > 1:
        assert min(round((c.end - c.start) * 100) for c in cues) >= 7


# --- cues from the lip state ------------------------------------------------------------


def test_cues_follow_the_lip_state():
    cues = mouth_cues(standard())
    assert value_at(cues, 0.25) == "X"  # silence: the face at rest
    assert value_at(cues, 0.65) == "A"  # lips closed while speaking
    assert value_at(cues, 1.05) == "D"  # wide open vowel
    assert value_at(cues, 1.55) == "F"  # puckered, rounded vowel
    assert value_at(cues, 2.40) == "X"
    assert [c.value for c in cues][:4] == ["X", "A", "D", "F"]
    check_tiling(cues, 2.5)


@pytest.mark.parametrize(
    "state, shape",
    [(SLIGHT, "B"), (MID, "C"), (OPEN, "D"), (FV, "G"), (SPREAD_OPEN, "H"), (ROUNDED, "F")],
)
def test_each_shape_from_its_lip_posture(state, shape):
    cues = mouth_cues(build([(0.3, SILENCE), (0.4, state), (0.3, SILENCE)]))
    assert value_at(cues, 0.5) == shape


def test_a_short_closure_between_open_vowels_keeps_its_a():
    """A 30-40 ms p between vowels that the mouth closes to within 15 % of its opening is an A,
    lengthened to Rhubarb's 7 cs at the cost of its short neighbours."""
    near = ({}, 0.3, 0.045, 1.0, 0.0)  # opening 0.035 face sizes: 10 % of the open vowel's
    for dip in (0.03, 0.04):
        result = build([(0.3, SILENCE), (0.06, OPEN), (dip, near), (0.06, MID), (0.3, OPEN),
                        (0.3, SILENCE)], ramp=0.0)
        cues = mouth_cues(result)
        check_tiling(cues, result.duration)
        assert "A" in [c.value for c in cues[1:-1]], cues


def test_closures_are_read_against_the_rest_gap():
    """A mesh whose lips part at rest (gap 0.12) closes for p/b/m when it returns to that gap."""
    closed = ({"orbicularis_oris": 0.2}, 0.5, 0.12, 1.0, 0.0)
    segments = [(0.3, ({}, 0.0, 0.12, 1.0, 0.0)), (0.3, OPEN), (0.2, closed),
                (0.3, OPEN), (0.3, ({}, 0.0, 0.12, 1.0, 0.0))]
    result = build(segments)
    mouth = dataclasses.replace(result.mouth, rest_lip_gap=0.12 * FACE)
    cues = mouth_cues(dataclasses.replace(result, mouth=mouth))
    assert value_at(cues, 0.7) == "A"
    assert value_at(cues, 0.5) in ("C", "D")  # opened 0.23 face sizes beyond the rest gap


def test_slightly_rounded_open_mouth_is_e():
    e_state = ({"orbicularis_oris": 0.5}, 8.0, 0.2, 0.88, 0.03)
    cues = mouth_cues(build([(0.3, SILENCE), (0.4, e_state), (0.3, SILENCE)]))
    assert value_at(cues, 0.5) == "E"


@pytest.mark.parametrize("extended", ["", "G", "H", "X", "GH", "GX", "HX", "GHX", "xg"])
def test_extended_shape_subsets_are_respected(extended):
    result = build(
        [(0.3, SILENCE), (0.3, FV), (0.3, SPREAD_OPEN), (0.3, CLOSURE), (0.3, OPEN), (0.4, SILENCE)]
    )
    cues = mouth_cues(result, extended)
    allowed = set("ABCDEF") | set(extended.upper())
    assert {c.value for c in cues} <= allowed
    check_tiling(cues, result.duration)
    # fallbacks are Rhubarb's basic shapes: G -> A, H -> C, X -> A
    assert value_at(cues, 0.45) == ("G" if "G" in extended.upper() else "A")
    assert value_at(cues, 0.75) == ("H" if "H" in extended.upper() else "C")
    assert value_at(cues, 0.15) == ("X" if "X" in extended.upper() else "A")
    tsv = get_writer("rhubarb-tsv", extended_shapes=extended).render(result)
    assert tsv.splitlines()[-1].split("\t")[1] == ("X" if "X" in extended.upper() else "A")


def test_bad_extended_shapes_are_refused():
    with pytest.raises(LipmotionError, match="GHX"):
        mouth_cues(standard(), "GQ")
    with pytest.raises(LipmotionError):
        get_writer("rhubarb-json", extended_shapes="A")


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_cues_tile_the_duration_without_flicker(seed):
    result = random_result(seed)
    cues = mouth_cues(result)
    check_tiling(cues, result.duration)
    assert round(cues[-1].end, 2) == 4.0  # 4.003 s truncated to a centisecond


def test_hysteresis_holds_a_shape_at_a_boundary():
    # the lip gap hovers +-0.005 around the B|C boundary (0.12), 15 cs each side
    t = np.arange(201) / 100
    gap = 0.12 + 0.005 * np.sign(np.sin(2 * np.pi * t / 0.3 + 0.1))
    track = ControlTrack(t, np.full((t.size, N_MUSCLES), 0.3), np.full(t.size, 5.0), 2.0)
    mouth = MouthTrack(t, gap * FACE, np.full(t.size, FACE), np.zeros(t.size), FACE, 0.5, FACE)
    cues = mouth_cues(LipSyncResult(track, mouth, "x.wav"))
    assert len(cues) == 1


def test_a_short_closure_is_kept_and_lengthened():
    result = build([(0.4, OPEN), (0.04, CLOSURE), (0.4, OPEN)], ramp=0)
    cues = mouth_cues(result)
    closures = [c for c in cues if c.value == "A"]
    assert len(closures) == 1
    assert round((closures[0].end - closures[0].start) * 100) == 7
    assert closures[0].start < 0.40  # lengthened to the left: anticipation


def test_pauses_show_the_face_at_rest():
    short = mouth_cues(build([(0.4, OPEN), (0.08, SILENCE), (0.4, OPEN)], ramp=0))
    # < 12 cs of rest inside speech is no pause but the lips meeting (a stop, a p/b/m): the mesh
    # closes them, so the cues do
    assert [c.value for c in short] == ["D", "A", "D"]
    # a longer rest is X, however short: the face is at rest there (Rhubarb, which guesses the
    # mouth, would hold or relax it), and without X it is A, the closed mouth
    for seconds in (0.25, 0.5):
        pause = build([(0.4, OPEN), (seconds, SILENCE), (0.4, OPEN)], ramp=0)
        assert [c.value for c in mouth_cues(pause)] == ["D", "X", "D"]
        assert [c.value for c in mouth_cues(pause, extended_shapes="GH")] == ["D", "A", "D"]


def test_a_one_centisecond_closure_among_short_openings_takes_them():
    """The lips touching for 1 cs between 3-cs openings (BBBABBB) still give a 7-cs A."""
    slight = ({"risorius_left": 0.2, "risorius_right": 0.2}, 3.0, 0.09, 1.0, 0.0)
    touch = ({"risorius_left": 0.2, "risorius_right": 0.2}, 1.0, 0.02, 1.0, 0.0)
    result = build([(0.3, OPEN), (0.03, slight), (0.01, touch), (0.03, slight), (0.3, OPEN)], ramp=0)
    cues = mouth_cues(result)
    check_tiling(cues, result.duration)
    closures = [c for c in cues if c.value == "A"]
    assert len(closures) == 1 and round((closures[0].end - closures[0].start) * 100) == 7


def test_empty_and_tiny_recordings():
    result = build([(0.005, SILENCE)])
    assert mouth_cues(result) == []
    assert get_writer("rhubarb-tsv").render(result) == "0.00\tX\n"
    doc = json.loads(get_writer("rhubarb-json").render(result))
    assert doc["mouthCues"] == [{"start": 0.0, "end": 0.0, "value": "X"}]


def test_cues_need_the_mouth_measures():
    r = standard()
    with pytest.raises(LipmotionError, match="mouth"):
        mouth_cues(LipSyncResult(r.track, None, "x.wav"))


# --- the files, parsed with each format's documented structure ------------------------------

TIME = re.compile(r"^\d+\.\d\d$")


def test_tsv_file(tmp_path):
    result = standard()
    path = export(result, tmp_path / "cues.tsv")
    text = path.read_text()
    assert "\r" not in text and text.endswith("\n")
    rows = list(csv.reader(text.splitlines(), delimiter="\t"))
    cues = mouth_cues(result)
    assert len(rows) == len(cues) + 1
    for row, cue in zip(rows, cues, strict=False):
        assert len(row) == 2 and TIME.match(row[0])
        assert float(row[0]) == cue.start and row[1] == cue.value
    assert rows[-1] == ["2.50", "X"]  # the end of the recording, closed mouth
    assert rows[0][0] == "0.00"


def test_json_file(tmp_path):
    result = standard()
    path = export(result, tmp_path / "cues.json", format="rhubarb-json")
    text = path.read_text()
    doc = json.loads(text)
    assert list(doc) == ["metadata", "mouthCues"]
    assert list(doc["metadata"]) == ["soundFile", "duration"]
    assert doc["metadata"]["soundFile"] == str(Path("speech.wav").absolute())
    assert doc["metadata"]["duration"] == 2.5
    cues = mouth_cues(result)
    assert doc["mouthCues"] == [{"start": c.start, "end": c.end, "value": c.value} for c in cues]
    # Rhubarb's own layout and number format (two decimals)
    assert '    "duration": 2.50\n' in text
    assert text.startswith('{\n  "metadata": {\n    "soundFile": "')
    assert '    { "start": 0.00, "end": ' in text
    assert text.endswith('" }\n  ]\n}\n')


def test_xml_file(tmp_path):
    result = standard()
    path = export(result, tmp_path / "cues.xml")
    text = path.read_text()
    assert text.splitlines()[0] == '<?xml version="1.0" encoding="utf-8"?>'
    root = ET.parse(path).getroot()
    assert root.tag == "rhubarbResult"
    assert [e.tag for e in root] == ["metadata", "mouthCues"]
    assert root.findtext("metadata/soundFile") == str(Path("speech.wav").absolute())
    assert root.findtext("metadata/duration") == "2.50"
    elements = root.findall("mouthCues/mouthCue")
    cues = mouth_cues(result)
    assert len(elements) == len(cues)
    for e, c in zip(elements, cues, strict=True):
        assert TIME.match(e.get("start")) and TIME.match(e.get("end"))
        assert (float(e.get("start")), float(e.get("end")), e.text) == (c.start, c.end, c.value)
    assert '    <mouthCue start="0.00" end="' in text


def test_dat_file(tmp_path):
    result = standard()
    path = export(result, tmp_path / "cues.dat")
    lines = path.read_text().splitlines()
    assert lines[0] == "MohoSwitch1"
    grammar = re.compile(r"^(\d+) ([A-HX])$")
    frames = []
    for line in lines[1:]:
        m = grammar.match(line)
        assert m, line
        frames.append((int(m.group(1)), m.group(2)))
    numbers = [f for f, _ in frames]
    assert numbers[0] == 1 and numbers == sorted(set(numbers))
    cues = mouth_cues(result)
    expected = []
    for c in cues:  # 1-based frames at 24 frames/s; same-frame cues dropped
        f = 1 + int(24 * c.start)
        if not expected or expected[-1][0] != f:
            expected.append((f, c.value))
    assert frames[:-1] == expected
    assert frames[-1] == (1 + int(24 * 2.5), "X")


def test_dat_options_and_bounds(tmp_path):
    result = standard()
    path = export(result, tmp_path / "pb.dat", frame_rate=30, preston_blair=True)
    lines = path.read_text().splitlines()
    names = {"MBP", "etc", "E", "AI", "O", "U", "FV", "L", "rest"}
    assert lines[0] == "MohoSwitch1"
    assert all(re.match(r"^\d+ \S+$", line) and line.split()[1] in names for line in lines[1:])
    assert lines[-1] == f"{1 + int(30 * 2.5)} rest"
    for bad in (12, 120):
        with pytest.raises(LipmotionError, match="between 24 and 100"):
            MohoDatExporter(frame_rate=bad)


def test_escaping_of_the_sound_file(tmp_path):
    name = str(tmp_path / 'say "héllo" <&> ü.wav')
    result = build([(0.3, SILENCE), (0.3, OPEN)], sound=name)
    doc = json.loads(export(result, tmp_path / "a.json", format="rhubarb-json").read_text())
    assert doc["metadata"]["soundFile"] == name
    text = (tmp_path / "a.json").read_text()
    assert text.isascii() and "\\u00e9" in text  # Rhubarb writes non-ASCII as \uXXXX
    root = ET.parse(export(result, tmp_path / "a.xml")).getroot()
    assert root.findtext("metadata/soundFile") == name


# --- registry, choice by suffix, atomic writes ----------------------------------------------


def test_registry_lists_the_formats():
    names = format_names()
    for name in ("rhubarb-tsv", "rhubarb-json", "rhubarb-xml", "moho-dat", "visemes-json",
                 "arkit-csv", "arkit-json"):
        assert name in names and EXPORTERS[name].name == name
    assert get_writer("RHUBARB-TSV").name == "rhubarb-tsv"


def test_unknown_format_lists_the_known_ones(tmp_path):
    with pytest.raises(LipmotionError) as err:
        export(standard(), tmp_path / "x.tsv", format="papagayo")
    for name in format_names():
        assert name in str(err.value)
    assert not (tmp_path / "x.tsv").exists()


def test_unknown_option_is_refused():
    with pytest.raises(LipmotionError, match="fps"):
        get_writer("rhubarb-tsv", fps=30)
    assert get_writer("rhubarb-tsv", fps=None).name == "rhubarb-tsv"  # None = not given


@pytest.mark.parametrize(
    "file_name, fmt",
    [("a.tsv", "rhubarb-tsv"), ("a.xml", "rhubarb-xml"), ("a.dat", "moho-dat"),
     ("a.rhubarb.json", "rhubarb-json"), ("a.visemes.json", "visemes-json"),
     ("a.arkit.json", "arkit-json"), ("a.arkit.csv", "arkit-csv"), ("A.TSV", "rhubarb-tsv"),
     ("a.csv", "track-csv"), ("a.json", "track-json"), ("a.track.csv", "track-csv"), ("A.CSV", "track-csv")],
)
def test_format_for_path(file_name, fmt):
    assert format_for_path(Path("out") / file_name) == fmt


def test_a_suffix_two_formats_claim_alike_is_an_error_that_names_them(monkeypatch):
    class OtherTsv(Exporter):
        name, suffixes = "other-tsv", (".tsv",)

    monkeypatch.setitem(EXPORTERS, "other-tsv", OtherTsv())
    with pytest.raises(LipmotionError, match="rhubarb-tsv, other-tsv"):
        format_for_path("cues.tsv")
    OtherTsv.priority = 1  # the higher priority takes the tie
    assert format_for_path("cues.tsv") == "other-tsv"
    assert format_for_path("cues.rhubarb.tsv") == "rhubarb-tsv"  # a longer suffix still wins


def test_format_for_path_refuses_unknown_suffixes():
    with pytest.raises(LipmotionError, match="format"):
        format_for_path("out.mp3")


def test_a_failing_export_leaves_no_file(tmp_path):
    result = standard()
    no_mouth = LipSyncResult(result.track, None, "x.wav")
    target = tmp_path / "cues.tsv"
    target.write_text("old\n")
    with pytest.raises(LipmotionError):
        export(no_mouth, target)
    assert target.read_text() == "old\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["cues.tsv"]

    class HalfThenFail(Exporter):  # an exporter that writes its file itself, and fails halfway
        name, suffixes = "track-test", (".test",)

        def write(self, result, path):
            with atomic_output(path) as tmp:
                Path(tmp).write_text("Timecode,par")
                raise OSError("disk full")

    with pytest.raises(LipmotionError, match="t.test: cannot write it"):  # a failed write: one line
        HalfThenFail().write(result, tmp_path / "t.test")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["cues.tsv"]


def test_export_into_a_missing_folder_is_a_clear_error(tmp_path):
    with pytest.raises(LipmotionError, match="does not exist"):
        export(standard(), tmp_path / "nope" / "cues.tsv")


def _closest(runs, i):
    def key(j):
        same_kind = rhubarb._kind(runs[j][0]) == rhubarb._kind(runs[i][0])
        return (not same_kind, rhubarb.EFFORT_ORDER[runs[i][0]].index(runs[j][0]), -runs[j][1], j)

    return min((j for j in (i - 1, i + 1) if 0 <= j < len(runs)), key=key)


def _quadratic_remove_short_cues(runs: list[list], min_cs: int, leave_pauses: bool = False) -> list[list]:
    """The timing step as first written (a list scanned again per cue): the oracle."""
    runs = rhubarb._join(runs)
    while len(runs) > 1:
        # an inner pause (X between two shapes) is left to the pause step
        short = [
            i
            for i, r in enumerate(runs)
            if r[1] < min_cs and (not leave_pauses or r[0] != "X" or i in (0, len(runs) - 1))
        ]
        if not short:
            break
        i = min(short, key=lambda k: (runs[k][1], k))
        shape, d = runs[i]
        kind = rhubarb._kind(shape)
        neighbour_kinds = {rhubarb._kind(runs[j][0]) for j in (i - 1, i + 1) if 0 <= j < len(runs)}
        if kind != "idle" and kind not in neighbour_kinds:
            # a closure or an opening of its own: lengthen it if the neighbours can spare time;
            # a lip closure (P B M) takes it whatever they keep, the mouth must show it
            need = min_cs - d
            keep = 0 if kind == "closed" else min_cs
            left_spare = runs[i - 1][1] - keep if i > 0 else 0
            right_spare = runs[i + 1][1] - keep if i + 1 < len(runs) else 0
            take_left = max(0, min(need, rhubarb.MAX_EXTENSION_CS, left_spare))
            take_right = max(0, min(need - take_left, right_spare))
            # a closure grows by what its neighbours have, even short of min_cs (then again)
            if take_left + take_right == need or (kind == "closed" and take_left + take_right):
                if take_left:
                    runs[i - 1][1] -= take_left
                if take_right:
                    runs[i + 1][1] -= take_right
                runs[i][1] += take_left + take_right
                runs = rhubarb._join(runs)
                continue
        j = _closest(runs, i)
        runs[j][1] += d
        del runs[i]
        runs = rhubarb._join(runs)
    return runs


def test_the_timing_step_settles_cues_as_the_list_scan_did():
    """The heap and linked list give exactly the cues of the quadratic list scan they replaced."""
    rng = np.random.default_rng(1)
    for _ in range(800):
        runs = [[str(rng.choice(list("ABCDEFGHX"))), int(rng.integers(1, 15))]
                for _ in range(int(rng.integers(1, 60)))]
        for leave_pauses in (False, True):
            for min_cs in (7, 3):
                expected = _quadratic_remove_short_cues([list(r) for r in runs], min_cs, leave_pauses)
                got = rhubarb._remove_short_cues([list(r) for r in runs], min_cs, leave_pauses)
                assert got == expected, (runs, leave_pauses, min_cs)
