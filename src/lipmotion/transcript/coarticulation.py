"""Phones -> articulatory targets per frame, by coarticulation (Cohen and Massaro 1993).

Each phone segment i has a target T_ik for every articulatory parameter k (``open``, ``round``,
``spread``, from the phone table of :mod:`lipmotion.mapping.phones`; diphthongs as two halves)
and a dominance over time

    D_ik(t) = alpha_ik * exp(-d_i(t) / tau_ik)

where d_i(t) is the distance in seconds from t to the segment (0 inside it), and tau_ik may be
longer before the segment than after it (anticipation; Cohen and Massaro's two rates). The parameter at
time t is the dominance-weighted mean of all targets, sum_i D_ik T_ik / sum_i D_ik, so a phone
with little dominance over a parameter (a t or an s over the lips' rounding) takes its value
from its neighbours: the rounding of *strew*'s u is anticipated across s, t and r.

=================  ==============  ===============  ===============
class              open (a, tau)   round (a, tau)   spread (a, tau)
=================  ==============  ===============  ===============
vowel              1.0, 15 ms      1.0, 20/60 ms    1.0, 20 ms
p b m (closure)    1.0, 15 ms      0.3, 20 ms       0.3, 20 ms
f v (labiodental)  1.0, 15 ms      0.3, 20 ms       0.3, 20 ms
w, sh-like rounded 1.0, 15 ms      1.0, 20/60 ms    0.6, 20 ms
other consonant    1.0, 15 ms      0.5, 20 ms       1.0, 20 ms
pause              1.0, 15 ms      0.6, 20 ms       0.6, 20 ms
=================  ==============  ===============  ===============

(20/60 ms: 20 ms after the segment, 60 ms before it, :data:`ROUND_AHEAD_S`.) Every phone has
full dominance over its own opening, with short tails (15 ms: the opening
follows the phones closely, as the jaw does); a consonant that does not use the lips has half a
vowel's dominance over their rounding, so a rounded vowel's rounding reaches into the consonants
before it, and keeps its own spreading (less dominance there blurred the rounding on the dev
sets: speechocean762 r_round 0.619 at 0.08 and 0.15, against 0.665; docs/experiments.md). The
time constants were chosen on the dev sets (``benchmarks/accuracy.py --dev --transcript``,
Festival's Italian speakers and speechocean762's dev speakers with their own phones): longer
tails (30-120 ms) blurred the opening (r_open 0.90 against 0.97) and the rounding.

``closure`` and ``labiodental`` are not blended: they are 1 inside every p/b/m (f/v)
segment, so the lips always meet on p, b and m (the articulation's closure rule shuts the
jaw and the openers there).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..mapping.phones import PhoneTarget, arpabet_target, espeak_target


@dataclass(frozen=True)
class Dominance:
    """Dominance of one phone class over (open, round, spread): magnitudes, time constants after
    the segment (carry-over), and before it (anticipation; default: the same), seconds."""

    alpha: tuple[float, float, float]
    tau: tuple[float, float, float]
    tau_ahead: tuple[float, float, float] | None = None


#: How far ahead a vowel's (or w's) rounding reaches, seconds: the time constant of its
#: dominance over the rounding before the segment (anticipation across consonants). On the dev
#: sets with their own phones it costs a little of r_round, which scores against step targets
#: (Festival Italian 0.769 at 20 ms, 0.765 at 60 ms, 0.743 at 100 ms; speechocean762 0.671,
#: 0.653, 0.637); 60 ms rounds the t of *strew*, 80 ms before the u, by about 0.3.
ROUND_AHEAD_S = 0.060

#: The dominance table of the module notes.
DOMINANCE: dict[str, Dominance] = {
    "vowel": Dominance((1.0, 1.0, 1.0), (0.015, 0.020, 0.020), (0.015, ROUND_AHEAD_S, 0.020)),
    "closure": Dominance((1.0, 0.3, 0.3), (0.015, 0.020, 0.020)),
    "labiodental": Dominance((1.0, 0.3, 0.3), (0.015, 0.020, 0.020)),
    "rounded": Dominance((1.0, 1.0, 0.6), (0.015, 0.020, 0.020), (0.015, ROUND_AHEAD_S, 0.020)),
    "consonant": Dominance((1.0, 0.5, 1.0), (0.015, 0.020, 0.020)),
    "pause": Dominance((1.0, 0.6, 0.6), (0.015, 0.020, 0.020)),
}


def phone_class(t: PhoneTarget) -> str:
    """The row of :data:`DOMINANCE` of a phone target."""
    if t.pause:
        return "pause"
    if t.vowel:
        return "vowel"
    if t.closure:
        return "closure"
    if t.labiodental:
        return "labiodental"
    if max(t.round_start, t.round_end) >= 0.5:
        return "rounded"
    return "consonant"


@dataclass(frozen=True)
class Articulation:
    """Articulatory targets per frame from phones (before the muscles).

    Attributes
    ----------
    times : ndarray (T,)
        Frame times, seconds.
    art : ndarray (T, 5)
        open, round, spread, closure, labiodental, each 0..1: the input of
        :func:`lipmotion.mapping.articulation.control_targets`.
    pause : ndarray bool (T,)
        The frame lies in a pause of the phones.
    vowel : ndarray bool (T,)
        The frame lies in a vowel.
    """

    times: np.ndarray
    art: np.ndarray
    pause: np.ndarray
    vowel: np.ndarray


def _segments(phones, labels: str) -> list[tuple[float, float, np.ndarray, str, PhoneTarget]]:
    """(start, end, [open, round, spread], class, target); diphthongs split into two halves."""
    lookup = arpabet_target if labels == "arpabet" else espeak_target
    out = []
    for s, e, lab in phones:
        if e <= s:
            continue
        t = lookup(lab)
        cls = phone_class(t)
        a = np.array([t.open_start, t.round_start, t.spread_start])
        b = np.array([t.open_end, t.round_end, t.spread_end])
        if np.allclose(a, b):
            out.append((s, e, a, cls, t))
        else:
            m = 0.5 * (s + e)
            out.append((s, m, a, cls, t))
            out.append((m, e, b, cls, t))
    return out


def articulate(phones: list[tuple[float, float, str]], times: np.ndarray,
               labels: str = "arpabet") -> Articulation:
    """Dominance-blended articulatory targets at ``times`` (seconds) from ``(start_s, end_s,
    label)`` phones (module notes). Frames outside every phone count as pause.

    Parameters
    ----------
    phones : list of (float, float, str)
    times : ndarray (T,)
    labels : {"arpabet", "espeak"}
    """
    times = np.asarray(times, np.float64)
    T = times.size
    segs = _segments(phones, labels)
    num = np.zeros((T, 3))
    den = np.full((T, 3), 1e-9)
    closure = np.zeros(T)
    labio = np.zeros(T)
    pause = np.ones(T, bool)
    vowel = np.zeros(T, bool)
    reach = 5.0  # time constants beyond which a dominance is negligible (e^-5)
    for s, e, target, cls, t in segs:
        dom = DOMINANCE[cls]
        tau = np.array(dom.tau)
        ahead = np.array(dom.tau_ahead or dom.tau)
        lo = np.searchsorted(times, s - reach * ahead.max())
        hi = np.searchsorted(times, e + reach * tau.max())
        tt = times[lo:hi]
        before = np.maximum(s - tt, 0.0)[:, None]
        after = np.maximum(tt - e, 0.0)[:, None]
        w = np.array(dom.alpha) * np.exp(-before / ahead - after / tau)
        num[lo:hi] += w * target
        den[lo:hi] += w
        inside = slice(np.searchsorted(times, s), np.searchsorted(times, e))
        if t.closure:
            closure[inside] = 1.0
        if t.labiodental:
            labio[inside] = 1.0
        pause[inside] = t.pause
        vowel[inside] = t.vowel
    art = np.column_stack([num / den, closure, labio])
    return Articulation(times, np.clip(art, 0.0, 1.0), pause, vowel)
