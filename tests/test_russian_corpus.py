"""tools/russian_corpus.py: the phone table, label reading, the sets and (installed) the alignment."""

from __future__ import annotations

import numpy as np
import pytest
import russian_corpus as rc

from lipmotion.audio import ANALYSIS_RATE, Audio, resample
from lipmotion.features import analyze
from lipmotion.mapping.phones import (
    ARPABET,
    ARPABET_DIPHTHONGS,
    arpabet_target,
    frame_targets,
)

#: Every phone of festvox/msu_ru_nsh_phoneset.scm.
MSU_RU_PHONES = ("pau ii yy uu ee oo aa a e i y u ae ay ur p pp b bb t tt d dd k kk g gg c ch f ff "
                 "v vv s ss z zz sh sch zh h hh m mm n nn l ll r rr j").split()

needs_voice = pytest.mark.skipif(not rc.available(), reason=f"{rc.PACKAGE} is not installed")


def test_table_covers_the_phone_set_with_the_lips_right():
    t = rc.MSU_RU_TO_ARPABET
    assert set(t) == set(MSU_RU_PHONES)
    assert set(t.values()) <= set(ARPABET) | set(ARPABET_DIPHTHONGS) | {"sil"}
    assert {k for k, v in t.items() if arpabet_target(v).closure} == {"p", "pp", "b", "bb", "m", "mm"}
    assert {k for k, v in t.items() if arpabet_target(v).pause} == {"pau"}
    # rounded vowels stay rounded, open ones open, soft consonants as hard ones
    assert all(arpabet_target(t[k]).round_start > 0.5 for k in ("uu", "u", "ur", "oo"))
    assert arpabet_target(t["aa"]).open_start == 1.0
    # the second-degree reduced vowel is the schwa, less open than the first-degree [ɐ]
    assert t["ae"] == "AX" and arpabet_target("AX").open_start < arpabet_target(t["a"]).open_start
    assert all(t[k + k[-1]] == t[k] for k in ("p", "b", "t", "d", "m", "n", "l", "r", "v", "s"))


def test_read_lab_contiguous_merged_stretched_and_strict(tmp_path):
    lab = tmp_path / "x.lab"
    lab.write_text("#\n0.10 125 pau\n0.20 125 pau\n0.30 125 mm\n0.45 125 aa\n0.49 125 pau\n")
    ph = rc.read_lab(lab, duration=0.5)
    assert ph == [(0.0, 0.2, "sil"), (0.2, 0.3, "M"), (0.3, 0.45, "AA"), (0.45, 0.5, "sil")]
    lab.write_text("#\n0.10 125 pau\n0.20 125 qq\n")
    with pytest.raises(ValueError, match="qq"):
        rc.read_lab(lab, duration=0.2)


@needs_voice
def test_every_label_maps_and_the_sets_split_by_number():
    for path in (rc.VOICE_DIR / "lab").glob("*.lab"):
        rc.read_lab(path, duration=0.0)  # raises on an unknown phone
    train, dev = rc.utterance_ids("train"), rc.utterance_ids("dev")
    assert not set(train) & set(dev) and len(train) + len(dev) == 620
    assert all(int(s.split("_")[1]) % rc.DEV_EVERY == 0 for s in dev) and len(dev) == 63
    with pytest.raises(ValueError, match="unknown set"):
        rc.utterance_ids("test")


@needs_voice
def test_alignment_pauses_closures_and_timing():
    """p closures dip deep, pauses are quiet, and a 50 ms shift of the phones shows."""
    utts = rc.load_set("dev", limit=8)
    assert len(utts) == 8 and all(u.rate == 16000 for u in utts)
    dips, pause_db, vowel_db, fit = [], [], [], {-5: [], 0: [], 5: []}
    for u in utts:
        assert abs(u.phones[-1][1] - u.samples.size / u.rate) < 1e-9
        f = analyze(Audio(resample(u.samples, u.rate, ANALYSIS_RATE), ANALYSIS_RATE))
        e = f.energy_db
        ph = u.phones
        for i in range(1, len(ph) - 1):
            s, end, lab = ph[i]
            m = (f.times >= s) & (f.times < end)
            if not m.any():
                continue
            if lab == "sil" and end - s > 0.15:
                pause_db.append(np.median(e[m]))
            elif arpabet_target(lab).vowel:
                vowel_db.append(np.median(e[m]))
            if lab == "P" and ph[i - 1][2] != "sil" and ph[i + 1][2] != "sil":
                around = [np.max(e[(f.times >= a) & (f.times < b)], initial=-150.0)
                          for a, b, _ in (ph[i - 1], ph[i + 1])]
                dips.append(max(around) - np.min(e[m]))
        # within speech, the energy follows the openness the phones give, best unshifted
        for shift in fit:
            tg = frame_targets(ph, f.times + shift / 100, labels="arpabet")
            fit[shift].append(np.corrcoef(e[~tg.pause], tg.openness[~tg.pause])[0, 1])
    assert len(dips) >= 5 and np.median(dips) > 25.0
    assert np.median(vowel_db) - np.median(pause_db) > 30.0
    assert np.mean(fit[0]) > max(np.mean(fit[-5]), np.mean(fit[5])) + 0.05
