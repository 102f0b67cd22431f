"""Phone labels -> visible mouth targets: openness, rounding, lip closure.

Used to *train* the shipped mapping on aligned synthetic speech and to
*score* any tool in the accuracy benchmark. The audio-only mapping never
recognises phones (the paper's V = f(c, l) is driven by the LPC cepstrum and
the energy alone); the transcript-aided mode (:mod:`lipmotion.transcript`)
drives the muscles from the targets of aligned phones.

Two label sets are understood: ARPAbet-39 (stress marks ignored, ``sil`` for
pauses; plus the schwa ``AX`` of the 48-phone TIMIT set, which CMUdict writes
``AH0``), as in ``shared/speech/*.arpa.phones``, and the ASCII phoneme
mnemonics of espeak-ng (``a``, ``A:``, ``aI``, ``@``, ``i:``, ``p``, ``m``,
...). Diphthongs move from their first to their last element over the phone.

The table (dimensionless, 0..1):

=================  ========  ========  =====================================
class              openness  rounding  examples (ARPAbet / espeak)
=================  ========  ========  =====================================
pause              0         0         sil / _
bilabial closure   0         0         P B M / p b m pF (lips meet)
labiodental        0.10      0         F V / f v
bilabial fricat.   0.10      0.2       (es) B
sibilant           0.15      0         S Z / s z ts
postalveolar       0.20      0.5       SH ZH CH JH / S Z tS dZ
dental             0.20      0         TH DH / T D
alveolar           0.20      0         T D N L / t d n l
palatal glide      0.20      0         Y / j C
rhotic             0.30      0.3       R / r * R
velar              0.30      0         K G NG / k g N x
glottal            0.45      0         HH / h ?
labial glide       0.15      1.0       W / w
close front        0.25      0         IY / i i:
near-close front   0.35      0         IH / I
close rounded      0.25      1.0       UW / u u: y
near-close round   0.30      0.7       UH / U Y
close-mid front    0.45      0         EY(start) / e e:
mid central        0.40      0         AX AH0 (schwa) / @ 3
r-coloured         0.40      0.3       ER
close-mid back     0.50      0.85      OW(start) / o o:
open-mid front     0.60      0         EH / E
open-mid round     0.70      0.6       AO / O W(oe)
open-mid central   0.75      0         AH / V
open back round    0.80      0.5       (0) / 0
near-open front    0.90      0         AE / a&
open               1.00      0         AA / a A a:
=================  ========  ========  =====================================

``closure`` is 1 on P, B, M (p, b, m, pF), where the lips must meet;
``labiodental`` is 1 on F, V (f, v), where the lower lip goes to the upper teeth.
``spread`` (lip spreading; trains the frame model, and the accuracy benchmark's
``r_shape`` scores it) is
IY/i 1.0, IH/I 0.7, e 0.6, EH/E 0.4, AE 0.3, Y/j 0.5, else 0.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import LipmotionError

#: (openness, rounding) of the vowel qualities, by espeak mnemonic base symbol.
_ESPEAK_VOWELS: dict[str, tuple[float, float]] = {
    "a": (1.00, 0.0), "A": (1.00, 0.0), "a#": (0.80, 0.0), "aa": (1.00, 0.0), "&": (0.90, 0.0),
    "V": (0.75, 0.0), "0": (0.80, 0.5), "O": (0.70, 0.6), "E": (0.60, 0.0), "3": (0.45, 0.0),
    "@": (0.40, 0.0), "e": (0.45, 0.0), "o": (0.50, 0.85), "I": (0.35, 0.0), "i": (0.25, 0.0),
    "U": (0.30, 0.7), "u": (0.25, 1.0), "y": (0.25, 0.9), "Y": (0.30, 0.7), "W": (0.45, 0.7),
}

#: (openness, rounding, closure) of consonants, by espeak mnemonic base symbol.
_ESPEAK_CONSONANTS: dict[str, tuple[float, float, float]] = {
    "p": (0.0, 0.0, 1.0), "b": (0.0, 0.0, 1.0), "m": (0.0, 0.0, 1.0), "pF": (0.0, 0.0, 1.0),
    "f": (0.10, 0.0, 0.0), "v": (0.10, 0.0, 0.0), "B": (0.10, 0.2, 0.0),
    "s": (0.15, 0.0, 0.0), "z": (0.15, 0.0, 0.0), "ts": (0.15, 0.0, 0.0), "ss": (0.15, 0.0, 0.0),
    "S": (0.20, 0.5, 0.0), "Z": (0.20, 0.5, 0.0), "tS": (0.20, 0.5, 0.0), "dZ": (0.20, 0.5, 0.0),
    "T": (0.20, 0.0, 0.0), "D": (0.20, 0.0, 0.0),
    "t": (0.20, 0.0, 0.0), "d": (0.20, 0.0, 0.0), "n": (0.20, 0.0, 0.0), "l": (0.20, 0.0, 0.0),
    "j": (0.20, 0.0, 0.0), "C": (0.20, 0.0, 0.0), "J": (0.20, 0.0, 0.0),
    "r": (0.30, 0.3, 0.0), "*": (0.30, 0.3, 0.0), "R": (0.35, 0.0, 0.0),
    "k": (0.30, 0.0, 0.0), "g": (0.30, 0.0, 0.0), "N": (0.30, 0.0, 0.0), "x": (0.30, 0.0, 0.0),
    "Q": (0.30, 0.0, 0.0), "G": (0.30, 0.0, 0.0), "c": (0.30, 0.0, 0.0),
    "h": (0.45, 0.0, 0.0), "?": (0.30, 0.0, 0.0), "!": (0.30, 0.0, 0.0),
    "w": (0.15, 1.0, 0.0),
}

#: Lip spreading (0 neutral .. 1 fully spread) of unrounded front vowels and the palatal glide.
_ESPEAK_SPREAD: dict[str, float] = {"i": 1.0, "I": 0.7, "e": 0.6, "E": 0.4, "&": 0.3, "j": 0.5}
ARPABET_SPREAD: dict[str, float] = {"IY": 1.0, "IH": 0.7, "EH": 0.4, "AE": 0.3, "Y": 0.5}

#: ARPAbet-39: (openness, rounding, closure); diphthongs as (start, end) pairs below.
ARPABET: dict[str, tuple[float, float, float]] = {
    "AA": (1.00, 0.0, 0.0), "AE": (0.90, 0.0, 0.0), "AH": (0.75, 0.0, 0.0),
    "AO": (0.70, 0.6, 0.0), "AX": (0.40, 0.0, 0.0), "EH": (0.60, 0.0, 0.0),
    "ER": (0.40, 0.3, 0.0),
    "IH": (0.35, 0.0, 0.0), "IY": (0.25, 0.0, 0.0), "UH": (0.30, 0.7, 0.0),
    "UW": (0.25, 1.0, 0.0),
    "P": (0.0, 0.0, 1.0), "B": (0.0, 0.0, 1.0), "M": (0.0, 0.0, 1.0),
    "F": (0.10, 0.0, 0.0), "V": (0.10, 0.0, 0.0),
    "S": (0.15, 0.0, 0.0), "Z": (0.15, 0.0, 0.0),
    "SH": (0.20, 0.5, 0.0), "ZH": (0.20, 0.5, 0.0), "CH": (0.20, 0.5, 0.0),
    "JH": (0.20, 0.5, 0.0), "TH": (0.20, 0.0, 0.0), "DH": (0.20, 0.0, 0.0),
    "T": (0.20, 0.0, 0.0), "D": (0.20, 0.0, 0.0), "N": (0.20, 0.0, 0.0),
    "L": (0.20, 0.0, 0.0), "Y": (0.20, 0.0, 0.0), "R": (0.30, 0.3, 0.0),
    "K": (0.30, 0.0, 0.0), "G": (0.30, 0.0, 0.0), "NG": (0.30, 0.0, 0.0),
    "HH": (0.45, 0.0, 0.0), "W": (0.15, 1.0, 0.0),
    "sil": (0.0, 0.0, 0.0),
}
ARPABET_DIPHTHONGS: dict[str, tuple[str, str]] = {
    "AY": ("AA", "IH"), "AW": ("AA", "UH"), "OY": ("AO", "IH"), "EY": ("EH", "IY"),
    "OW": ("AO", "UW"),
}
ARPABET_VOWELS = frozenset(
    ["AA", "AE", "AH", "AO", "AX", "EH", "ER", "IH", "IY", "UH", "UW"] + list(ARPABET_DIPHTHONGS)
)


@dataclass(frozen=True)
class PhoneTarget:
    """What the mouth should show during one phone.

    Attributes
    ----------
    open_start, open_end : float
        Openness (0 closed .. 1 wide open) at the start and end of the phone
        (they differ for diphthongs).
    round_start, round_end : float
        Lip rounding (0 spread/neutral .. 1 fully rounded).
    spread_start, spread_end : float
        Lip spreading (i, I, e: 1, 0.7, 0.6 ...).
    closure : bool
        The lips must meet (p, b, m).
    labiodental : bool
        The lower lip goes to the upper teeth (f, v).
    vowel : bool
    pause : bool
    """

    open_start: float
    open_end: float
    round_start: float
    round_end: float
    closure: bool
    vowel: bool
    pause: bool
    spread_start: float = 0.0
    spread_end: float = 0.0
    labiodental: bool = False


_PAUSE = PhoneTarget(0.0, 0.0, 0.0, 0.0, False, False, True)


def _strip_espeak(label: str) -> str:
    """Drop length, nasal, stress and variant marks: ``A:`` -> ``A``, ``n^`` -> ``n``."""
    if label.startswith("a#"):
        return "a#"
    return "".join(ch for ch in label if ch not in ":~-'0123456789;^#,") or label


def espeak_target(label: str) -> PhoneTarget:
    """Target of an espeak-ng phoneme mnemonic (``sil`` or ``_`` for pauses).

    Vowels are sequences of vowel symbols (``aI`` moves from ``a`` to ``I``);
    consonants are looked up whole, then by their first two and first
    characters; anything else is a neutral consonant (0.25 open).
    """
    if label == "sil" or label.startswith("_") or not label:
        return _PAUSE
    if label.startswith("0"):  # the vowel of 'hot' (0 is not a digit mark here)
        core = "0" + _strip_espeak(label[1:]) if len(label) > 1 else "0"
    else:
        core = _strip_espeak(label)
    if core == "a#" or core == "aa":
        o, r = _ESPEAK_VOWELS[core]
        return PhoneTarget(o, o, r, r, False, True, False)
    if core == "@L":  # syllabic l
        core = "@"
    if core and all(ch in _ESPEAK_VOWELS for ch in core):
        o0, r0 = _ESPEAK_VOWELS[core[0]]
        o1, r1 = _ESPEAK_VOWELS[core[-1]]
        return PhoneTarget(o0, o1, r0, r1, False, True, False,
                           _ESPEAK_SPREAD.get(core[0], 0.0), _ESPEAK_SPREAD.get(core[-1], 0.0))
    for key in (core, core[:2], core[:1]):
        if key in _ESPEAK_CONSONANTS:
            o, r, c = _ESPEAK_CONSONANTS[key]
            sp = _ESPEAK_SPREAD.get(key, 0.0)
            return PhoneTarget(o, o, r, r, bool(c), False, False, sp, sp, key in ("f", "v"))
    if core[:1] in _ESPEAK_VOWELS:
        o, r = _ESPEAK_VOWELS[core[0]]
        return PhoneTarget(o, o, r, r, False, True, False)
    return PhoneTarget(0.25, 0.25, 0.0, 0.0, False, False, False)


def arpabet_target(label: str) -> PhoneTarget:
    """Target of an ARPAbet-39 label (stress digits ignored; ``sil``/``sp``/``spn`` = pause).

    The schwa is ``AX`` (or CMUdict's unstressed ``AH0``; ``AXR`` is ``ER``): mid central,
    0.40 open, as espeak's ``@``. A plain ``AH`` is the open-mid vowel of *cut*.
    """
    lab = label.strip().upper()
    lab = "AX" if lab == "AH0" else "ER" if lab == "AXR" else lab.rstrip("012")
    if lab in ("SIL", "SP", "SPN", "", "PAU"):
        return _PAUSE
    if lab in ARPABET_DIPHTHONGS:
        a, b = ARPABET_DIPHTHONGS[lab]
        return PhoneTarget(ARPABET[a][0], ARPABET[b][0], ARPABET[a][1], ARPABET[b][1],
                           False, True, False, ARPABET_SPREAD.get(a, 0.0),
                           ARPABET_SPREAD.get(b, 0.0))
    if lab in ARPABET:
        o, r, c = ARPABET[lab]
        sp = ARPABET_SPREAD.get(lab, 0.0)
        return PhoneTarget(o, o, r, r, bool(c), lab in ARPABET_VOWELS, False, sp, sp,
                           lab in ("F", "V"))
    return PhoneTarget(0.25, 0.25, 0.0, 0.0, False, False, False)


@dataclass(frozen=True)
class FrameTargets:
    """Per-frame targets from a phone alignment.

    Attributes
    ----------
    times : ndarray (T,)
        Frame times, seconds.
    openness, rounding, spread : ndarray (T,)
        Targets, 0..1, smoothed with a Gaussian of ``smooth_s`` (coarticulation
        and the 10-20 ms alignment uncertainty); raw step values in
        ``openness_raw`` / ``rounding_raw``.
    closure, vowel, pause : ndarray bool (T,)
        The frame lies in a p/b/m, a vowel, a pause.
    segments : list of (start_s, end_s, PhoneTarget)
    labiodental : ndarray bool (T,)
        The frame lies in an f or v.
    """

    times: np.ndarray
    openness: np.ndarray
    rounding: np.ndarray
    spread: np.ndarray
    openness_raw: np.ndarray
    rounding_raw: np.ndarray
    closure: np.ndarray
    vowel: np.ndarray
    pause: np.ndarray
    segments: list
    labiodental: np.ndarray


def read_phones(path) -> list[tuple[float, float, str]]:
    """Read ``start_s end_s LABEL`` lines (blank lines skipped; a line without a label: ``""``,
    a pause). A line that does not start with two times raises a one-line LipmotionError that
    names the file and the line."""
    out = []
    try:
        with open(path, encoding="utf-8") as f:
            for n, line in enumerate(f, 1):
                parts = line.split()
                if not parts:
                    continue
                try:
                    start, end = float(parts[0]), float(parts[1])
                except (ValueError, IndexError):
                    raise LipmotionError(f"{path}:{n}: expected 'start_s end_s LABEL', "
                                         f"got {line.rstrip()!r}") from None
                if not (math.isfinite(start) and math.isfinite(end)):
                    raise LipmotionError(f"{path}:{n}: the times must be finite numbers, "
                                         f"got {line.rstrip()!r}")
                out.append((start, end, parts[2] if len(parts) > 2 else ""))
    except UnicodeDecodeError as exc:
        raise LipmotionError(f"{path}: not UTF-8 text (byte {exc.start}); a .phones file is "
                             "'start_s end_s LABEL' lines") from None
    except OSError as exc:
        raise LipmotionError(f"{path}: cannot read it ({exc.strerror or exc})") from None
    return out


def frame_targets(phones: list[tuple[float, float, str]], times: np.ndarray,
                  labels: str = "arpabet", smooth_s: float = 0.02) -> FrameTargets:
    """Per-frame targets at ``times`` from ``(start_s, end_s, label)`` phones.

    Parameters
    ----------
    labels : {"arpabet", "espeak"}
    smooth_s : float
        Standard deviation of the Gaussian applied to openness and rounding, s.
        Frames outside every phone count as pause.
    """
    times = np.asarray(times, dtype=np.float64)
    lookup = arpabet_target if labels == "arpabet" else espeak_target
    segs = [(s, e, lookup(lab)) for s, e, lab in phones]
    T = times.size
    op = np.zeros(T)
    ro = np.zeros(T)
    sp = np.zeros(T)
    cl = np.zeros(T, bool)
    ld = np.zeros(T, bool)
    vo = np.zeros(T, bool)
    pa = np.ones(T, bool)
    for s, e, tg in segs:
        m = (times >= s) & (times < e)
        if not m.any():
            continue
        frac = (times[m] - s) / max(e - s, 1e-9)
        op[m] = tg.open_start + (tg.open_end - tg.open_start) * frac
        ro[m] = tg.round_start + (tg.round_end - tg.round_start) * frac
        sp[m] = tg.spread_start + (tg.spread_end - tg.spread_start) * frac
        cl[m] = tg.closure
        ld[m] = tg.labiodental
        vo[m] = tg.vowel
        pa[m] = tg.pause
    if smooth_s > 0 and T > 1:
        dt = float(np.median(np.diff(times)))
        sig = smooth_s / dt
        half = int(np.ceil(3 * sig))
        k = np.exp(-0.5 * (np.arange(-half, half + 1) / sig) ** 2)
        k /= k.sum()
        ops = np.convolve(np.pad(op, half, mode="edge"), k, mode="valid")
        ros = np.convolve(np.pad(ro, half, mode="edge"), k, mode="valid")
        sps = np.convolve(np.pad(sp, half, mode="edge"), k, mode="valid")
    else:
        ops, ros, sps = op.copy(), ro.copy(), sp.copy()
    return FrameTargets(times, ops, ros, sps, op, ro, cl, vo, pa, segs, ld)
