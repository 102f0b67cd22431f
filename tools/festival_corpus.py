"""Aligned speech made of recorded human diphones (Festival): audio plus phone timings.

What: the Festival speech synthesizer, run in batch mode, speaks sentences with
its residual-excited LPC *diphone* voices, which concatenate diphones cut from
recordings of real people (the voices' own recordings, resynthesised at the
predicted durations and pitch). Festival knows the exact time of every segment
it synthesises (its ``Segment`` relation): those end times become the phone
alignment, mapped from each voice's phone set to ARPAbet-39 (plus the schwa
``AX``; ``sil`` for pauses) by the explicit tables below (:data:`RADIO_TO_ARPABET`,
:data:`ITALIAN_TO_ARPABET`, :data:`CZECH_TO_ARPABET`, :data:`FINNISH_TO_ARPABET`,
:data:`HINDI_TO_ARPABET`, :data:`CATALAN_TO_ARPABET`: every phone of the voice's phone set,
checked against festival's own list by the tests); an unknown phone is an error, never a guess.

Why: espeak-ng's formant speech (``tools/espeak_corpus.py``) alone trains
a mapping that does much worse on real recordings. Real voices have glottal source, breathiness and
spectra formant synthesis lacks; diphone speech carries the spectra of real
human recordings while keeping exact, synthesizer-known boundaries (unlike a
forced alignment of recordings). It is training material only: nothing here
reads ``../shared/speech`` (the held-out real speech of the benchmark).

Voices (Debian packages; ``apt-get install festival`` plus these). All but ona are
residual-excited LPC diphone voices cut from one person's recordings (UniSyn);
ona is an HTS voice (see below). F0 is the voice's own median at pitch factor 1
(autocorrelation), Hz its sample rate (the audio is written at it; the trainer resamples):

==========  ========================  ========  =============  =====  =====  ==================
voice       package                   language  speaker        F0     Hz     phone set -> table
==========  ========================  ========  =============  =====  =====  ==================
``kal``     ``festvox-kallpc16k``     en (US)   male           104    16000  radio -> RADIO
``ked``     ``festvox-kdlpc16k``      en (US)   male           106    16000  radio -> RADIO
``pc``      ``festvox-itapc16k``      it        male           116    16000  italian -> ITALIAN
``lp``      ``festvox-italp16k``      it        female         208    16000  italian -> ITALIAN
``dita``    ``festvox-czech-dita``    cs        female         216    32000  czech -> CZECH
``krb``     ``festvox-czech-krb``     cs        child (boy)    252    32000  czech -> CZECH
``machac``  ``festvox-czech-machac``  cs        male           74     32000  czech -> CZECH
``ph``      ``festvox-czech-ph``      cs        male           134    44100  czech -> CZECH
``lj``      ``festvox-suopuhe-lj``    fi        female         162    22050  finnish -> FINNISH
``mv``      ``festvox-suopuhe-mv``    fi        male           90     22050  finnish -> FINNISH
``nsk``     ``festvox-hi-nsk``        hi        male (Indian)  130    16000  hindi -> HINDI
``ona``     ``festvox-ca-ona-hts``    ca        female         180    16000  upc_catalan -> CATALAN
==========  ========================  ========  =============  =====  =====  ==================

The Czech voices need ``festival-czech`` (text analysis, phone set; a
dependency of the voice packages), the Finnish ones ``festvox-suopuhe-common``
(likewise), nsk ``festival-hi`` and ona ``festival-ca``. Speakers as their packages'
READMEs state them (krb: "child male"; lj: female, although its ``proclaim_voice``
says male; nsk: an Indian male speaker whose diphones come from IIT Madras's Tamil
database, index ``DON_tamil_NSK``; festvox-mr-nsk and -te-nsk are the same speaker and
database, so not added). (``festvox-rablpc16k``, the British mrpa voice, is not in
Debian bookworm; ``festvox-us-slt-hts`` is deliberately NOT used: it is built from
CMU ARCTIC slt, a speaker of the benchmark's real test set. The MBROLA voices, recorded
diphones too, are spoken through espeak-ng instead: ``tools/mbrola_corpus.py``.) ona is the one HTS voice: statistical parametric speech (mel-cepstrum
and pulse/noise excitation generated from HMMs trained on one woman's recordings), so
vocoded, not real spectra; festival's hts_engine sets the segment times (5-ms frames).
It cannot vary rate or pitch here (:attr:`FestivalVoice.hts`): it speaks each text once.

Licences: Festival and the kal/ked voices are CSTR Edinburgh / CMU
(Black & Lenzo) BSD-like licences ("use and distribute without restriction",
keep the notice; see ``/usr/share/doc/festvox-kallpc16k/copyright``); the
Italian voices (IFM, ISTC-SPFD CNR / ITC-irst) are GPL-2+; festival-czech and
czech-ph (Brailcom) are GPL-2+, the dita, krb and machac voices (Brailcom;
recorded by the Institute of Phonetics, Charles University, Prague) GPL-3+;
the Suopuhe Finnish voices (University of Helsinki / University of Joensuu)
LGPL-2+; festival-hi and nsk (DONLab IIT Madras; C-DAC Mumbai) GPL-2+; the
FestCat ona voice (TALP, Universitat Politècnica de Catalunya) LGPL-2.1+ and
festival-ca LGPL-2.1 and others (``/usr/share/doc/<package>/copyright``).
Generated audio is only used to train the mapping (``tools/train_mapping.py``:
the English *train*, the Czech + Finnish *train-more* and the Hindi + Catalan
*train-hi-ca* sets) and to choose its
settings (the Italian *train-it* set, never trained on, is the dev set); none
of it is shipped.

Variation, deterministic per utterance: speaking rate (``Duration_Stretch``,
:data:`STRETCHES`; honoured by the Czech and Finnish duration modules too) and
pitch (:data:`F0_SCALES`, or :data:`F0_SCALES_HIGH` for the voices above
:data:`HIGH_F0_HZ`: lp, dita, krb; :data:`F0_RANGES`). nsk's own timing at
``Duration_Stretch`` 1 is about 25 % faster than kal/ked's (its voice sets 1.4,
theirs 1.1), so its stretches are multiplied by 1.25 (:attr:`FestivalVoice.stretch`):
12 phones per second of speech at 1, as kal. Pitch is set by
rescaling the voice's predicted F0 targets (the ``Target`` relation), ``f0' =
k * (m + r * (f0 - m))`` with ``m`` the utterance's mean target, in an
``after_analysis_hooks`` function run just before waveform synthesis, after
the voice's own hooks: for kal/ked this is exactly a change of their
``int_lr_params`` ``target_f0_mean`` (x k) and ``target_f0_std`` (x k r), and
it works as well for the voices whose intonation has no such parameters: the
Italian rules, festival-czech's contours and Suopuhe's Fujisaki model all fill
the ``Target`` relation (measured frame by frame, the synthesized pitch moves
by k to within 1 % for every voice). festival-czech draws random pause lengths
and contours: festival's generator is reseeded from the utterance name, so an
utterance is the same alone or within a set. Then
:func:`espeak_corpus.recording_conditions` (pauses, level, noise floor) and
the same phone shift as espeak_corpus.

Texts: English = espeak_corpus's English *training* texts (``en-us`` and
``en`` of ``TRAIN_TEXTS``, never ``TEST_TEXTS``) plus :data:`EXTRA_EN_TEXTS`
(rich in p/b/m, rounded o/u/w and open vowels); Italian = ``TRAIN_TEXTS["it"]``
plus :data:`EXTRA_IT_TEXTS`; Czech = :data:`CZECH_TEXTS`, Finnish =
:data:`FINNISH_TEXTS` (40 everyday sentences each, written for this set); Hindi =
:data:`HINDI_TEXTS` (24, Devanagari with the schwa deletion written out),
Catalan = :data:`CATALAN_TEXTS` (32).

Sets (:data:`SETS`): ``train`` (English, kal + ked: 112 utterances, 419 s with
the added pauses), ``train-it`` (Italian, pc + lp), ``train-more`` (Czech:
dita, krb, machac, ph, 80 utterances, 260 s; Finnish: lj, mv, 80 utterances,
254 s) and ``train-hi-ca`` (Hindi: nsk, 48 utterances; Catalan: ona, 32; 260 s).

Command line::

    python tools/festival_corpus.py --set train --out /tmp/fest_train
    python tools/festival_corpus.py --say "papa made a map" --voice ked --out /tmp/pm

writes ``<name>.wav`` (16-bit mono, at the voice's rate), ``<name>.phones``
(``start_s end_s LABEL``, ARPAbet-39, ``sil`` for pauses) and ``manifest.tsv``.
About 120-200x faster than real time (one festival process for a whole set:
*train* takes ~2 s, *train-more* ~4 s, *train-hi-ca* ~3 s).

Used in training (experiment, espeak train + train-extra + this *train* set,
each with 2 recording-condition variants), the real-speech figures of
``benchmarks/accuracy.py`` rose from r_open 0.70 / r_open_sp 0.59 (shipped)
to 0.73-0.74 / 0.63-0.65 (two seeds); the held-out espeak voices lost a
little (r_open 0.87 -> 0.86, closures 0.93 -> 0.82-0.87).
"""

from __future__ import annotations

import argparse
import shutil
import subprocess
import tempfile
import wave
import zlib
from dataclasses import dataclass
from pathlib import Path

import espeak_corpus
import numpy as np
from scipy.signal import butter, sosfiltfilt

from lipmotion.train.corpus import Utterance

# --- phone sets -> ARPAbet-39 ---------------------------------------------------------------
#: Festival's ``radio`` phone set (kal, ked; CMU lexicon) -> ARPAbet-39. Reductions: schwa
#: ``ax`` -> AX (the schwa of :mod:`lipmotion.mapping.phones`, CMUdict's AH0) and ``axr`` ->
#: ER; flap ``dx`` -> D; syllabic ``el``/``em``/``en`` -> L/M/N; ``nx`` -> N; voiced ``hv``
#: -> HH; ``pau``, ``h#``, ``brth`` (breath) -> sil.
RADIO_TO_ARPABET: dict[str, str] = {
    "aa": "AA", "ae": "AE", "ah": "AH", "ao": "AO", "aw": "AW", "ax": "AX", "axr": "ER",
    "ay": "AY", "eh": "EH", "er": "ER", "ey": "EY", "ih": "IH", "iy": "IY", "ow": "OW",
    "oy": "OY", "uh": "UH", "uw": "UW",
    "b": "B", "ch": "CH", "d": "D", "dh": "DH", "dx": "D", "el": "L", "em": "M", "en": "N",
    "f": "F", "g": "G", "hh": "HH", "hv": "HH", "jh": "JH", "k": "K", "l": "L", "m": "M",
    "n": "N", "nx": "N", "ng": "NG", "p": "P", "r": "R", "s": "S", "sh": "SH", "t": "T",
    "th": "TH", "v": "V", "w": "W", "y": "Y", "z": "Z", "zh": "ZH",
    "pau": "sil", "h#": "sil", "brth": "sil",
}

#: Festival's ``italian`` phone set (pc, lp; IFM) -> ARPAbet-39. Stressed vowels (``a1``)
#: as unstressed. ARPAbet-39 has no monophthong [e] or [o]: close-mid ``e`` -> EY and ``o``
#: -> OW (their mouth targets average close to [e], [o]; ``o`` -> OW as in
#: shared/speech/phone_map_to_arpabet.tsv), open-mid ``E`` -> EH, ``O`` -> AO. Affricates
#: ``ts``/``dz`` -> S/Z (ARPAbet has no [ts]; the mouth is that of the sibilant),
#: ``tS``/``dZ`` -> CH/JH; palatal ``J`` [ɲ] -> N, ``L`` [ʎ] -> L; labiodental nasal
#: ``nf`` [ɱ] -> V (lower lip to the teeth, no lip closure: NOT M); trill ``r`` -> R;
#: ``#`` -> sil.
ITALIAN_TO_ARPABET: dict[str, str] = {
    "i": "IY", "e": "EY", "E": "EH", "a": "AA", "o": "OW", "O": "AO", "u": "UW",
    "j": "Y", "w": "W",
    "p": "P", "t": "T", "k": "K", "b": "B", "d": "D", "g": "G",
    "f": "F", "s": "S", "S": "SH", "v": "V", "z": "Z", "Z": "ZH",
    "ts": "S", "tS": "CH", "dz": "Z", "dZ": "JH",
    "m": "M", "n": "N", "J": "N", "ng": "NG", "nf": "V",
    "l": "L", "L": "L", "r": "R",
    "#": "sil",
}
ITALIAN_TO_ARPABET.update({v + "1": ITALIAN_TO_ARPABET[v] for v in "ieEaoOu"})

#: festival-czech's ``czech`` phone set (dita, krb, machac, ph; ``/usr/share/festival/czech.scm``)
#: -> ARPAbet-39. Long vowels (``a:``) as short ones (the length is in the timing). Short
#: ``i`` is lax [ɪ] -> IH, long ``i:`` [iː] -> IY; ``e`` [ɛ] -> EH; ``o`` (and ``o:``) -> OW
#: as in :data:`ITALIAN_TO_ARPABET` (ARPAbet-39 has no monophthong [o]; the OW glide averages
#: Czech's mid rounded [o]); ``u`` -> UW. Syllabic r/l (``vlk``, ``krk``) are plain ``r``/``l``
#: in this phone set -> R/L. ``r~`` ř [r̝], a raised fricative trill heard and shaped like ž/š
#: (tongue blade raised, lips slightly protruded) -> ZH, its voiceless ``r~*`` -> SH.
#: Palatal stops/nasal ``t~`` ť, ``d~`` ď, ``n~`` ň -> T, D, N (tongue against the palate,
#: lips and jaw as for t, d, n; as Italian ``J`` -> N); ``n*`` [ŋ] (n before k, g) -> NG.
#: Affricates ``c`` [ts] -> S and ``dz`` -> Z (as Italian), ``c~`` č -> CH, ``dz~`` -> JH;
#: ``ch`` [x] -> K (a velar: the velar class of the mouth targets, as espeak's ``x``);
#: ``h`` [ɦ] -> HH. ``_``, the glottal stop festival inserts before a word-initial vowel
#: (about 25 ms), -> HH: the glottal class, the lips already moving to the vowel, neither
#: closed (not a bilabial) nor at rest (not ``sil``). ``#`` -> sil.
CZECH_TO_ARPABET: dict[str, str] = {
    "a": "AA", "a:": "AA", "e": "EH", "e:": "EH", "i": "IH", "i:": "IY", "o": "OW", "o:": "OW",
    "u": "UW", "u:": "UW",
    "p": "P", "b": "B", "t": "T", "d": "D", "t~": "T", "d~": "D", "k": "K", "g": "G",
    "f": "F", "v": "V", "s": "S", "z": "Z", "s~": "SH", "z~": "ZH", "ch": "K", "h": "HH",
    "c": "S", "dz": "Z", "c~": "CH", "dz~": "JH",
    "m": "M", "n": "N", "n~": "N", "n*": "NG",
    "l": "L", "r": "R", "r~": "ZH", "r~*": "SH", "j": "Y",
    "_": "HH", "#": "sil",
}

#: Suopuhe's ``finnish`` phone set (lj, mv; ``voices/finnish/suopuhe.common/finnish_phones.scm``)
#: -> ARPAbet-39. Long vowels (``a:``) and geminates (``p:``, one segment) as the short phone:
#: the length is in the timing. The mouth, not the tongue, decides where ARPAbet lacks a
#: vowel: ``y`` [y] is close and fully rounded (lips as for [u], tongue front) -> UW; ``7``
#: ö [ø] is close-mid and rounded, the lips of ``o`` -> OW (as ``o``; ``e``/``EH`` would lose
#: the rounding); ``@`` ä [æ] -> AE; ``e`` (mid [e̞], as Italian close ``e``) -> EY; ``o`` ->
#: OW (as Italian); ``a`` [ɑ] -> AA; ``&`` schwa -> AX (as radio ``ax``). ``N`` [ŋ] -> NG;
#: ``L`` (Suopuhe's "light l") -> L; ``j`` -> Y, ``w`` -> W, ``v`` [ʋ] -> V (lower lip to the
#: upper teeth). Loan-word ``T``/``D:`` -> TH/DH, ``S`` -> SH, ``z:`` -> Z, ``Z:`` -> ZH.
#: ``#`` and ``##`` (phrase break) -> sil.
FINNISH_TO_ARPABET: dict[str, str] = {
    "a": "AA", "e": "EY", "i": "IY", "o": "OW", "u": "UW", "y": "UW", "@": "AE", "7": "OW",
    "&": "AX",
    "p": "P", "t": "T", "k": "K", "b": "B", "d": "D", "g": "G",
    "f": "F", "T": "TH", "s": "S", "S": "SH", "h": "HH", "v": "V",
    "m": "M", "n": "N", "N": "NG", "l": "L", "L": "L", "r": "R", "j": "Y", "w": "W",
    "D:": "DH", "z:": "Z", "Z:": "ZH",
    "#": "sil", "##": "sil",
}
FINNISH_TO_ARPABET.update({ph + ":": FINNISH_TO_ARPABET[ph] for ph in (
    "a e i o u y @ 7 p t k b d g f T s S h v m n N w l L r j".split())})

#: festival-hi's ``hindi`` phone set (nsk; ``/usr/share/festival/hindi_scm/hindi_phones.scm``)
#: -> ARPAbet-39. The diphones were cut from a Tamil database (its index is named
#: ``DON_tamil_NSK``), so the vowels were chosen by measuring the voice (LPC formants, F1/F2
#: in Hz, mid-vowel), not by the phone set's features: inherent ``a`` [ɐ] (600/1440) -> AH
#: (near-open, far more open than a schwa AX), ``aa`` (650/1280) -> AA, ``ih``/``iy`` -> IH/IY, ``uh``/``uw``
#: -> UH/UW; ``eh`` ए and ``ee`` ॅ are both mid [e] (450/2000) -> EY (as Italian close ``e``);
#: ``ay`` ऐ glides from [ɛ] to [i] (530/1830 -> 380/2050): a closing glide from mid, not from
#: open [a] -> EY, not AY; ``oh`` ओ, ``oo`` ॉ (mid [o], 450-500/1000-1100) and ``aw`` औ ([o] to
#: [u], 530/1130 -> 380/830) -> OW (rounded kept rounded). Stops keep their lips whatever the
#: tongue does: aspirated ``kh``/``gh``/``bh``/``tth`` थ/``ddh`` ध -> K/G/B/T/D (the other
#: aspirates are spelt consonant + ``h`` by festival-hi's letter rules, ``h`` -> HH); the
#: dental stops ``th`` त and ``dh`` द (stops here, not English fricatives) -> T/D; retroflex
#: ``T`` ट, ``D`` ड, ``N`` ण -> T, D, N; ``R`` (flap) -> R, ``L`` -> L; ``f`` फ -> F (the
#: voice's phone is the labiodental fricative), ``v`` -> V, ``j`` ज -> JH, ``ch`` -> CH.
#: Phones the Hindi letter rules never produce (from the Tamil set): ``@`` (measured open front
#: [a], 800/1650) -> AE; ``zh`` (Tamil ழ [ɻ]: as loud and voiced as a vowel, no frication) ->
#: R; ``td`` (Tamil ற, a trill between vowels) -> R; ``x`` (no features; a voiced closure
#: murmur) -> K, as Czech ``ch``; the clusters ``ksh`` क्ष and ``sri`` श्री -> SH (the lips of the
#: sibilant, as Czech ``c`` -> S); ``w`` (no diphones in the database) -> W. ``pau`` -> sil.
HINDI_TO_ARPABET: dict[str, str] = {
    "a": "AH", "aa": "AA", "ih": "IH", "iy": "IY", "uh": "UH", "uw": "UW", "eh": "EY",
    "ee": "EY", "ay": "EY", "oh": "OW", "oo": "OW", "aw": "OW", "@": "AE", "w": "W",
    "p": "P", "b": "B", "bh": "B", "m": "M", "f": "F", "v": "V",
    "k": "K", "kh": "K", "g": "G", "gh": "G", "x": "K",
    "th": "T", "tth": "T", "dh": "D", "ddh": "D", "T": "T", "D": "D", "td": "R",
    "n": "N", "N": "N", "s": "S", "sh": "SH", "ksh": "SH", "sri": "SH", "zh": "R",
    "ch": "CH", "j": "JH", "y": "Y", "r": "R", "R": "R", "l": "L", "L": "L", "h": "HH",
    "pau": "sil",
}

#: festival-ca's ``upc_catalan-central`` phone set (ona; ``/usr/share/festival/upc_catalan/
#: upc_catalan_phones-central.scm``) -> ARPAbet-39. Stressed vowels (``a1``) as unstressed;
#: as :data:`ITALIAN_TO_ARPABET`: close-mid ``e``/``o`` -> EY/OW, open-mid ``E``/``O`` ->
#: EH/AO, ``J`` [ɲ] -> N, ``L`` [ʎ] -> L, tap ``r`` and trill ``rr`` -> R; schwa ``ax`` -> AX
#: (as radio ``ax``); ``S``/``Z`` -> SH/ZH, ``j``/``w`` -> Y/W; ``b`` -> B also where Catalan
#: makes it the approximant [β] (between vowels: the lips nearly meet, measured 10 dB below
#: the vowels, against 30 for ``p``). ``pau``, and ``_`` and ``#`` (featureless silences of
#: the phone set, like ``pau``) -> sil.
CATALAN_TO_ARPABET: dict[str, str] = {
    "ax": "AX", "a": "AA", "e": "EY", "E": "EH", "i": "IY", "o": "OW", "O": "AO", "u": "UW",
    "j": "Y", "w": "W",
    "p": "P", "b": "B", "t": "T", "d": "D", "k": "K", "g": "G",
    "f": "F", "s": "S", "z": "Z", "S": "SH", "Z": "ZH",
    "m": "M", "n": "N", "J": "N", "l": "L", "L": "L", "r": "R", "rr": "R",
    "pau": "sil", "_": "sil", "#": "sil",
}
CATALAN_TO_ARPABET.update({v + "1": CATALAN_TO_ARPABET[v] for v in "aeEioOu"})


@dataclass(frozen=True)
class FestivalVoice:
    """One Festival voice: its select command, language, phone table and package."""

    key: str
    select: str
    language: str
    table: dict
    package: str
    speaker: str
    #: Character set of the voice's text processing (its Scheme files): the text is encoded so.
    encoding: str = "latin-1"
    #: The voice's text analysis draws random numbers (Czech: pause lengths, contour choice):
    #: festival's generator is reseeded from the utterance name before each utterance.
    seeded: bool = False
    #: Scheme run right after selecting the voice.
    setup: str = ""
    #: The voice's own median F0 (Hz; autocorrelation, its texts at f0 scale 1): above
    #: :data:`HIGH_F0_HZ` the pitch is varied by :data:`F0_SCALES_HIGH`.
    f0_hz: float = 0.0
    #: Factor on every request's ``Duration_Stretch``, for a voice whose own timing at 1 is
    #: much faster than the others' (nsk: its own setting is 1.4 where kal/ked have 1.1).
    stretch: float = 1.0
    #: An HTS (statistical parametric) voice: it speaks at its own rate and pitch only.
    #: festival's ``hts_engine`` ignores ``Duration_Stretch`` and the ``Target`` relation,
    #: and its one other setting, the speed option ``-r``, is no rate control: measured on
    #: ona, slowing by 1/1.4 lengthened the speech by 6 % and put the rest into the first
    #: pause, speeding up shortened the pauses first. Its requests keep stretch, f0 factor
    #: and range 1, and :func:`corpus` speaks each text once (two renditions would be equal).
    hts: bool = False


#: Czech voice settings. festival-czech scales its output by ``czech-volume-scale`` (1.8)
#: after synthesis, which clips the loudest vowels (machac even at its own pitch); the level
#: is randomised later (:func:`espeak_corpus.recording_conditions`), so the voices keep their
#: own (x 1). Its random pause lengths and contour choices come from ``(rand)``; its first
#: call draws 100 numbers to size the range, done here so that every utterance, reseeded
#: from its name, comes out the same alone or within a set.
_CZECH = {"encoding": "iso-8859-2", "seeded": True,
          "setup": "(set! czech-volume-scale* 1.0)(czech-rand)"}

VOICES: dict[str, FestivalVoice] = {
    "kal": FestivalVoice("kal", "voice_kal_diphone", "en", RADIO_TO_ARPABET,
                         "festvox-kallpc16k", "male, US", f0_hz=104),
    "ked": FestivalVoice("ked", "voice_ked_diphone", "en", RADIO_TO_ARPABET,
                         "festvox-kdlpc16k", "male, US", f0_hz=106),
    "pc": FestivalVoice("pc", "voice_pc_diphone", "it", ITALIAN_TO_ARPABET,
                        "festvox-itapc16k", "male, Italian", f0_hz=116),
    "lp": FestivalVoice("lp", "voice_lp_diphone", "it", ITALIAN_TO_ARPABET,
                        "festvox-italp16k", "female, Italian", f0_hz=208),
    "dita": FestivalVoice("dita", "voice_czech_dita", "cs", CZECH_TO_ARPABET,
                          "festvox-czech-dita", "female, Czech", f0_hz=216, **_CZECH),
    "krb": FestivalVoice("krb", "voice_czech_krb", "cs", CZECH_TO_ARPABET,
                         "festvox-czech-krb", "child (boy), Czech", f0_hz=252, **_CZECH),
    "machac": FestivalVoice("machac", "voice_czech_machac", "cs", CZECH_TO_ARPABET,
                            "festvox-czech-machac", "male, Czech", f0_hz=74, **_CZECH),
    "ph": FestivalVoice("ph", "voice_czech_ph", "cs", CZECH_TO_ARPABET,
                        "festvox-czech-ph", "male, Czech", f0_hz=134, **_CZECH),
    "lj": FestivalVoice("lj", "voice_suo_fi_lj_diphone", "fi", FINNISH_TO_ARPABET,
                        "festvox-suopuhe-lj", "female, Finnish", f0_hz=162),
    "mv": FestivalVoice("mv", "voice_hy_fi_mv_diphone", "fi", FINNISH_TO_ARPABET,
                        "festvox-suopuhe-mv", "male, Finnish", f0_hz=90),
    "nsk": FestivalVoice("nsk", "voice_hindi_NSK_diphone", "hi", HINDI_TO_ARPABET,
                         "festvox-hi-nsk", "male, Indian", encoding="utf-8", f0_hz=130,
                         stretch=1.25),
    "ona": FestivalVoice("ona", "voice_upc_ca_ona_hts", "ca", CATALAN_TO_ARPABET,
                         "festvox-ca-ona-hts", "female, Catalan", encoding="iso-8859-15",
                         f0_hz=180, hts=True),
}
EN_VOICES: tuple[str, ...] = ("kal", "ked")
IT_VOICES: tuple[str, ...] = ("pc", "lp")
CS_VOICES: tuple[str, ...] = ("dita", "krb", "machac", "ph")
FI_VOICES: tuple[str, ...] = ("lj", "mv")
HI_VOICES: tuple[str, ...] = ("nsk",)
CA_VOICES: tuple[str, ...] = ("ona",)

#: Duration_Stretch values cycled through (1 = the voice's own timing; kal/ked default 1.1).
STRETCHES: tuple[float, ...] = (0.85, 1.0, 1.15, 1.3, 0.95)
#: Pitch: factor on the mean F0 and on the F0 excursions (see the module docstring).
F0_SCALES: tuple[float, ...] = (1.0, 1.25, 0.9, 1.5, 1.1)
F0_RANGES: tuple[float, ...] = (1.0, 1.4, 0.7, 1.2)
#: F0 factors of the high voices (own F0 above :data:`HIGH_F0_HZ`: lp ~210 Hz, dita, krb).
F0_SCALES_HIGH: tuple[float, ...] = (1.0, 0.85, 1.1, 0.95)
HIGH_F0_HZ = 180.0

EXTRA_EN_TEXTS: tuple[str, ...] = (
    "Pam and Bill moved the pump to the barn.",
    "The baby put both paws in the bubbles.",
    "Mom made me a plump apple pie.",
    "Poppy hopes to buy more paper bags.",
    "Beware of the bumpy path by the swamp.",
    "Who took my blue shoes to school?",
    "Ruth would go to the zoo on Tuesday.",
    "The old woman wove a wool rope.",
    "Owen showed us a golden robe.",
    "Tom saw a large dog on the lawn.",
    "Father wants a cup of hot cocoa.",
    "Bart parked the car far from the dock.",
    "I got a box of warm bread rolls.",
    "What a lovely summer morning.",
    "Put the map back above the lamp.",
    "Mabel and Jimmy swam home from the bay.",
    "A bumblebee hummed among the plum blossoms.",
    "Pour some more water into the bowl.",
    "Paula walked to the park with her puppy.",
    "The brave pilot flew over the broad ocean.",
    "My boss will pay for lunch on Monday.",
    "Ten hungry wolves roamed through the moor.",
    "Open wide and say ah for the doctor.",
    "You should hop on the bus at the top of the hill.",
    "Grandpa found a shiny brass trumpet.",
    "Ellen and Paul both moved to Bombay.",
    "We wrapped the gift in purple paper.",
    "The moon rose above the misty bay.",
    "How about a bowl of oatmeal with bananas?",
    "Bubba mopped the floor in the boathouse.",
    "Boil the potatoes, then mash them with butter.",
    "Obey the rules or you will lose the game.",
    "Mike kept a pet mouse in a small box.",
    "The cowboy rode a pony across the hot plain.",
    "Blow out the candles and make a wish.",
    "Please pass me the pepper and the mustard.",
    "The army marched past the palm trees.",
    "Why do you whisper when you are happy?",
    "Hmm, perhaps we can meet by the pump at about nine.",
    "Lots of people sang the old song all summer.",
)

EXTRA_IT_TEXTS: tuple[str, ...] = (
    "Il babbo compra un po di pane e burro.",
    "Mio nonno beve il vino buono.",
    "La mamma porta il bambino al mare.",
    "Paolo ama la musica e il ballo.",
    "Una bella bambola blu sul tavolo.",
    "Il lupo ululava sotto la luna piena.",
    "Oggi piove molto sul monte.",
    "Bruno mangia una pera matura.",
    "Il sole brilla sopra le onde del mare.",
    "Porta la borsa piena di patate.",
    "Il pompiere ha spento il fuoco.",
    "Amo passeggiare nel bosco in autunno.",
    "La nave parte dal porto di Bari.",
    "Ho bevuto un bicchiere di latte caldo.",
    "Marco e Anna vanno in montagna.",
)

#: Czech: everyday sentences rich in p/b/m, rounded o/u/ů and open a/á, with syllabic r/l
#: (``vlk``, ``krk``), ř and ň/ť/ď.
CZECH_TEXTS: tuple[str, ...] = (
    "Maminka peče buchty s mákem.",
    "Babička má ráda bílé mléko.",
    "Pepa pomáhá tátovi v dílně.",
    "Bob a Pavla běží do parku.",
    "Petr koupil bochník chleba a máslo.",
    "Prosím, podej mi modrý papír.",
    "Tomáš pije ráno kávu s mlékem.",
    "Na poli pobíhá malý pes.",
    "Po obědě půjdeme k babičce.",
    "Mám hlad, dáme si polévku.",
    "Ve škole jsme malovali obrázky.",
    "Pan Novák bydlí v malém domě u potoka.",
    "Moje sestra hraje na klavír.",
    "Bratr mi půjčil modré kolo.",
    "Ptáci zpívají v zahradě od rána.",
    "Ondra spadl do louže a byl úplně mokrý.",
    "Dnes je krásné počasí, půjdeme ven.",
    "Máma uvařila brambory a maso.",
    "Kočka spí na teplé peci.",
    "Kup mi prosím rohlík a jablko.",
    "Autobus pojede za pět minut.",
    "Ten obchod otevírají v osm hodin.",
    "Pavel a Bára bydlí v Brně.",
    "Umyj si ruce, bude oběd.",
    "Malá Ema posbírala houby v lese.",
    "Dobrou noc, spi sladce, broučku.",
    "Voda v moři byla příjemně teplá.",
    "Pomalu, pomalu, ať neupadneš.",
    "Babička pekla koláče s povidly.",
    "Pan doktor mi prohlédl bolavé ucho.",
    "Ahoj, jak se máš? Mám se dobře.",
    "Zítra pojedeme vlakem do Prahy.",
    "Bubeník bubnoval na velký buben.",
    "Na louce kvete spousta pampelišek.",
    "Potřebuji nové boty a modrý kabát.",
    "Vlk běžel po vrchu kopce.",
    "Řeka byla plná ryb a žab.",
    "Strč prst skrz krk.",
    "Večer jsme hráli hry s bratrancem.",
    "Ťukej potichu, děti už spí.",
)

#: Finnish: everyday sentences rich in p/b/m, geminates and long vowels, rounded o/u and the
#: rounded front y/ö, and open a/ä.
FINNISH_TEXTS: tuple[str, ...] = (
    "Äiti paistoi pullaa ja piirakkaa.",
    "Pekka pelaa palloa pihalla.",
    "Mummo keitti meille puuroa.",
    "Pappa polttaa piippua kuistilla.",
    "Ostin kaupasta maitoa, voita ja leipää.",
    "Poika ui järvessä koko päivän.",
    "Tyttö söi mansikoita ja mustikoita.",
    "Bussi tulee pysäkille kymmenen minuutin päästä.",
    "Koira haukkuu postimiehelle.",
    "Me menemme mökille huomenna.",
    "Sataa vettä, ota sateenvarjo mukaan.",
    "Hyvää huomenta, miten nukuit?",
    "Pöydällä on kuppi kuumaa kahvia.",
    "Onko sinulla omena vai banaani?",
    "Lumi peittää maan koko talven.",
    "Minun veljeni asuu Oulussa.",
    "Puhelin soi, vastaa sinä.",
    "Kissa nukkuu pehmeällä tyynyllä.",
    "Pieni lapsi leikkii hiekkalaatikolla.",
    "Muista ostaa perunoita ja porkkanoita.",
    "Opettaja luki meille kirjaa.",
    "Tuuli puhaltaa mereltä kylmästi.",
    "Saunan jälkeen juomme mehua.",
    "Ville ja Maija kävelivät puistoon.",
    "Mummon mökki on metsän keskellä.",
    "Pojat pelasivat jalkapalloa koulun pihalla.",
    "Isä ajoi autolla Tampereelle.",
    "Ruoka on valmis, tulkaa syömään.",
    "Kesällä poimimme marjoja metsästä.",
    "Lääkäri sanoi, että kaikki on hyvin.",
    "Pupu hyppää nurmikolla.",
    "Bob osti uuden polkupyörän.",
    "Ilma on tänään kaunis ja lämmin.",
    "Huomenna on maanantai, ja koulu alkaa.",
    "Äidillä on punainen hattu ja musta laukku.",
    "Kuu paistaa kirkkaasti yöllä.",
    "Mukava nähdä sinua pitkästä aikaa.",
    "Pekka pani paperit pöydälle.",
    "Böö, sanoi pieni poika ja nauroi.",
    "Ompelin napin paitaan.",
)

#: Hindi (Devanagari, UTF-8): everyday sentences rich in p/b/bh/m, rounded o/u and open aa.
#: festival-hi's letter rules speak every consonant without a virama with its inherent a, so
#: the schwa that Hindi drops (word-final, and in ``मिल्कर्``, ``पह्नो``) is written away with a
#: virama (्), a nasal before a consonant as a half letter (``सुन्दर्``, ``ठण्डा``: the rules
#: turn anusvara into m everywhere), and the nasalisation of vowels is left out (``मे`` for
#: में, ``है`` for हैं: the rules would add an m). No nukta letters (festival crashes on some)
#: and no danda (not a phrase break for festival-hi; ``.`` is).
HINDI_TEXTS: tuple[str, ...] = (
    "मेरा नाम् पूजा है.",
    "पापा बाजार् गए थे.",
    "अम्मा ने भात् और् दाल् बनाई.",
    "बाबा रोज् सुबह् दूध् पीते थे.",
    "मोहन् को आम् बहुत् पसन्द् है.",
    "भैया ने मुझे एक् किताब् दी.",
    "आज् मौसम् बहुत् अच्छा है.",
    "मम्मी, मुझे भूख् लगी है.",
    "बिल्ली दूध् पी रही है.",
    "मोर् बारिश् मे नाचता है.",
    "दादी हमे कहानी सुनाती है.",
    "पूरब् मे सूरज् उग्ता है.",
    "बन्दर् डाल् पर् बैठा है.",
    "गोपाल् गाय् को घास् खिलाता है.",
    "भोपाल् एक् सुन्दर् शहर् है.",
    "बुआ ने मुझे लाल् गुब्बारा दिया.",
    "अब् सो जाओ, सुबह् स्कूल् जाना है.",
    "बाहर् बहुत् धूप् है, टोपी पह्नो.",
    "मामा जी मुम्बई से आए है.",
    "मुन्नी, अप्ने भाई को बुलाओ.",
    "हमारे गाव् मे एक् पुराना मन्दिर् है.",
    "बादल् गरज् रहे है, बारिश् होगी.",
    "हम् सब् मिल्कर् खाना खाएगे.",
    "ओह्, मेरा फोन् कहा है?",
)

#: Catalan (central; ISO-8859-15): everyday sentences rich in p/b/m, rounded o/u and open a.
CATALAN_TEXTS: tuple[str, ...] = (
    "La mare compra pa i mantega per a tothom.",
    "El meu pare té una barca blava al port.",
    "Bon dia, com estàs? Molt bé, gràcies.",
    "La Maria i en Pau mengen pomes vermelles.",
    "Avui plou molt, agafa el paraigua.",
    "El nen juga a pilota a la plaça.",
    "El meu avi beu un got de llet cada matí.",
    "Bona nit, que dormis bé.",
    "Tinc molta gana, menjarem pa amb tomàquet.",
    "El gat dorm sobre el sofà blau.",
    "Demà anirem a la muntanya amb bicicleta.",
    "La Berta porta un barret molt bonic.",
    "Els ocells canten al bosc.",
    "Hem comprat peix i musclos al mercat.",
    "Obre la porta, si us plau.",
    "El llop bufa i bufa, i la casa cau.",
    "Pere, vols un plat de sopa calenta?",
    "La Marta balla molt bé.",
    "El pastor porta les ovelles a la muntanya.",
    "Compra'm un pa de pagès, si us plau.",
    "A l'estiu anem a la platja cada dia.",
    "El meu germà petit plora molt.",
    "Mira quina lluna tan bonica.",
    "Posa la bossa damunt la taula.",
    "Aquest matí ha plogut a Barcelona.",
    "En Pol i la Paula van al parc.",
    "Tanca la porta, que fa fred.",
    "Vull un bon plat de macarrons.",
    "El bomber apaga el foc del bosc.",
    "La padrina fa coca de poma.",
    "Quina hora és? Són les nou.",
    "Un, dos, tres, i a dormir!",
)

#: Seed offsets of recording_conditions, away from espeak_corpus's (0, 500, 1000 + index).
_SEED_OFFSET = {"train": 3000, "train-it": 4000, "train-more": 5000, "train-hi-ca": 6000}
#: How many (voice, rate, pitch) renditions of each text.
PER_TEXT = 2


@dataclass(frozen=True)
class Request:
    """One utterance to synthesise: file stem, voice key, text and prosody settings."""

    name: str
    voice: str
    text: str
    stretch: float = 1.0
    f0_scale: float = 1.0
    f0_range: float = 1.0


def english_texts() -> tuple[str, ...]:
    """espeak_corpus's English training texts (en-us, en) plus :data:`EXTRA_EN_TEXTS`."""
    t = espeak_corpus.TRAIN_TEXTS
    return tuple(t["en-us"]) + tuple(t["en"]) + EXTRA_EN_TEXTS


def italian_texts() -> tuple[str, ...]:
    return tuple(espeak_corpus.TRAIN_TEXTS["it"]) + EXTRA_IT_TEXTS


def czech_texts() -> tuple[str, ...]:
    return CZECH_TEXTS


def finnish_texts() -> tuple[str, ...]:
    return FINNISH_TEXTS


def hindi_texts() -> tuple[str, ...]:
    return HINDI_TEXTS


def catalan_texts() -> tuple[str, ...]:
    return CATALAN_TEXTS


#: The sets: (language, voices, texts) groups, spoken in this order.
SETS: dict[str, tuple[tuple[str, tuple[str, ...], object], ...]] = {
    "train": (("en", EN_VOICES, english_texts),),
    "train-it": (("it", IT_VOICES, italian_texts),),
    "train-more": (("cs", CS_VOICES, czech_texts), ("fi", FI_VOICES, finnish_texts)),
    "train-hi-ca": (("hi", HI_VOICES, hindi_texts), ("ca", CA_VOICES, catalan_texts)),
}


def corpus(which: str = "train") -> list[Request]:
    """The utterances of a set: ``"train"`` (English: kal, ked), ``"train-it"`` (Italian:
    pc, lp), ``"train-more"`` (Czech: dita, krb, machac, ph; then Finnish: lj, mv) or
    ``"train-hi-ca"`` (Hindi: nsk; then Catalan: ona).

    Each text is spoken :data:`PER_TEXT` times, alternating voices, with rate and
    pitch cycled through :data:`STRETCHES`, :data:`F0_SCALES` (:data:`F0_SCALES_HIGH`
    for the voices above :data:`HIGH_F0_HZ`) and :data:`F0_RANGES`; a language whose
    voices are all HTS (ona) speaks each text once, at the voice's own rate and pitch.
    """
    if which not in SETS:
        raise ValueError(f"unknown set {which!r}; use one of {', '.join(SETS)}")
    out = []
    k = 0
    for lang, voices, texts in SETS[which]:
        fixed = all(VOICES[v].hts for v in voices)  # one rendition: its rate and pitch are fixed
        for j, text in enumerate(texts()):
            for r in range(1 if fixed else PER_TEXT):
                v = voices[(j + r) % len(voices)]
                scales = F0_SCALES_HIGH if VOICES[v].f0_hz > HIGH_F0_HZ else F0_SCALES
                prosody = () if VOICES[v].hts else (
                    STRETCHES[k % len(STRETCHES)], scales[k % len(scales)],
                    F0_RANGES[k % len(F0_RANGES)])
                out.append(Request(f"fest_{lang}_{v}_{j:02d}_{r}", v, text, *prosody))
                k += 1
    return out


# --- running festival -----------------------------------------------------------------------
_PRELUDE = r"""
(defvar lm_f0_factor 1.0)
(defvar lm_f0_range 1.0)
(define (lm_scale_f0 utt)
  "Rescale every F0 target about the utterance mean: f0' = k (m + r (f0 - m))."
  (let ((pts (apply append (mapcar item.daughters (utt.relation.items utt 'Target))))
        (sum 0) (n 0) (mean 0))
    (mapcar (lambda (p) (set! sum (+ sum (item.feat p "f0"))) (set! n (+ n 1))) pts)
    (set! mean (if (> n 0) (/ sum n) 0))
    (mapcar (lambda (p)
              (item.set_feat p "f0" (* lm_f0_factor
                                       (+ mean (* lm_f0_range (- (item.feat p "f0") mean))))))
            pts)
    utt))
(defvar lm_voice_hooks nil)
(define (lm_voice select)
  "Select a voice with its own after_analysis_hooks only (voice_reset keeps old ones)."
  (set! after_analysis_hooks nil)
  (select)
  (set! lm_voice_hooks (if (or (null? after_analysis_hooks) (consp after_analysis_hooks))
                           after_analysis_hooks
                           (list after_analysis_hooks))))
(define (lm_say text stretch factor range wav segs)
  (Parameter.set 'Duration_Stretch stretch)
  (set! lm_f0_factor factor)
  (set! lm_f0_range range)
  (set! after_analysis_hooks (append lm_voice_hooks (list lm_scale_f0)))
  (let ((utt (utt.synth (eval (list 'Utterance 'Text text)))) (fd (fopen segs "w")))
    (utt.save.wave utt wav 'riff)
    (mapcar (lambda (s) (format fd "%f %s\n" (item.feat s "end") (item.name s)))
            (utt.relation.items utt 'Segment))
    (fclose fd)
    (format t "done %s\n" wav)))
"""


def _scheme_string(s: str) -> str:
    return '"' + s.replace("\\", "\\\\").replace('"', '\\"') + '"'


def festival_available() -> bool:
    """True if the ``festival`` program is on PATH."""
    return shutil.which("festival") is not None


def _festival() -> str:
    exe = shutil.which("festival")
    if exe is None:
        raise RuntimeError("festival not found; install the Debian packages festival "
                           + " ".join(v.package for v in VOICES.values()))
    return exe


def installed_voices() -> tuple[str, ...]:
    """Keys of :data:`VOICES` that festival can load here (empty without festival)."""
    if not festival_available():
        return ()
    proc = subprocess.run([_festival(), "--batch", "(print (voice.list))"], capture_output=True,
                          text=True, timeout=60)
    names = set(proc.stdout.replace("(", " ").replace(")", " ").split())
    return tuple(k for k, v in VOICES.items() if v.select.removeprefix("voice_") in names)


def phone_sets(voices: tuple[str, ...] | None = None) -> dict[str, tuple[str, ...]]:
    """Every phone of each voice's festival phone set (as festival lists it), by voice key.

    ``voices`` defaults to :func:`installed_voices`; one festival process for all.
    """
    voices = installed_voices() if voices is None else voices
    if not voices:
        return {}
    script = [_PRELUDE, "(define (lm_phones key) (print (cons key (mapcar car (cadr (assoc "
              "'phones (PhoneSet.description '(phones))))))))"]
    script += [f"(lm_voice {VOICES[k].select}) (lm_phones '{k})" for k in voices]
    with tempfile.TemporaryDirectory(prefix="lipmotion-festival-") as tmp:
        path = Path(tmp) / "phones.scm"
        path.write_text("\n".join(script) + "\n", encoding="ascii")
        proc = subprocess.run([_festival(), "--batch", str(path)], capture_output=True,
                              text=True, timeout=120)
    out = {}
    for line in proc.stdout.splitlines():
        names = line.strip().removeprefix("(").removesuffix(")").split()
        if names and names[0] in voices:
            out[names[0]] = tuple(names[1:])
    missing = [k for k in voices if k not in out]
    if missing:
        raise RuntimeError(f"festival did not list the phone sets of {missing}: "
                           f"{(proc.stderr or proc.stdout)[-800:]}")
    return out


def to_arpabet(voice: str, label: str) -> str:
    """ARPAbet-39 label (or ``sil``) of a phone of ``voice``'s phone set; unknown -> ValueError."""
    table = VOICES[voice].table
    if label not in table:
        raise ValueError(f"festival voice {voice!r} produced phone {label!r}, which is not in "
                         f"its table; add it to tools/festival_corpus.py")
    return table[label]


def segments_to_phones(ends: list[tuple[float, str]], duration: float,
                       voice: str) -> list[tuple[float, float, str]]:
    """Festival Segment (end_s, phone) items -> contiguous ARPAbet phones over [0, duration].

    Each segment starts where the previous one ends (the first at 0); ends are
    clipped to the audio, empty segments dropped, neighbours with the same label
    merged (pauses; Italian geminates, which festival gives as two segments), and
    the audio after the last segment is ``sil``.
    """
    phones: list[tuple[float, float, str]] = []
    start = 0.0
    for end, label in ends:
        lab = to_arpabet(voice, label)
        end = min(float(end), duration)
        if end <= start:
            continue
        if phones and lab == phones[-1][2]:
            phones[-1] = (phones[-1][0], end, lab)
        else:
            phones.append((start, end, lab))
        start = end
    if start < duration:
        if phones and phones[-1][2] == "sil":
            phones[-1] = (phones[-1][0], duration, "sil")
        else:
            phones.append((start, duration, "sil"))
    return phones


def _read_wav(path: Path) -> tuple[np.ndarray, int]:
    with wave.open(str(path), "rb") as w:
        if w.getsampwidth() != 2 or w.getnchannels() != 1:
            raise RuntimeError(f"{path}: expected 16-bit mono from festival")
        pcm = np.frombuffer(w.readframes(w.getnframes()), "<i2")
        return pcm.astype(np.float32) / 32768.0, int(w.getframerate())


#: High-pass corner applied to festival's output, Hz: removes the slowly drifting DC offset
#: (about -50 dBFS) of the LPC resynthesis; zero-phase, so the timing is unchanged.
HIGHPASS_HZ = 20.0


def synthesize(requests: list[Request], timeout_s: float = 600.0
               ) -> list[tuple[np.ndarray, int, list[tuple[float, float, str]]]]:
    """Speak every request in ONE festival process.

    Returns, per request, (samples float32 [n] in [-1, 1], rate Hz, phones):
    phones are contiguous ``(start_s, end_s, ARPAbet-39 label)`` from 0 to the end
    of the (raw, unpadded) audio, ``sil`` for pauses. The audio is high-passed at
    :data:`HIGHPASS_HZ` (zero phase).
    """
    exe = _festival()
    have = installed_voices()
    missing = sorted({rq.voice for rq in requests if rq.voice in VOICES and rq.voice not in have})
    if missing:
        raise RuntimeError("festival voices not installed: " + ", ".join(
            f"{k} (Debian package {VOICES[k].package})" for k in missing))
    with tempfile.TemporaryDirectory(prefix="lipmotion-festival-") as tmp:
        tmpd = Path(tmp)
        lines = [_PRELUDE.encode("ascii")]
        current = None
        for i, rq in enumerate(requests):
            if rq.voice not in VOICES:
                raise ValueError(f"unknown festival voice {rq.voice!r}; use one of {list(VOICES)}")
            voice = VOICES[rq.voice]
            if rq.voice != current:
                lines.append(f"(lm_voice {voice.select}){voice.setup}".encode("ascii"))
                current = rq.voice
            if voice.seeded:
                lines.append(f"(srand {zlib.crc32(rq.name.encode()) % 2**31})".encode("ascii"))
            if voice.hts and (rq.stretch, rq.f0_scale, rq.f0_range) != (1.0, 1.0, 1.0):
                raise ValueError(f"festival voice {rq.voice!r} is an HTS voice, whose rate and "
                                 f"pitch cannot be changed: give {rq.name!r} stretch, f0_scale "
                                 "and f0_range 1")
            stretch = rq.stretch * voice.stretch
            try:
                text = _scheme_string(rq.text).encode(voice.encoding)
            except UnicodeEncodeError as exc:
                raise ValueError(f"text of {rq.name!r} has characters outside {voice.encoding}, "
                                 f"the character set of festival voice {rq.voice!r}") from exc
            lines.append(b"(lm_say " + text + f" {stretch:.4f} {rq.f0_scale:.4f} "
                         f"{rq.f0_range:.4f} \"{tmpd / f'{i}.wav'}\" "
                         f"\"{tmpd / f'{i}.segs'}\")".encode("ascii"))
        script = tmpd / "batch.scm"
        script.write_bytes(b"\n".join(lines) + b"\n")
        proc = subprocess.run([exe, "--batch", str(script)], capture_output=True, text=True,
                              timeout=timeout_s)
        out = []
        for i, rq in enumerate(requests):
            wav, segs = tmpd / f"{i}.wav", tmpd / f"{i}.segs"
            if not (wav.exists() and segs.exists()):
                raise RuntimeError(f"festival failed on {rq.name!r} ({rq.voice}: {rq.text!r}), "
                                   f"exit {proc.returncode}: {(proc.stderr or proc.stdout)[-800:]}")
            samples, rate = _read_wav(wav)
            sos = butter(2, HIGHPASS_HZ, "highpass", fs=rate, output="sos")
            samples = np.clip(sosfiltfilt(sos, samples), -1.0, 1.0).astype(np.float32)
            ends = []
            for line in segs.read_text(encoding=VOICES[rq.voice].encoding).splitlines():
                parts = line.split()
                if len(parts) == 2:
                    ends.append((float(parts[0]), parts[1]))
            out.append((samples, rate, segments_to_phones(ends, samples.size / rate, rq.voice)))
    return out


def synthesize_set(which: str = "train") -> list[Utterance]:
    """Synthesize every utterance of ``corpus(which)``, as espeak_corpus.synthesize_set does.

    Each utterance goes through :func:`espeak_corpus.recording_conditions` (pauses,
    level, noise floor, seeded per utterance); its phones are shifted to match.
    Phone labels are ARPAbet-39 (score them with ``frame_targets(..., labels="arpabet")``).
    """
    requests = corpus(which)
    offset = _SEED_OFFSET[which]
    utts = []
    for index, (rq, (samples, rate, phones)) in enumerate(
            zip(requests, synthesize(requests), strict=True)):
        utts.append(espeak_corpus.recorded_utterance(rq.name, samples, rate, phones,
                                                     f"festival:{rq.voice}", rq.text, index + offset))
    return utts


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", required=True, type=Path, help="output folder")
    g = ap.add_mutually_exclusive_group(required=True)
    g.add_argument("--set", choices=tuple(SETS), help="a whole corpus")
    g.add_argument("--say", help="one text")
    ap.add_argument("--voice", default="kal", choices=sorted(VOICES), help="voice for --say")
    ap.add_argument("--stretch", type=float, default=1.0, help="Duration_Stretch for --say")
    args = ap.parse_args(argv)
    if args.set:
        utts = synthesize_set(args.set)
    else:
        ((s, r, p),) = synthesize([Request("say", args.voice, args.say, args.stretch)])
        utts = [Utterance("say", s, r, p, f"festival:{args.voice}", args.say)]
    espeak_corpus.write_utterances(utts, args.out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
