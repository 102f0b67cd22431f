"""`lipmotion analyze -f FORMAT`: every exporter through the real command line."""

from __future__ import annotations

import csv
import json
import xml.etree.ElementTree as ET

import pytest

from lipmotion.audio import sample_path
from lipmotion.export.arkit import LIVE_LINK_FACE_HEADER

from .test_cli import assert_one_line_error, assert_usage_error, run

RHUBARB_SHAPES = set("ABCDEFGHX")


@pytest.fixture(scope="module")
def outputs(tmp_path_factory):
    """Every format written once from the bundled sample."""
    folder = tmp_path_factory.mktemp("formats")
    files = {}
    for fmt, name in [("rhubarb-tsv", "cues.tsv"), ("rhubarb-json", "cues.rhubarb.json"),
                      ("rhubarb-xml", "cues.xml"), ("moho-dat", "cues.dat"),
                      ("visemes-json", "v.visemes.json"), ("arkit-csv", "face.arkit.csv"),
                      ("arkit-json", "face.arkit.json")]:
        path = folder / name
        proc = run("analyze", sample_path(), "-f", fmt, "-o", path)
        assert proc.returncode == 0, proc.stderr
        files[fmt] = path
    return files


def test_rhubarb_tsv_tiles_the_clip(outputs):
    rows = [ln.split("\t") for ln in outputs["rhubarb-tsv"].read_text().splitlines()]
    starts = [float(r[0]) for r in rows]
    assert starts[0] == 0.0 and starts == sorted(starts)
    assert {r[1] for r in rows} <= RHUBARB_SHAPES
    assert {"A", "C", "X"} <= {r[1] for r in rows}  # closures, open vowels, silence
    assert rows[-1][1] == "X"


def test_rhubarb_json_and_xml_agree(outputs):
    doc = json.loads(outputs["rhubarb-json"].read_text())
    cues = doc["mouthCues"]
    assert doc["metadata"]["duration"] > 8
    assert all(c["end"] > c["start"] for c in cues)
    assert all(a["end"] == b["start"] for a, b in zip(cues, cues[1:], strict=False))
    root = ET.parse(outputs["rhubarb-xml"]).getroot()
    assert root.tag == "rhubarbResult"
    xml_cues = root.find("mouthCues").findall("mouthCue")
    assert [c.text for c in xml_cues] == [c["value"] for c in cues]


def test_moho_dat(outputs):
    lines = outputs["moho-dat"].read_text().splitlines()
    assert lines[0] == "MohoSwitch1"
    frames = [int(ln.split()[0]) for ln in lines[1:]]
    assert frames[0] == 1 and frames == sorted(frames)


def test_visemes_and_arkit(outputs):
    vis = json.loads(outputs["visemes-json"].read_text())
    assert len(vis["visemes"]) == 15
    with open(outputs["arkit-csv"], newline="") as fh:
        rows = list(csv.reader(fh))
    assert rows[0] == list(LIVE_LINK_FACE_HEADER)
    assert all(len(r) == len(LIVE_LINK_FACE_HEADER) for r in rows[1:])
    jaw = rows[0].index("JawOpen")
    assert max(float(r[jaw]) for r in rows[1:]) > 0.2  # the speech opened the jaw
    arkit = json.loads(outputs["arkit-json"].read_text())
    assert "jawOpen" in json.dumps(arkit)


@pytest.mark.parametrize("shapes,absent", [("", set("GHX")), ("X", set("GH"))])
def test_extended_shapes(tmp_path, shapes, absent):
    out = tmp_path / "c.tsv"
    proc = run("analyze", sample_path(), "-f", "rhubarb-tsv", "--extended-shapes", shapes, "-o", out)
    assert proc.returncode == 0, proc.stderr
    used = {ln.split("\t")[1] for ln in out.read_text().splitlines()}
    assert not used & absent


@pytest.mark.parametrize("args,needle", [
    (["-f", "arkit-csv", "--extended-shapes", "GH"], "applies to the Rhubarb formats"),
    (["-f", "rhubarb-tsv", "--extended-shapes", "Q"], "extended mouth shape"),
])
def test_bad_format_options(tmp_path, args, needle):
    out = tmp_path / "out.txt"
    assert_one_line_error(run("analyze", sample_path(), *args, "-o", out), needle)
    assert not out.exists()


def test_an_unknown_format_is_a_usage_error(tmp_path):
    out = tmp_path / "out.txt"
    assert_usage_error(run("analyze", sample_path(), "-f", "nope", "-o", out), "nope")
    assert not out.exists()


def test_track_csv_is_what_csv_writer_writes_for_its_rows(tmp_path, monkeypatch):
    """The track CSV, formatted a block at a time, is byte for byte what a csv.writer writes
    for its rows (time to 6 decimals, the rest to 6 significant digits, CRLF), longer than a
    block too."""
    import numpy as np

    from lipmotion import lipsync
    from lipmotion.export import track as track_module

    result = lipsync(sample_path())
    names, rows = track_module.track_table(result, 30.0)
    assert rows.shape[0] > 50
    rows = np.vstack([rows, [[1.5, -0.0, 1e-7, 123456789.0] + [0.25] * (len(names) - 4)]])
    want = tmp_path / "want.csv"
    with open(want, "w", encoding="utf-8", newline="") as f:
        w = csv.writer(f)
        w.writerow(names)
        for row in rows:
            w.writerow([f"{row[0]:.6f}", *(f"{v:.6g}" for v in row[1:])])
    monkeypatch.setattr(track_module, "track_table", lambda *_: (names, rows))
    for block in (4096, 7):
        monkeypatch.setattr(track_module, "_CSV_BLOCK", block)
        got = track_module.TrackCsvExporter().write(result, tmp_path / f"got{block}.csv")
        assert got.read_bytes() == want.read_bytes(), block
