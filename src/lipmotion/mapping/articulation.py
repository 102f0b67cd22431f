"""Articulatory targets -> control targets (11 contractions + jaw angle).

The frame model gives five numbers per frame in 0..1: ``open``, ``round``,
``spread``, ``closure`` and ``labiodental`` (0 from a four-output model). They become muscle contractions and a jaw angle
by a fixed, symmetric, linear recipe (after the visible effects in PAPER.md's
muscle table and the jaw facts in FACE.md)::

    k      = clip((closure - 0.10) / 0.30, 0, 1) (closure sharpened)
    f      = clip((labiodental - 0.20) / 0.30, 0, 1)  (f/v sharpened)
    o      = open * (1 - k) * (1 - 0.6 f)         (a closure wins over opening; f/v nearly shut)
    theta  = jaw_max_deg * o                      (jaw: 11 degrees at full opening)
    depressor_labii_inferioris = 0.463 * o * (1 - f)  (lower lip drops, not on f/v)
    levator_labii_superioris   = 0.234 * o + 0.328 f  (upper lip rises; on f/v off the lower
                                                       lip, baring the upper teeth on it)
    depressor_anguli_oris      = 0.10 * o * (1 - spread)
    orbicularis_oris           = 0.75 * round                    (rounding)
    risorius                   = 0.297 * spread * (1 - round)    (mouth widens)
    zygomaticus_major          = 0.172 * spread                  (corners rise a little)

A speaker profile scales ``open``, ``round`` and ``spread`` (gains) and sets
``jaw_max_deg``. All-zero targets give V = 0 exactly.

Neither the rounding nor the spreading gets a curve: those that scored better only hid
spreading from a measure that did not see it. A closure shuts the jaw and leaves the lips at
rest, where they meet; no muscle presses them (on the built-in head the sphincter purses the
mouth, so a press read as a pout). Both: docs/experiments.md.
"""

from __future__ import annotations

import numpy as np

from ..controls import CONTROL_NAMES, N_MUSCLES

#: Jaw angle at full opening, degrees (FACE.md: speech uses about 2-15 degrees).
JAW_MAX_DEG: float = 11.0

#: Coefficients of the recipe above.
COEFFICIENTS: dict[str, float] = {
    # the lip openers and the spreading muscles part and widen the built-in head's mouth as
    # much as before the muscles' refits (with the skin sheet, then with each zone's reach;
    # docs/face-model.md)
    "depressor_labii_inferioris": 0.463,
    "levator_labii_superioris": 0.234,
    "depressor_anguli_oris": 0.10,
    # the sphincter narrows the built-in head's mouth as much per unit of rounding as before
    # its refit with the lip roll and the upper lip's smaller push (docs/face-model.md)
    "orbicularis_round": 0.75,
    "risorius": 0.297,
    "zygomaticus_major": 0.172,
}

#: The closure output is sharpened: below CLOSURE_LOW no closure, above CLOSURE_HIGH full. The
#: lowest thresholds of those tried that keep the natural-speech dev set's vowels open (>= 0.95,
#: offline and causal): lower ones take close vowels for closures (docs/experiments.md).
CLOSURE_LOW: float = 0.10
CLOSURE_HIGH: float = 0.40
#: The labiodental (f, v) output is sharpened the same way between these.
LABIODENTAL_LOW: float = 0.20
LABIODENTAL_HIGH: float = 0.50
#: How far f/v shut the opening, and how far they raise the upper lip (levator contraction).
LABIODENTAL_SHUT: float = 0.6
LABIODENTAL_LEVATOR: float = 0.328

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
