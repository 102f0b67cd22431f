"""tools/festival_corpus.py: phone tables, segment handling, and (with festival) the alignment."""

from __future__ import annotations

import espeak_corpus
import festival_corpus as fc
import numpy as np
import pytest
from scipy.signal import butter, sosfiltfilt

from lipmotion.mapping.phones import (
    ARPABET,
    ARPABET_DIPHTHONGS,
    arpabet_target,
    espeak_target,
)

VALID = set(ARPABET) | set(ARPABET_DIPHTHONGS)

#: Every phone of festival's radio (lib/radio_phones.scm) and IFM italian phone sets.
RADIO_PHONES = ("aa ae ah ao aw ax axr ay b ch d dh dx eh el em en er ey f g hh hv ih iy jh k l "
                "m n nx ng ow oy p r s sh t th uh uw v w y z zh pau h# brth").split()
ITALIAN_PHONES = ("i e E a o O u i1 e1 E1 a1 o1 O1 u1 j w p t k b d g f s S v z Z ts tS dz dZ "
                  "m n J ng nf l L r #").split()
#: festival-czech's czech (czech.scm) and Suopuhe's finnish (finnish_phones.scm) phone sets.
CZECH_PHONES = ("# _ a a: b c c~ ch d d~ dz dz~ e e: f g h i i: j k l m n n* n~ o o: p r r~ r~* "
                "s s~ t t~ u u: v z z~").split()
FINNISH_PHONES = ("a e i o u y @ 7 & a: e: i: o: u: y: @: 7: p t k b d g f T s S h v m n N l L "
                  "r j w p: t: k: b: d: g: f: T: D: s: z: S: Z: h: v: m: n: N: w: l: L: r: j: "
                  "## #").split()
#: festival-hi's hindi (hindi_phones.scm) and festival-ca's upc_catalan-central phone sets.
HINDI_PHONES = ("a aa ih iy uh uw eh ee ay oh oo aw f k g ch T D N th dh n p b m y r l v L R s "
                "sh j h ksh sri x kh gh td tth ddh bh zh @ pau w").split()
CATALAN_PHONES = ("ax a a1 b d e e1 E E1 f g i i1 j J k l L m n o o1 O O1 p r rr s S t u u1 w "
                  "z Z pau _ #").split()
TABLES = {"radio": (fc.RADIO_TO_ARPABET, RADIO_PHONES),
          "italian": (fc.ITALIAN_TO_ARPABET, ITALIAN_PHONES),
          "czech": (fc.CZECH_TO_ARPABET, CZECH_PHONES),
          "finnish": (fc.FINNISH_TO_ARPABET, FINNISH_PHONES),
          "hindi": (fc.HINDI_TO_ARPABET, HINDI_PHONES),
          "catalan": (fc.CATALAN_TO_ARPABET, CATALAN_PHONES)}
#: Silences beyond the common names: Catalan's featureless ``_`` (Czech ``_`` is a glottal stop).
EXTRA_SILENCES = {"catalan": {"_"}}


@pytest.mark.parametrize("name", list(TABLES))
def test_tables_cover_the_phone_sets_with_valid_arpabet(name):
    table, phones = TABLES[name]
    assert set(table) == set(phones) and len(phones) == len(set(phones))
    assert set(table.values()) <= VALID | {"sil"}
    # the lips: closures only on the bilabials, pauses only on the silences
    closing = {k for k, v in table.items() if arpabet_target(v).closure}
    assert closing == {k for k in table if k.rstrip(":") in ("p", "b", "m", "em", "bh")}
    assert {k for k, v in table.items() if arpabet_target(v).pause} == (
        {k for k in table if k in ("pau", "h#", "brth", "#", "##")} | EXTRA_SILENCES.get(name, set()))


def test_mouth_shape_choices():
    assert fc.ITALIAN_TO_ARPABET["nf"] != "M"  # labiodental, no lip closure
    cs, fi = fc.CZECH_TO_ARPABET, fc.FINNISH_TO_ARPABET
    # Finnish rounded front vowels keep their lip rounding; ä is open, long = short
    assert arpabet_target(fi["y"]).round_start == 1.0 and arpabet_target(fi["y"]).open_start < 0.3
    assert arpabet_target(fi["7"]).round_start > 0.5 and arpabet_target(fi["7"]).vowel
    assert arpabet_target(fi["@"]).open_start >= 0.9 and not arpabet_target(fi["@"]).round_start
    assert all(fi[k] == fi[k[:-1]] for k in fi if k.endswith(":") and k[:-1] in fi)
    assert all(cs[k] == cs[k[:-1]] for k in ("a:", "e:", "o:", "u:"))
    # Czech: the glottal stop is neither a pause nor a closure; r~ (ř) is no bilabial
    for k in ("_", "r~", "r~*", "ch", "h"):
        t = arpabet_target(cs[k])
        assert not (t.pause or t.closure or t.vowel), k


def test_schwas_are_the_mid_central_schwa_not_the_open_mid_ah():
    """Every phone set's schwa is AX (0.40 open, as espeak's @), not AH (0.75, the vowel of cut)."""
    for table, key in ((fc.RADIO_TO_ARPABET, "ax"), (fc.FINNISH_TO_ARPABET, "&"),
                       (fc.CATALAN_TO_ARPABET, "ax")):
        assert table[key] == "AX"
    schwa, ah = arpabet_target("AX"), arpabet_target("AH")
    assert schwa.vowel and schwa.open_start == espeak_target("@").open_start == 0.40
    assert ah.open_start == 0.75 and fc.RADIO_TO_ARPABET["ah"] == "AH"
    # CMUdict's stress marks: AH0 is the schwa, AH1 the full vowel; AXR is ER
    assert arpabet_target("AH0") == schwa and arpabet_target("ah1") == ah
    assert arpabet_target("AXR") == arpabet_target("ER0") == arpabet_target("ER")


def test_hindi_and_catalan_mouth_shapes():
    hi, ca = fc.HINDI_TO_ARPABET, fc.CATALAN_TO_ARPABET
    # aspirated and breathy stops have the lips of the plain ones; dental t/d are stops
    for asp, plain in (("kh", "k"), ("gh", "g"), ("bh", "b"), ("tth", "th"), ("ddh", "dh")):
        assert hi[asp] == hi[plain], asp
    assert (hi["th"], hi["dh"], hi["T"], hi["D"]) == ("T", "D", "T", "D")
    assert not arpabet_target(hi["f"]).closure and not arpabet_target(hi["v"]).closure
    # the back mid vowels and diphthong stay rounded, the inherent a is open, ai is no AY
    for k in ("oh", "oo", "aw", "uh", "uw"):
        assert arpabet_target(hi[k]).round_start > 0.5 and arpabet_target(hi[k]).vowel, k
    assert arpabet_target(hi["a"]).open_start >= 0.7 and hi["ay"] != "AY"
    assert all(ca[k] == ca[k[:-1]] for k in ca if k.endswith("1"))
    assert arpabet_target(ca["O"]).round_start > 0.5 and ca["e"] != ca["E"]


def test_phone_tables_match_festivals_phone_sets():
    """Every phone festival lists for an installed voice's phone set is in its table."""
    if not INSTALLED:
        pytest.skip("festival or its voices not installed")
    for voice, phones in fc.phone_sets(INSTALLED).items():
        assert set(phones) == set(fc.VOICES[voice].table), voice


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
    for which in ("train", "train-it", "train-more", "train-hi-ca"):
        reqs = fc.corpus(which)
        assert len({r.name for r in reqs}) == len(reqs)
        assert not {r.text for r in reqs} & test_texts
        assert len({(r.stretch, r.f0_scale) for r in reqs}) > 4  # rate and pitch vary
        for r in reqs:  # every text can be given to its voice
            r.text.encode(fc.VOICES[r.voice].encoding)
            high = fc.VOICES[r.voice].f0_hz > fc.HIGH_F0_HZ
            assert r.f0_scale in (fc.F0_SCALES_HIGH if high else fc.F0_SCALES)
    assert set(espeak_corpus.TRAIN_TEXTS["en-us"]) <= {r.text for r in fc.corpus("train")}
    more = fc.corpus("train-more")
    assert {r.text for r in more} == set(fc.CZECH_TEXTS) | set(fc.FINNISH_TEXTS)
    assert {r.voice for r in more} == set(fc.CS_VOICES) | set(fc.FI_VOICES)
    assert all(fc.VOICES[r.voice].language == ("cs" if r.text in fc.CZECH_TEXTS else "fi")
               for r in more)
    assert len(more) == fc.PER_TEXT * (len(fc.CZECH_TEXTS) + len(fc.FINNISH_TEXTS))
    assert {r.f0_scale for r in more if r.voice in ("dita", "krb")} <= set(fc.F0_SCALES_HIGH)
    hica = fc.corpus("train-hi-ca")
    assert {r.text for r in hica} == set(fc.HINDI_TEXTS) | set(fc.CATALAN_TEXTS)
    assert all(r.voice == ("nsk" if r.text in fc.HINDI_TEXTS else "ona") for r in hica)
    # ona (HTS) speaks each text once at its own rate and pitch; nsk twice, varied
    ona = [r for r in hica if r.voice == "ona"]
    assert len(ona) == len(fc.CATALAN_TEXTS) and {(r.stretch, r.f0_scale, r.f0_range)
                                                  for r in ona} == {(1.0, 1.0, 1.0)}
    assert len(hica) == fc.PER_TEXT * len(fc.HINDI_TEXTS) + len(fc.CATALAN_TEXTS)
    assert all("\u093c" not in t and "\u0964" not in t for t in fc.HINDI_TEXTS)  # nukta, danda
    with pytest.raises(ValueError):
        fc.corpus("test")


INSTALLED = fc.installed_voices()
needs_festival = pytest.mark.skipif(not {"kal", "ked"} <= set(INSTALLED),
                                    reason="festival with festvox-kallpc16k/kdlpc16k not installed")

EN_TEXT = "Bob may pop a big bubble, mommy. Pam, keep the map, Emma!"
IT_TEXT = "Il babbo mangia la pappa, e la mamma beve. Poi, Bruno compra un pomodoro!"
CS_TEXT = "Pepa pije pivo. Maminka peče. Babička pomáhá a Ema mává!"
FI_TEXT = "Pekka ja Pia ostivat leipää. Äiti paistoi pullaa. Emmi ja Mari menivät kotiin!"
HI_TEXT = "आज्, पापा को बाबू का पानी दो. अम्मा भी मम्मी को आम् देगी."
CA_TEXT = "La Pepa, la mare i la Paula mengen poma. Bon dia, papa!"
#: Sample rates of the voices' diphone databases (festival writes them unchanged).
RATES = {"kal": 16000, "ked": 16000, "pc": 16000, "lp": 16000, "dita": 32000, "krb": 32000,
         "machac": 32000, "ph": 44100, "lj": 22050, "mv": 22050, "nsk": 16000, "ona": 16000}


#: How far (dB) the pauses lie below the vowels, at least (30 unless given): nsk's diphones
#: carry the noise floor of its recordings, about 30 dB below the vowels.
PAUSE_DB = {"nsk": 20.0}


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
    fc.Request("dita", "dita", CS_TEXT, 1.15, 1.1), fc.Request("krb", "krb", CS_TEXT, 0.95, 0.85),
    fc.Request("machac", "machac", CS_TEXT, 0.85, 1.5),
    fc.Request("ph", "ph", CS_TEXT, 1.3, 1.25),
    fc.Request("lj", "lj", FI_TEXT, 1.0, 1.25), fc.Request("mv", "mv", FI_TEXT, 0.85, 0.9),
    fc.Request("nsk", "nsk", HI_TEXT, 1.15, 1.25), fc.Request("nsk_fast", "nsk", HI_TEXT, 0.85, 0.9),
    fc.Request("ona", "ona", CA_TEXT),
], ids=lambda r: r.name)
def test_alignment_pauses_closures_and_length(request_):
    """Festival's segment times match the audio: quiet pauses, a dip on every p/b/m."""
    if request_.voice not in INSTALLED:
        pytest.skip(f"festival voice {request_.voice} ({fc.VOICES[request_.voice].package}) "
                    "not installed")
    for rq, (x, rate, ph) in zip([request_], fc.synthesize([request_]), strict=True):
        _check_alignment(rq, x, rate, ph)


def _check_alignment(rq, x, rate, ph):
    """Festival's segment times match the audio of ``rq``: quiet pauses, a dip on every p/b/m
    between vowels (the middle of a stop far below the vowels, its quietest frame inside it;
    the high band of a nasal below the vowels')."""
    assert x.dtype == np.float32 and rate == RATES[rq.voice] and np.max(np.abs(x)) <= 1.0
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
    assert max(inner_sil) < np.median(vowels) - PAUSE_DB.get(rq.voice, 30.0), (inner_sil, vowels)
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


def _shifted(ph, d, end):
    """``ph`` with every boundary moved by ``d`` seconds (clipped to [0, end])."""
    out = [(0.0 if i == 0 else min(max(s + d, 0.0), end),
            end if i == len(ph) - 1 else min(max(e + d, 0.0), end), lab)
           for i, (s, e, lab) in enumerate(ph)]
    return [p for p in out if p[1] > p[0]]


@pytest.mark.parametrize("request_", [fc.Request("nsk", "nsk", HI_TEXT, 1.3, 0.9),
                                      fc.Request("ona", "ona", CA_TEXT)], ids=lambda r: r.name)
def test_alignment_check_rejects_shifted_phones(request_):
    """The alignment check has teeth: the same audio with its phones 30 or 50 ms early or late
    fails it (the closures no longer line up with the dips)."""
    if request_.voice not in INSTALLED:
        pytest.skip(f"festival voice {request_.voice} ({fc.VOICES[request_.voice].package}) "
                    "not installed")
    ((x, rate, ph),) = fc.synthesize([request_])
    _check_alignment(request_, x, rate, ph)
    for d in (-0.05, -0.03, 0.03, 0.05):
        with pytest.raises(AssertionError):
            _check_alignment(request_, x, rate, _shifted(ph, d, x.size / rate))


def test_hts_voice_rejects_rate_and_pitch_requests():
    """ona (HTS) cannot change its rate or pitch: asking for it is an error, not ignored."""
    if "ona" not in INSTALLED:
        pytest.skip("festvox-ca-ona-hts not installed")
    for rq in (fc.Request("u", "ona", "Bon dia.", 1.2), fc.Request("u", "ona", "Bon dia.", 1.0, 1.25),
               fc.Request("u", "ona", "Bon dia.", 1.0, 1.0, 1.4)):
        with pytest.raises(ValueError, match="HTS"):
            fc.synthesize([rq])


def _f0_track(x, rate):
    """Autocorrelation pitch of every 40-ms frame (hop 20 ms), Hz; NaN where not voiced."""
    n = int(0.04 * rate)
    lo, hi = rate // 500, rate // 50
    peak = np.max(np.abs(x))
    out = []
    for i in range(0, x.size - n, n // 2):
        fr = x[i: i + n] - np.mean(x[i: i + n])
        ac = np.correlate(fr, fr, "full")[n - 1:]
        k = lo + int(np.argmax(ac[lo:hi]))
        voiced = np.sqrt(np.mean(fr ** 2)) > 0.03 * peak and ac[k] > 0.5 * ac[0]
        out.append(rate / k if voiced else np.nan)
    return np.array(out)


@pytest.mark.parametrize(("voice", "text"), [
    ("kal", "My mother made a bowl of warm plum soup."),
    ("dita", "Maminka uvařila polévku a babička pekla buchty."),
    ("lj", "Äiti osti kaupasta maitoa ja leipää."),
    ("mv", "Äiti osti kaupasta maitoa ja leipää."),
    ("nsk", "अम्मा ने भात् और् दाल् बनाई, बाबा रोज् सुबह् दूध् पीते थे."),
])
def test_rate_and_pitch_controls(voice, text):
    """Duration_Stretch and the F0 rescaling work with each language's duration and intonation
    modules (Czech: rule contours; Finnish: Fujisaki targets)."""
    if voice not in INSTALLED:
        pytest.skip(f"festival voice {voice} ({fc.VOICES[voice].package}) not installed")
    # one name: the Czech random pause lengths are drawn alike, the frames line up
    reqs = [fc.Request("u", voice, text), fc.Request("u", voice, text, 1.4),
            fc.Request("u", voice, text, 1.0, 1.5), fc.Request("u", voice, text, 1.0, 0.8)]
    (x0, r, p0), (x1, _, p1), (x2, _, _), (x3, _, _) = fc.synthesize(reqs)
    speech = [sum(e - s for s, e, lab in p if lab != "sil") for p in (p0, p1)]
    assert 1.25 < speech[1] / speech[0] < 1.55
    assert 1.35 < _f0(x2, r) / _f0(x0, r) < 1.65
    f0 = _f0_track(x0, r)
    for x, k in ((x2, 1.5), (x3, 0.8)):  # frame by frame: the whole contour moves
        ratio = _f0_track(x, r) / f0
        assert np.sum(np.isfinite(ratio)) > 10
        assert abs(np.nanmedian(ratio) / k - 1) < 0.03, (voice, k, np.nanmedian(ratio))


def test_czech_randomness_is_seeded_per_utterance():
    """A Czech utterance (random pause lengths) is the same alone and after others."""
    if not {"dita", "ph"} <= set(INSTALLED):
        pytest.skip("festvox-czech-dita/-ph not installed")
    a = fc.Request("fest_cs_dita_00_0", "dita", "Pavel a Bára, bydlí v Brně. Ahoj!")
    b = fc.Request("fest_cs_ph_01_1", "ph", "Pepa, pomáhá tátovi. Mám hlad, dáme si polévku.")
    c = fc.Request("fest_cs_ph_02_1", "ph", b.text)
    (_, _, _), (xb, _, pb), (xc, _, pc) = fc.synthesize([a, b, c])
    ((xb1, _, pb1),) = fc.synthesize([b])
    assert np.array_equal(xb, xb1) and pb == pb1
    assert pb != pc  # another name, another draw of the pause lengths


@pytest.mark.parametrize(("which", "voices", "min_seconds"), [
    ("train", ("kal", "ked"), 300), ("train-more", fc.CS_VOICES + fc.FI_VOICES, 400),
    ("train-hi-ca", fc.HI_VOICES + fc.CA_VOICES, 200)])
def test_synthesize_set_shape(which, voices, min_seconds):
    if not set(voices) <= set(INSTALLED):
        pytest.skip(f"festival voices of {which} not installed")
    utts = fc.synthesize_set(which)
    assert len(utts) == len(fc.corpus(which))
    seconds = sum(u.samples.size / u.rate for u in utts)
    assert seconds > min_seconds
    for u in utts:
        assert isinstance(u, espeak_corpus.Utterance) and u.samples.dtype == np.float32
        ph = u.phones
        assert ph[0][:1] == (0.0,) and ph[0][1] >= espeak_corpus.PAD_BEFORE_S and ph[0][2] == "sil"
        assert abs(ph[-1][1] - u.samples.size / u.rate) < 1e-9 and ph[-1][2] == "sil"
        assert all(a[1] == b[0] and a[0] < a[1] for a, b in zip(ph, ph[1:], strict=False))
        assert {lab for _, _, lab in ph} <= VALID | {"sil"}
        speech = [e - s for s, e, lab in ph if lab != "sil"]
        assert 7.0 < len(speech) / sum(speech) < 20.0, u.name  # phones per second of speech
