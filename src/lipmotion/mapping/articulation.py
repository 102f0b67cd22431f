"""Articulatory targets -> control targets (11 contractions + jaw angle).

The frame model gives five numbers per frame in 0..1: ``open``, ``round``,
``spread``, ``closure`` and ``labiodental`` (0 from a four-output model). They become muscle contractions and a jaw angle
by a fixed, symmetric, linear recipe (after the visible effects in PAPER.md's
muscle table and the jaw facts in FACE.md)::

    k      = clip((closure - 0.10) / 0.30, 0, 1) (closure sharpened)
    f      = clip((labiodental - 0.20) / 0.30, 0, 1)  (f/v sharpened)
    o      = open * (1 - k) * (1 - 0.6 f)         (a closure wins over opening; f/v nearly shut)
    theta  = jaw_max_deg * o                      (jaw: 11 degrees at full opening)
    depressor_labii_inferioris = 0.45 * o * (1 - f)   (lower lip drops, not on f/v)
    levator_labii_superioris   = 0.25 * o + 0.35 f    (upper lip rises; on f/v off the lower
                                                       lip, baring the upper teeth on it)
    depressor_anguli_oris      = 0.10 * o * (1 - spread)
    orbicularis_oris           = 0.85 * round                    (rounding)
    risorius                   = 0.55 * spread * (1 - round)     (mouth widens)
    zygomaticus_major          = 0.15 * spread                   (corners rise a little)

A speaker profile scales ``open``, ``round`` and ``spread`` (gains) and sets
``jaw_max_deg``. All-zero targets give V = 0 exactly.

Neither the rounding nor the spreading gets a curve, though the benchmark would score
some: its rounding is 1 - mouth width, and it has no measure of spreading, so any less
visible spreading scores better. On the dev sets of ``benchmarks/accuracy.py --no-peers
--dev`` (no retraining), a curve on the spreading (``spread ** 1.5``, ``** 2``, ``** 3``)
gives D 0.7318, 0.7327, 0.7336 against 0.7283, still rising; a concave curve on the
rounding (``round ** 0.8``) gives 0.7301, every dev set up (0.7: 0.7297, 0.6: 0.7280,
1.5: 0.7170), but only because it narrows the spread vowels too, where the network's
rounding is small but not 0: with the spreading switched off it loses (D 0.7338 against
0.7378 for the linear recipe). Both gains are the measure's blind spot, not better lips.
(These D are with ``r_round``; the benchmark's ``r_shape``, which D uses since, scores the
spreading too, so that blind spot is gone from D.)

A closure shuts the jaw and leaves the lips at rest, where they meet; no
muscle presses them. An earlier recipe added ``0.20 * k`` of orbicularis oris
on closures as a lip press, but on the built-in head the sphincter narrows and
purses the mouth (5 % narrower, the width of a rounding of 0.23) without
changing the lip gap, so p, b and m read as a pout, which bilabials are not.
Dropped, with no retraining (the network is upstream): on the dev sets of
``benchmarks/accuracy.py --dev``, rounding rose on all four (natural Russian
0.486 -> 0.526 offline, 0.462 -> 0.498 causal), nothing else moved, and D4 went
0.7289 -> 0.7370 (0.7341 with half the press).
"""

from __future__ import annotations

import numpy as np

from ..controls import CONTROL_NAMES, N_MUSCLES

#: Jaw angle at full opening, degrees (FACE.md: speech uses about 2-15 degrees).
JAW_MAX_DEG: float = 11.0

#: Coefficients of the recipe above.
COEFFICIENTS: dict[str, float] = {
    "depressor_labii_inferioris": 0.45,
    "levator_labii_superioris": 0.25,
    "depressor_anguli_oris": 0.10,
    "orbicularis_round": 0.85,
    "risorius": 0.55,
    "zygomaticus_major": 0.15,
}

#: The closure output is sharpened: below CLOSURE_LOW no closure, above CLOSURE_HIGH full.
#: Chosen on the dev sets of ``benchmarks/accuracy.py --dev`` (never the real test speech): the
#: lowest thresholds of those tried (0.2/0.7, 0.15/0.6, 0.15/0.5, 0.12/0.45, 0.1/0.4) that keep
#: the natural-speech dev set's vowels open (>= 0.95, offline and causal). For the shipped model
#: 0.1/0.4: with the offline mode taking the jaw 1 frame ahead and the lips 2 (:mod:`.mapper`),
#: its natural-speech vowels open are 0.955 offline and 0.956 causal at 0.1/0.4 (0.966 at
#: 0.12/0.45), and from 0.12/0.45 closures go 0.944 -> 0.958 on natural Russian speech, 0.992 ->
#: 1.000 on the Italian set and 0.814 -> 0.851 through channels (D4 0.7421 -> 0.7464). Before
#: that anticipation, the same network allowed 0.12/0.45 (0.1/0.4 gave 0.945 offline); the
#: model before it 0.15/0.5 (0.12/0.45 gave 0.947), and for the one before that, from 0.15/0.6,
#: closures went 0.80 -> 0.87 on natural Russian speech. The natural English dev set added since
#: (``dev-en``) keeps the rule at 0.1/0.4 too: vowels open 0.953 offline, 0.951 causal.
#:
#: Most vowel frames that fail to open are closures the network reads into a close vowel (on the
#: dev sets, 77-92 % of the failing frames have the closure sharpened above 0.05: u and i of
#: natural English and Russian, o and u of the Italian set). A closure discounted by the network's
#: own openness or rounding (``closure - b * open``, ``closure - b * round``, then sharpened; no
#: retraining) only moves along the same trade of vowels against closures: at thresholds that
#: keep natural Russian vowels open at 0.955, ``b = 0.25`` on the openness gave D 0.7413 (0.05/0.35)
#: against 0.7407, and ``b = 0.5`` on the rounding 0.7387 (0.06/0.33); the vowels that the closure
#: takes look like closures in loudness, relative level and envelope dip too.
CLOSURE_LOW: float = 0.10
CLOSURE_HIGH: float = 0.40
#: The labiodental (f, v) output is sharpened the same way between these.
LABIODENTAL_LOW: float = 0.20
LABIODENTAL_HIGH: float = 0.50
#: How far f/v shut the opening, and how far they raise the upper lip (levator contraction).
LABIODENTAL_SHUT: float = 0.6
LABIODENTAL_LEVATOR: float = 0.35

_IDX = {name: i for i, name in enumerate(CONTROL_NAMES)}


def control_targets(art: np.ndarray, jaw_max_deg: float = JAW_MAX_DEG,
                    gains: dict[str, float] | None = None) -> np.ndarray:
    """Map articulatory targets (T, 5: open, round, spread, closure, labiodental; or T, 4 without
    the last) to controls (T, 12).

    Columns of the result follow :data:`~lipmotion.controls.CONTROL_NAMES`
    (11 contractions, then the jaw angle in degrees).
    """
    art = np.asarray(art, dtype=np.float64)
    g = {"open": 1.0, "round": 1.0, "spread": 1.0} | (gains or {})
    op = np.clip(art[:, 0] * g["open"], 0.0, 1.0)
    rd = np.clip(art[:, 1] * g["round"], 0.0, 1.0)
    sp = np.clip(art[:, 2] * g["spread"], 0.0, 1.0)
    cl = np.clip((art[:, 3] - CLOSURE_LOW) / (CLOSURE_HIGH - CLOSURE_LOW), 0.0, 1.0)
    fv = (np.clip((art[:, 4] - LABIODENTAL_LOW) / (LABIODENTAL_HIGH - LABIODENTAL_LOW), 0.0, 1.0)
          if art.shape[1] > 4 else np.zeros(art.shape[0])) * (1.0 - cl)
    o = op * (1.0 - cl) * (1.0 - LABIODENTAL_SHUT * fv)
    c = COEFFICIENTS
    out = np.zeros((art.shape[0], N_MUSCLES + 1))

    def both(stem: str, value: np.ndarray) -> None:
        out[:, _IDX[f"{stem}_left"]] = value
        out[:, _IDX[f"{stem}_right"]] = value

    both("depressor_labii_inferioris", c["depressor_labii_inferioris"] * o * (1.0 - fv))
    both("levator_labii_superioris", c["levator_labii_superioris"] * o + LABIODENTAL_LEVATOR * fv)
    both("depressor_anguli_oris", c["depressor_anguli_oris"] * o * (1.0 - sp))
    both("risorius", c["risorius"] * sp * (1.0 - rd))
    both("zygomaticus_major", c["zygomaticus_major"] * sp)
    out[:, _IDX["orbicularis_oris"]] = c["orbicularis_round"] * rd
    out[:, _IDX["jaw_angle"]] = float(jaw_max_deg) * o
    return out
