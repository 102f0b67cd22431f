"""tools/mbrola_corpus.py and the MBROLA timing fix of tools/espeak_corpus.py."""

from __future__ import annotations

import shutil

import espeak_corpus
import mbrola_corpus as mc
import numpy as np
import pytest

from lipmotion.mapping.phones import espeak_target

needs_us1 = pytest.mark.skipif(
    shutil.which("mbrola") is None or "us1" not in mc.installed(),
    reason="needs Debian's mbrola (contrib) and mbrola-us1 (non-free); .ci/run installs them")


def _onset_s(samples: np.ndarray, rate: int) -> float:
    """Time of the first 10-ms block within 30 dB of the loudest block."""
    n = rate // 100
    blocks = samples[: samples.size // n * n].reshape(-1, n)
    db = 10 * np.log10(np.mean(blocks.astype(np.float64) ** 2, axis=1) + 1e-12)
    return float(np.argmax(db > db.max() - 30.0)) * n / rate


@needs_us1
@pytest.mark.parametrize("text", ["Sam sees a small map.", "My mother made a bowl of warm plum soup."])
def test_mbrola_phones_start_where_the_sound_starts(text):
    # libespeak-ng reports MBROLA phonemes 62 ms late; the first phone must start with the sound
    # (as reported, it would start 40-60 ms after it)
    samples, rate, phones = espeak_corpus.synthesize_fresh(text, voice="mb-us1")
    first = next(p for p in phones if p[2] != "sil")
    assert abs(first[0] - _onset_s(samples, rate)) < 0.03
    assert phones[0][0] == 0.0 and phones[-1][1] == pytest.approx(samples.size / rate)
    assert all(a[1] == b[0] for a, b in zip(phones, phones[1:], strict=False))


@needs_us1
def test_mbrola_lip_closures_are_quiet_and_vowels_loud():
    # on the reported (late) times the p/b segments are louder than the vowels (by 3 dB)
    samples, rate, phones = espeak_corpus.synthesize_fresh(
        "Bob bought a pumpkin pie for mom.", voice="mb-us1")

    def level(lab_ok):
        segs = [samples[int(s * rate): int(e * rate)] for s, e, lab in phones if lab_ok(lab)]
        return 10 * np.log10(np.mean(np.concatenate(segs).astype(np.float64) ** 2))

    closures = level(lambda lab: lab in ("p", "b"))
    vowels = level(lambda lab: lab != "sil" and espeak_target(lab).vowel)
    assert vowels - closures > 5.0


def test_events_that_drift_off_the_mbrola_timeline_are_refused(monkeypatch):
    # two stretches of speech; MBROLA's timeline: phones at 0, 50, 120 ms, then 400, 470 ms
    monkeypatch.setattr(espeak_corpus, "_pho_chunks",
                        lambda *a: [([0, 50, 120], 200), ([400, 470], 560)])
    good = [(62, "s"), (112, "a"), (182, "m"), (262, "_:"), (455, "m"), (525, "a")]
    moved = espeak_corpus._mbrola_event_times(good, "t", "mb-us1", 175, 50)
    assert moved == [(0, "s"), (50, "a"), (120, "m"), (200, "_"), (400, "m"), (470, "a"), (560, "_")]
    drifting = good[:2] + [(150, "m")] + good[3:]
    with pytest.raises(ValueError, match="do not follow"):
        espeak_corpus._mbrola_event_times(drifting, "t", "mb-us1", 175, 50)
    with pytest.raises(ValueError, match="stretches"):
        espeak_corpus._mbrola_event_times(good[:3], "t", "mb-us1", 175, 50)


def test_corpus_keeps_out_the_dev_and_test_languages_and_every_text_is_a_training_text():
    rows = mc.corpus()
    assert len({r[0] for r in rows}) == len(rows)
    voices = {r[1] for r in rows}
    assert voices == {f"mb-{v}" for v in mc.VOICES}
    assert not {"mb-it1", "mb-it2", "mb-it3", "mb-it4", "mb-nl2", "mb-nl3"} & voices
    test_texts = {t for ts in espeak_corpus.TEST_TEXTS.values() for t in ts}
    assert not test_texts & {r[2] for r in rows}
    assert mc.corpus() == rows  # deterministic


def test_missing_voices_are_named_with_the_packages(monkeypatch, tmp_path):
    monkeypatch.setattr(mc, "VOICE_DIR", tmp_path)
    with pytest.raises(RuntimeError, match="apt-get install mbrola .*mbrola-us1 .*contrib and non-free"):
        mc.synthesize_set()
