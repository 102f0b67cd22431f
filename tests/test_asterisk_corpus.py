"""tools/asterisk_corpus.py: Asterisk's English prompts, force-aligned by pocketsphinx."""

from __future__ import annotations

import asterisk_corpus as ac
import numpy as np
import pytest

from lipmotion.mapping.phones import frame_targets
from lipmotion.train.corpus import CorpusAligner, spelt_words

needs_prompts = pytest.mark.skipif(
    not ac.available(),
    reason="needs apt-get install asterisk-core-sounds-en-g722 asterisk-core-sounds-en "
           "and pip install pocketsphinx (.ci/run installs them)")


def test_spelt_words_normalise_the_transcript():
    assert spelt_words("Please enter your agent-number, followed by pound.") == [
        "please", "enter", "your", "agent", "number", "followed", "by", "pound"]
    assert spelt_words("[this prompt is a beep]") is None
    # digits and symbols are said as words the transcript does not spell: left out, not dropped
    assert spelt_words("Press 9 for more entries.") is None
    assert spelt_words("press * to toggle pause, press # to enter a new dictation filename") is None
    assert spelt_words("(10 seconds of silence)") is None


def test_missing_packages_are_named(monkeypatch, tmp_path):
    monkeypatch.setattr(ac, "SOUNDS_DIR", tmp_path / "missing")
    with pytest.raises(RuntimeError, match="asterisk-core-sounds-en-g722"):
        ac.load_set(limit=1)


@needs_prompts
def test_a_prompt_is_aligned_to_its_phones():
    text = ac.transcripts()["agent-pass"]
    assert text.startswith("Please enter your password")
    x = ac.decode("agent-pass")
    phones = CorpusAligner().align(x, spelt_words(text))
    assert phones is not None
    # contiguous from 0 to the end of the audio
    assert phones[0][0] == 0.0 and phones[-1][1] == pytest.approx(x.size / ac.RATE)
    assert all(a[1] == b[0] for a, b in zip(phones, phones[1:], strict=False))
    labels = [lab for _, _, lab in phones if lab != "sil"]
    assert labels[:5] == ["P", "L", "IY", "Z", "EH"]  # "please en..."
    # every label is one the phone table knows; the vowels are open targets
    times = np.arange(0, x.size / ac.RATE, 0.01)
    tg = frame_targets(phones, times, labels="arpabet")
    assert tg.vowel.any() and tg.closure.any()
    # the alignment fits the sound: the vowels are far louder than the p/b/t/d/k/g segments
    level = 10 * np.log10(np.mean(x[: x.size // 160 * 160].reshape(-1, 160) ** 2, axis=1) + 1e-12)

    def median_level(which):
        return np.median([np.median(level[int(s * 100): max(int(e * 100), int(s * 100) + 1)])
                          for s, e, lab in phones if lab in which])

    assert median_level({"IY", "EH", "AH", "UW", "ER", "AO", "AA"}) > median_level(set("PBTDKG")) + 10


@needs_prompts
def test_unknown_words_are_refused():
    assert CorpusAligner().align(ac.decode("agent-pass"), ["please", "zzqxv"]) is None


@needs_prompts
def test_the_corpus_aligner_differs_from_the_transcript_one_only_at_the_end():
    """PocketsphinxAligner.align (transcript mode) ends on a pause of the last 5-16 ms where the
    corpus aligner stretches the last phone to the end: the reason this set keeps its own."""
    from lipmotion.transcript.align import PocketsphinxAligner

    x = ac.decode("agent-pass")
    words = spelt_words(ac.transcripts()["agent-pass"])
    ours = CorpusAligner().align(x, words)
    theirs = PocketsphinxAligner().align(x, words).phones
    assert theirs[:len(ours) - 1] == ours[:-1] and len(theirs) == len(ours) + 1
    assert theirs[-2][:2] == (ours[-1][0], theirs[-1][0]) and theirs[-1][2] == "sil"
    assert theirs[-1][1] == ours[-1][1] == pytest.approx(x.size / ac.RATE)
    assert 0 < theirs[-1][1] - theirs[-1][0] <= 0.02
