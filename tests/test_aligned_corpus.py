"""lipmotion.train.corpus: your own aligned speech (TextGrid, .phones, .txt) as training data."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import soundfile as sf

from lipmotion.errors import LipmotionError
from lipmotion.train import corpus as ac


def write_textgrid(path: Path, duration: float, intervals, tier: str = "phones",
                   words: bool = True) -> None:
    from praatio import textgrid

    tg = textgrid.Textgrid()
    if words:
        tg.addTier(textgrid.IntervalTier("words", [(intervals[0][0], intervals[-1][1], "word")],
                                         0.0, duration))
    tg.addTier(textgrid.IntervalTier(tier, intervals, 0.0, duration))
    tg.save(str(path), format="long_textgrid", includeBlankSpaces=True)


def write_wav(path: Path, seconds: float, rate: int = 16000, channels: int = 1) -> None:
    rng = np.random.default_rng(0)
    sf.write(path, 0.1 * rng.standard_normal((int(seconds * rate), channels)), rate)


def test_a_textgrid_phone_tier_becomes_contiguous_arpabet_segments(tmp_path):
    """MFA's output: a words tier and a phones tier with stress digits; a gap is a pause."""
    write_wav(tmp_path / "a.wav", 1.0, channels=2)
    write_textgrid(tmp_path / "a.TextGrid", 1.0,
                   [(0.10, 0.20, "M"), (0.20, 0.35, "AA1"), (0.40, 0.50, "P"), (0.50, 0.60, "sp")])
    (u,) = ac.load_folder(tmp_path)
    assert u.name == "corpus:a" and u.rate == 16000 and u.samples.ndim == 1
    assert [lab for _, _, lab in u.phones] == ["sil", "M", "AA1", "sil", "P", "sil", "sil"]
    starts, ends = np.array([s for s, _, _ in u.phones]), np.array([e for _, e, _ in u.phones])
    assert starts[0] == 0.0 and ends[-1] == pytest.approx(1.0)
    np.testing.assert_allclose(starts[1:], ends[:-1])  # contiguous, gaps filled


def test_phones_files_in_subfolders_and_audio_without_labels(tmp_path):
    (tmp_path / "spk1").mkdir()
    write_wav(tmp_path / "spk1" / "u1.flac", 0.5)
    (tmp_path / "spk1" / "u1.phones").write_text("0.0 0.1 sil\n0.1 0.3 B\n0.3 0.5 IY\n")
    write_wav(tmp_path / "spk1" / "u2.wav", 0.5)  # no alignment beside it
    skipped: list = []
    (u,) = ac.load_folder(tmp_path, skipped=skipped)
    assert u.name == "corpus:spk1/u1" and [lab for _, _, lab in u.phones] == ["sil", "B", "IY"]
    assert [p.name for p, _ in skipped] == ["u2.wav"]


def test_a_phone_map_turns_other_labels_into_arpabet(tmp_path):
    (tmp_path / "map.tsv").write_text("source_set\tsource_label\tarpabet39\n"
                                      "ipa\tɑ\tAA\nipa\tm\tM\nipa\tə\tAX\n")
    phone_map = ac.read_phone_map(tmp_path / "map.tsv")
    assert phone_map == {"ɑ": "AA", "m": "M", "ə": "AX"}
    write_wav(tmp_path / "b.wav", 0.6)
    (tmp_path / "b.phones").write_text("0.0 0.2 m\n0.2 0.4 ɑ\n0.4 0.6 ə\n", encoding="utf-8")
    (u,) = ac.load_folder(tmp_path, phone_map)
    assert [lab for _, _, lab in u.phones] == ["M", "AA", "AX"]


@pytest.mark.parametrize("labels, message", [
    ("0.0 0.2 ʃ\n0.2 0.4 ɑ\n", "not ARPAbet: ɑ ʃ"),   # IPA without a phone map
    ("0.0 0.2 M\n0.2 9.0 AA\n", None),                  # runs past the end: clipped, fine
    ("0.0 0.2 M\n3.0 3.5 AA\n", "after the recording's end"),
    ("0.0 0.3 M\n0.2 0.4 AA\n", "overlap"),
    ("0.0 zero M\n", "expected 'start_s end_s LABEL'"),
])
def test_bad_alignments_name_the_file_and_the_problem(tmp_path, labels, message):
    write_wav(tmp_path / "c.wav", 0.5)
    (tmp_path / "c.phones").write_text(labels, encoding="utf-8")
    if message is None:
        (u,) = ac.load_folder(tmp_path)
        assert u.phones[-1][1] == pytest.approx(0.5)
        return
    with pytest.raises(ac.CorpusError) as err:
        ac.load_folder(tmp_path)
    assert message in str(err.value) and "c.phones" in str(err.value) and "\n" not in str(err.value)


def test_folders_and_phone_maps_that_cannot_be_used(tmp_path):
    with pytest.raises(ac.CorpusError, match="no such folder"):
        ac.load_folder(tmp_path / "missing")
    write_wav(tmp_path / "d.wav", 0.5)
    with pytest.raises(ac.CorpusError, match="no recording with an alignment"):
        ac.load_folder(tmp_path)
    write_textgrid(tmp_path / "d.TextGrid", 0.5, [(0.1, 0.2, "AA")], tier="words", words=False)
    with pytest.raises(ac.CorpusError, match="one interval tier named 'phones'"):
        ac.load_folder(tmp_path)
    (tmp_path / "d.TextGrid").write_text("not a textgrid")
    with pytest.raises(ac.CorpusError, match="not a readable TextGrid"):
        ac.load_folder(tmp_path)
    (tmp_path / "bad.tsv").write_text("ɑ\tAAX\n", encoding="utf-8")
    with pytest.raises(ac.CorpusError, match="not an ARPAbet label"):
        ac.read_phone_map(tmp_path / "bad.tsv")
    with pytest.raises(ac.CorpusError, match="no such phone map"):
        ac.read_phone_map(tmp_path / "none.tsv")


def test_a_speaker_tier_of_a_multi_speaker_textgrid_is_found(tmp_path):
    """MFA names a speaker's tiers '<speaker> - words' and '<speaker> - phones'."""
    write_wav(tmp_path / "e.wav", 0.5)
    write_textgrid(tmp_path / "e.TextGrid", 0.5, [(0.0, 0.25, "W"), (0.25, 0.5, "UW1")],
                   tier="anna - phones", words=False)
    (u,) = ac.load_folder(tmp_path)
    assert [lab for _, _, lab in u.phones] == ["W", "UW1"]


def test_a_transcript_alone_is_aligned_by_pocketsphinx(tmp_path):
    """<utt>.wav + <utt>.txt (MFA's input): English phones; unspelt or unknown words are left
    out with the reason."""
    pytest.importorskip("pocketsphinx")
    import espeak_corpus

    text = "Please enter your password followed by the pound key."
    x, rate, _ = espeak_corpus.synthesize_fresh(text, voice="en-us+m6")
    x = np.concatenate([np.zeros(rate // 3), x, np.zeros(rate // 3)]).astype(np.float32)
    for stem, words in (("a", text), ("b", "Press 9 now."), ("c", "The zorblax quibbled.")):
        sf.write(tmp_path / f"{stem}.wav", x, rate)
        (tmp_path / f"{stem}.txt").write_text(words)
    skipped: list = []
    (u,) = ac.load_folder(tmp_path, skipped=skipped)
    labels = [lab for _, _, lab in u.phones]
    assert labels[0] == "sil" and labels[-1] == "sil" and labels[1:4] == ["P", "L", "IY"]
    assert "K" in labels and "IY" in labels[-3:]
    assert 0.25 < u.phones[1][0] < 0.45  # the first word starts after the 1/3-s lead-in
    assert u.phones[-1][1] == pytest.approx(x.size / rate)
    assert [(p.name, why.split(":")[0]) for p, why in skipped] == [
        ("b.wav", "its transcript has a digit or a symbol, or no words (spell them out)"),
        ("c.wav", "words not in pocketsphinx's dictionary")]


def test_every_format_libsndfile_reads_is_a_recording(tmp_path):
    """FLAC, OGG and AIFF (and the rest libsndfile reads) are read like WAV; headerless raw is not."""
    x = 0.3 * np.sin(2 * np.pi * 200 * np.arange(11025) / 11025)
    for stem, fmt in (("a", "FLAC"), ("b", "OGG"), ("c", "AIFF")):
        sf.write(tmp_path / f"{stem}.{fmt.lower()}", x, 11025, format=fmt)
        (tmp_path / f"{stem}.phones").write_text("0.0 0.2 sil\n0.2 0.8 AA\n0.8 1.0 sil\n")
    utts = ac.load_folder(tmp_path)
    assert sorted(u.name for u in utts) == ["corpus:a", "corpus:b", "corpus:c"]
    assert {".flac", ".ogg", ".aiff", ".wav"} <= ac.audio_suffixes()
    assert ".raw" not in ac.audio_suffixes()


def test_corpus_errors_are_one_line_lipmotion_errors(tmp_path):
    """What the CLI prints as one line: a CorpusError is a LipmotionError, naming the file."""
    write_wav(tmp_path / "f.wav", 0.5)
    (tmp_path / "f.txt").write_bytes("caf\xe9 ol\xe9".encode("latin-1"))  # not UTF-8
    with pytest.raises(LipmotionError, match="f.txt: not UTF-8 text") as err:
        ac.load_folder(tmp_path)
    assert isinstance(err.value, ac.CorpusError) and "\n" not in str(err.value)
