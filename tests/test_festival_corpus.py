"""tools/festival_corpus.py: phone tables, segment handling, and (with festival) the alignment."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest
from scipy.signal import butter, sosfiltfilt

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tools"))

import espeak_corpus  # noqa: E402
import festival_corpus as fc  # noqa: E402

from lipmotion.mapping.phones import ARPABET, ARPABET_DIPHTHONGS, arpabet_target  # noqa: E402

VALID = set(ARPABET) | set(ARPABET_DIPHTHONGS)

#: Every phone of festival's radio (lib/radio_phones.scm) and IFM italian phone sets.
RADIO_PHONES = ("aa ae ah ao aw ax axr ay b ch d dh dx eh el em en er ey f g hh hv ih iy jh k l "
                "m n nx ng ow oy p r s sh t th uh uw v w y z zh pau h# brth").split()
ITALIAN_PHONES = ("i e E a o O u i1 e1 E1 a1 o1 O1 u1 j w p t k b d g f s S v z Z ts tS dz dZ "
                  "m n J ng nf l L r #").split()


def test_tables_cover_the_phone_sets_with_valid_arpabet():
    assert set(fc.RADIO_TO_ARPABET) == set(RADIO_PHONES)
    assert set(fc.ITALIAN_TO_ARPABET) == set(ITALIAN_PHONES)
    for table in (fc.RADIO_TO_ARPABET, fc.ITALIAN_TO_ARPABET):
        assert set(table.values()) <= VALID
    # the lips: closures only on the bilabials, pauses only on the silences
    for table in (fc.RADIO_TO_ARPABET, fc.ITALIAN_TO_ARPABET):
        closing = {k for k, v in table.items() if arpabet_target(v).closure}
        assert closing <= {"p", "b", "m", "em"}
        assert {k for k, v in table.items() if arpabet_target(v).pause} <= {"pau", "h#", "brth", "#"}
    assert fc.ITALIAN_TO_ARPABET["nf"] != "M"  # labiodental, no lip closure


def test_segments_to_phones_contiguous_clipped_and_strict():
    ends = [(0.2, "pau"), (0.3, "m"), (0.5, "aa"), (0.5, "p"), (0.7, "pau"), (0.75, "h#"),
            (0.9, "uw"), (1.3, "pau")]
    ph = fc.segments_to_phones(ends, 1.0, "kal")
    assert ph[0][0] == 0.0 and ph[-1][1] == 1.0
    assert all(a[1] == b[0] for a, b in zip(ph, ph[1:], strict=False))
    assert [lab for _, _, lab in ph] == ["sil", "M", "AA", "sil", "UW", "sil"]  # empty p dropped
    assert ph[3] == (0.5, 0.75, "sil")
    geminate = fc.segments_to_phones([(0.1, "#"), (0.2, "a"), (0.3, "p"), (0.4, "p"), (0.5, "a1")],
                                     0.5, "pc")
    assert geminate == [(0.0, 0.1, "sil"), (0.1, 0.2, "AA"), (0.2, 0.4, "P"), (0.4, 0.5, "AA")]
    assert fc.segments_to_phones([(0.4, "aa")], 1.0, "kal")[-1] == (0.4, 1.0, "sil")
    with pytest.raises(ValueError, match="not in its table"):
        fc.segments_to_phones([(0.2, "pau"), (0.3, "q")], 1.0, "kal")


def test_corpus_uses_only_training_texts():
    test_texts = {t for texts in espeak_corpus.TEST_TEXTS.values() for t in texts}
    for which in ("train", "train-it"):
        reqs = fc.corpus(which)
        assert len({r.name for r in reqs}) == len(reqs)
        assert not {r.text for r in reqs} & test_texts
        assert len({(r.stretch, r.f0_scale) for r in reqs}) > 4  # rate and pitch vary
    assert set(espeak_corpus.TRAIN_TEXTS["en-us"]) <= {r.text for r in fc.corpus("train")}
    with pytest.raises(ValueError):
        fc.corpus("test")


INSTALLED = fc.installed_voices()
needs_festival = pytest.mark.skipif(not {"kal", "ked"} <= set(INSTALLED),
                                    reason="festival with festvox-kallpc16k/kdlpc16k not installed")

EN_TEXT = "Bob may pop a big bubble, mommy. Pam, keep the map, Emma!"
IT_TEXT = "Il babbo mangia la pappa, e la mamma beve. Poi, Bruno compra un pomodoro!"


def _db(x, rate, times):
    """Energy (dB re the 95th percentile) of 10-ms windows centred on ``times``."""
    h = rate // 200
    idx = np.clip((np.asarray(times) * rate).astype(int), h, x.size - h)
    e = np.array([np.mean(x[i - h: i + h] ** 2) for i in idx]) + 1e-12
    db = 10 * np.log10(e)
    return db - np.percentile(db, 95)


def _f0(x, rate):
    """Median autocorrelation pitch of the loud 50-ms frames, Hz."""
    out = []
    n = int(0.05 * rate)
    peak = np.max(np.abs(x))
    for i in range(0, x.size - n, n // 2):
        fr = x[i: i + n] - np.mean(x[i: i + n])
        if np.sqrt(np.mean(fr ** 2)) < 0.1 * peak:
            continue
        ac = np.correlate(fr, fr, "full")[n - 1:]
        lo, hi = rate // 400, rate // 60
        k = lo + int(np.argmax(ac[lo:hi]))
        if ac[k] > 0.4 * ac[0]:
            out.append(rate / k)
    return float(np.median(out))


@pytest.mark.parametrize("request_", [
    fc.Request("kal", "kal", EN_TEXT), fc.Request("ked_slow_high", "ked", EN_TEXT, 1.3, 1.25),
    fc.Request("kal_fast", "kal", EN_TEXT, 0.85, 0.9),
    fc.Request("pc", "pc", IT_TEXT, 1.15, 1.5), fc.Request("lp", "lp", IT_TEXT, 0.9, 0.85),
], ids=lambda r: r.name)
def test_alignment_pauses_closures_and_length(request_):
    """Festival's segment times match the audio: quiet pauses, a dip on every p/b/m."""
    if request_.voice not in INSTALLED:
        pytest.skip(f"festival voice {request_.voice} ({fc.VOICES[request_.voice].package}) "
                    "not installed")
    for rq, (x, rate, ph) in zip([request_], fc.synthesize([request_]), strict=True):
        assert x.dtype == np.float32 and rate == 16000 and np.max(np.abs(x)) <= 1.0
        assert ph[0][0] == 0.0 and abs(ph[-1][1] - x.size / rate) < 1e-9
        assert all(a[1] == b[0] for a, b in zip(ph, ph[1:], strict=False))
        t = np.arange(0.005, x.size / rate, 0.01)
        db = _db(x, rate, t)
        hi = _db(sosfiltfilt(butter(4, [1000, 4000], "bandpass", fs=rate, output="sos"), x), rate, t)

        def mid(s, e, db=db, t=t):
            return db[(t >= s + 0.25 * (e - s)) & (t <= e - 0.25 * (e - s))]

        vowels = [np.median(mid(s, e)) for s, e, lab in ph if arpabet_target(lab).vowel]
        inner_sil = [np.median(mid(s, e)) for s, e, lab in ph[1:-1] if lab == "sil" and e - s > 0.08]
        assert len(inner_sil) >= 2, ph  # the comma and the full stop
        assert max(inner_sil) < np.median(vowels) - 30.0
        stops, nasal_drops = 0, []
        for k in range(1, len(ph) - 1):
            s, e, lab = ph[k]
            before, after = ph[k - 1], ph[k + 1]
            if lab not in ("P", "B", "M") or not (arpabet_target(before[2]).vowel
                                                   and arpabet_target(after[2]).vowel):
                continue
            if lab == "M":  # the murmur is weak above 1 kHz, the louder vowel is not
                hi_v = max(np.median(mid(*before[:2], db=hi)), np.median(mid(*after[:2], db=hi)))
                nasal_drops.append(hi_v - np.median(mid(s, e, db=hi)))
                continue
            # a stop: its middle is far below the louder vowel's, its quietest frame inside it
            stops += 1
            loud_v = max(np.median(mid(*before[:2])), np.median(mid(*after[:2])))
            # (a voiced b keeps a murmur: Italian b is fully voiced)
            assert loud_v - np.median(mid(s, e)) > (15.0 if lab == "P" else 8.0), (rq.name, s, lab)
            around = (t >= before[0]) & (t < after[1])
            inside = (t >= s - 0.02) & (t <= e + 0.02)
            assert np.min(db[inside]) <= np.min(db[around]) + 1e-9, (rq.name, s, lab)
        assert stops >= 4 and len(nasal_drops) >= 2
        assert np.median(nasal_drops) > 6.0, nasal_drops


@needs_festival
def test_rate_and_pitch_controls():
    text = "My mother made a bowl of warm plum soup."
    reqs = [fc.Request("n", "kal", text), fc.Request("slow", "kal", text, 1.4),
            fc.Request("high", "kal", text, 1.0, 1.5)]
    (x0, r, p0), (x1, _, p1), (x2, _, _) = fc.synthesize(reqs)
    speech = [sum(e - s for s, e, lab in p if lab != "sil") for p in (p0, p1)]
    assert 1.25 < speech[1] / speech[0] < 1.55
    assert 1.35 < _f0(x2, r) / _f0(x0, r) < 1.65


@needs_festival
def test_synthesize_set_shape():
    utts = fc.synthesize_set("train")
    assert len(utts) == len(fc.corpus("train"))
    seconds = sum(u.samples.size / u.rate for u in utts)
    assert seconds > 300
    for u in utts:
        assert isinstance(u, espeak_corpus.Utterance) and u.samples.dtype == np.float32
        ph = u.phones
        assert ph[0][:1] == (0.0,) and ph[0][1] >= espeak_corpus.PAD_BEFORE_S and ph[0][2] == "sil"
        assert abs(ph[-1][1] - u.samples.size / u.rate) < 1e-9 and ph[-1][2] == "sil"
        assert all(a[1] == b[0] and a[0] < a[1] for a, b in zip(ph, ph[1:], strict=False))
        assert {lab for _, _, lab in ph} <= VALID | {"sil"}
