"""Rhubarb Lip Sync's mouth cues and file formats, chosen from lipmotion's lip state.

Rhubarb Lip Sync (D. S. Wolf) turns speech into a sequence of mouth cues: one of
six basic mouth shapes A-F and three optional extended shapes G, H, X, each with
a start and end time in centiseconds. Animators draw those shapes, and tools
(After Effects, Moho, OpenToonz, Spine, Godot and Unity importers, ...) read
Rhubarb's TSV, JSON, XML and Moho ``.dat`` files. lipmotion writes the same
files, field for field, so anything that reads Rhubarb's files reads these.

Shapes (Rhubarb's README) and how lipmotion chooses them
--------------------------------------------------------
lipmotion recognises no phonemes; it reads the lip state of the driven face
(:class:`~lipmotion.export.base.LipState`, sampled every centisecond): the lip
gap g beyond its rest gap and mouth width w (both over the rig's face size; w = 1 at rest), the lip
protrusion p, the contractions and the jaw angle.

=====  ================================  ========================================
A      closed, slight pressure (P B M)   the lips closed while the face is active:
                                         g <= max(0.03, 15 % of the recording's
                                         open g) (``LipState.lips_closed``)
B      slightly open, teeth together     0.04 <= g < 0.12
C      open (EH, AE)                     0.12 <= g < 0.25
D      wide open (AA)                    g >= 0.25
E      slightly rounded (AO, ER)         0.5 <= rounding < 1 and g >= 0.04, or
                                         rounding >= 1 and g >= 0.25
F      puckered (UW, OW, W)              rounding >= 1 and g < 0.25
G      F/V, lower lip to upper teeth     see below (extended)
H      L, tongue behind upper teeth      see below (extended)
X      idle, relaxed and closed          the face at rest (extended)
=====  ================================  ========================================

rounding = max((1 - w) / 0.15, p / 0.10): 0.5 is a mouth 7.5 % narrower than at
rest or lips 5 % of the face size forward, 1 is 15 % narrower or 10 % forward.
"Active" means some contraction >= 0.1 or a jaw angle >= 1.5 degrees; below
that the face is at (or returning to) its rest pose, V = 0, which the paper
makes the silent face, and the shape is X. Every threshold on g and on
rounding has a hysteresis band (0.01 on g, 0.1 on rounding): a value must
pass the threshold by the band to change the shape, so a value hovering at a
boundary does not flicker between two shapes.

G and H depend on what the lip model cannot show, so they are approximations
that fire only when the state supports them:

* G (F/V): lipmotion's muscles cannot lift the lower lip to the upper teeth.
  What it can show is the upper lip raised off a nearly closed mouth, which
  the mapping makes for f and v (its labiodental output,
  :mod:`lipmotion.mapping.articulation`): G is
  chosen when the mean levator labii superioris contraction is >= 0.3 and at
  least twice the mean depressor labii inferioris, the jaw is under 6 degrees,
  the lips are not rounded and g < 0.12 (A or B otherwise).
* H (long L): there is no tongue in the model. H is chosen for an open mouth
  (the C range) that is spread, w >= 1.05, the lip posture of L and of open
  front vowels; drop H from ``extended_shapes`` to get C instead.

With a transcript (``LipSyncResult.alignment``, :mod:`lipmotion.transcript`), the phones set
three shapes outright wherever the transcript drives the mouth and the face is active
(:func:`apply_phone_shapes`): A on p, b, m (also in a stop's silent closure, where the face is at
rest), G on f, v, and H on l; the lip state chooses the others as above.

Timing, like Rhubarb's
----------------------
All times are whole centiseconds (Rhubarb's unit), so every written time has
two decimals; the duration is truncated to a centisecond, as Rhubarb does.
After the per-centisecond classification:

1. Cues shorter than 7 cs (Rhubarb's ``minShapeDuration``) are removed,
   shortest first. A short closure among open shapes or a short opening
   between closures (a P/B/M or a syllable) is kept and lengthened to 7 cs,
   preferably to the left (anticipation, at most 6 cs, Rhubarb's
   ``maxExtensionDuration``) then to the right, taking time from neighbours
   that stay >= 7 cs; a closure takes it even if a neighbour then falls
   short (that neighbour is joined to the next), so every P/B/M the mesh
   closes for keeps its A. Any other short cue joins the neighbour of the same
   kind (idle / closed / open) or else the one closest in Rhubarb's effort
   matrix. Short pauses between two shapes are kept.
2. Pauses stay X, the face at rest, as long as they are. Rhubarb holds or
   relaxes a pause under 35 cs (``animatePauses``) because it guesses the
   mouth; lipmotion's face is at rest there (a rest under 12 cs inside
   speech is no pause but a closure or a stop: :attr:`LipState.speaking`),
   and the cues show what the face does.
3. Shapes outside ``extended_shapes`` become their basic shape (G -> A, H -> C,
   X -> A, Rhubarb's ``getBasicShape``), equal neighbours are joined, and
   step 1 runs once more, so every cue lasts >= 7 cs (unless there is only
   one). G and H are already replaced before step 1 (as Rhubarb converts its
   shape rules to the target set first); X only here.

The cues tile [0, duration] without gaps. Rhubarb also inserts tween shapes
(e.g. C between D and A); lipmotion's shapes come from a continuous lip
state, which passes through the in-between openings by itself, so no tweens
are added.

Files (Rhubarb's exporters, ``rhubarb/src/exporters``)
------------------------------------------------------
* ``rhubarb-tsv``: one ``start<TAB>shape`` line per cue, then a last line
  with the end time and the closed mouth (X, or A without X).
* ``rhubarb-json``: ``{"metadata": {"soundFile", "duration"}, "mouthCues":
  [{"start", "end", "value"}]}`` in Rhubarb's own layout and number format.
* ``rhubarb-xml``: ``<rhubarbResult><metadata><soundFile/><duration/>
  </metadata><mouthCues><mouthCue start= end=>shape</mouthCue>...``.
* ``moho-dat``: Moho / OpenToonz switch data: ``MohoSwitch1``, then
  ``frame shape`` lines; frame numbers are 1 + floor(time * frame rate),
  24 frames/s by default (24..100 allowed), a cue starting in the same frame
  as the previous one is skipped, and the last line closes the mouth at the
  end frame. ``preston_blair=True`` writes MBP etc E AI O U FV L rest.
"""

from __future__ import annotations

import heapq
import math
from dataclasses import dataclass
from typing import ClassVar, NamedTuple

import numpy as np

from ..errors import LipmotionError
from ..mapping.phones import arpabet_target, espeak_target
from ..result import LipSyncResult
from .base import Exporter, LipState, require_mouth

#: Rhubarb's mouth shapes, in its enum order.
SHAPES: tuple[str, ...] = ("A", "B", "C", "D", "E", "F", "G", "H", "X")
#: The six basic shapes, always available.
BASIC_SHAPES: str = "ABCDEF"
#: The optional extended shapes (Rhubarb's ``--extendedShapes``).
EXTENDED_SHAPES: str = "GHX"
#: Default set of extended shapes, as Rhubarb's.
DEFAULT_EXTENDED_SHAPES: str = "GHX"

#: Rhubarb's getBasicShape: the basic shape each shape falls back to.
BASIC_SHAPE_OF: dict[str, str] = {
    "A": "A", "B": "B", "C": "C", "D": "D", "E": "E", "F": "F", "G": "A", "H": "C", "X": "A",
}
#: Rhubarb's effort matrix: for each shape, all shapes from least to most effort.
EFFORT_ORDER: dict[str, str] = {
    "A": "AXGBCHEDF",
    "B": "BGAXCHEDF",
    "C": "CHBGDAXEF",
    "D": "DCHBGAXEF",
    "E": "ECHBGAXDF",
    "F": "FBGAXCHED",
    "G": "GABCHXEDF",
    "H": "HCBGDAXEF",
    "X": "XAGBCHEDF",
}
#: Preston Blair names of the shapes (Rhubarb's ``--datUsePrestonBlair``).
PRESTON_BLAIR_NAMES: dict[str, str] = {
    "A": "MBP", "B": "etc", "C": "E", "D": "AI", "E": "O", "F": "U", "G": "FV", "H": "L",
    "X": "rest",
}

# --- classification thresholds (see the module docstring) -----------------------------
#: Lip gap / face size at the A|B, B|C and C|D boundaries.
GAP_THRESHOLDS: tuple[float, float, float] = (0.04, 0.12, 0.25)
#: Hysteresis half-band on the lip gap.
GAP_HYSTERESIS: float = 0.01
#: Narrowing (1 - width) that counts as rounding 1.
ROUND_NARROWING: float = 0.15
#: Protrusion / face size that counts as rounding 1.
ROUND_PROTRUSION: float = 0.10
#: Rounding at the none|E and E|F boundaries.
ROUND_THRESHOLDS: tuple[float, float] = (0.5, 1.0)
#: Hysteresis half-band on rounding.
ROUND_HYSTERESIS: float = 0.1
#: Mouth width (over rest) from which an open mouth counts as spread (H).
SPREAD_WIDTH: float = 1.05
#: G (F/V): levator contraction, levator / depressor ratio, largest jaw angle (degrees).
G_LEVATOR: float = 0.3
G_RATIO: float = 2.0
G_MAX_JAW_DEG: float = 6.0

# --- timing (centiseconds), Rhubarb's constants -----------------------------------------
#: Shortest cue (Rhubarb's minShapeDuration, 7 cs).
MIN_CUE_CS: int = 7
#: Largest anticipation when a short cue is lengthened (Rhubarb's maxExtensionDuration).
MAX_EXTENSION_CS: int = 6

#: Moho .dat frame rate bounds and default (Rhubarb's DatExporter, --datFrameRate).
DAT_MIN_FPS: float = 24.0
DAT_MAX_FPS: float = 100.0
DAT_DEFAULT_FPS: float = 24.0


class MouthCue(NamedTuple):
    """One mouth cue: ``value`` from ``start`` to ``end`` seconds (multiples of 0.01)."""

    start: float
    end: float
    value: str


def parse_extended_shapes(extended_shapes: str | None) -> frozenset[str]:
    """The target shape set: A-F plus the extended shapes named (any of "GHX").

    Raises :class:`LipmotionError` for a letter that is not G, H or X.
    """
    if extended_shapes is None:
        extended_shapes = DEFAULT_EXTENDED_SHAPES
    letters = str(extended_shapes).upper().replace(" ", "").replace(",", "")
    bad = sorted({c for c in letters if c not in EXTENDED_SHAPES})
    if bad:
        raise LipmotionError(
            f"extended shapes {extended_shapes!r}: {''.join(bad)} is not an extended mouth shape; "
            f"use any of {EXTENDED_SHAPES!r} (or \"\" for the six basic shapes)"
        )
    return frozenset(BASIC_SHAPES) | frozenset(letters)


def to_target_shape(shape: str, targets: frozenset[str]) -> str:
    """Rhubarb's convertToTargetShapeSet for one shape."""
    return shape if shape in targets else BASIC_SHAPE_OF[shape]


# --- classification ----------------------------------------------------------------------


def _level(value: float, previous: int, thresholds, band: float) -> int:
    """Index of the band ``value`` falls in, with hysteresis around ``previous``.

    The level rises past threshold k only when ``value >= thresholds[k] + band``
    and falls below it only when ``value < thresholds[k] - band``.
    """
    level = previous
    while level < len(thresholds) and value >= thresholds[level] + band:
        level += 1
    while level > 0 and value < thresholds[level - 1] - band:
        level -= 1
    return level


def classify_shapes(state: LipState) -> list[str]:
    """One Rhubarb shape (A-H or X) per sample of ``state``, with hysteresis.

    See the module docstring for the table. The result uses all nine shapes;
    :func:`mouth_cues` maps it onto the chosen shape set.
    """
    n = state.times.size
    active = state.speaking
    closed = state.lips_closed()
    opening = state.opening
    rounding = np.maximum(
        (1.0 - state.width) / ROUND_NARROWING, state.protrusion / ROUND_PROTRUSION
    )
    levator = state.pair("levator_labii_superioris")
    depressor = state.pair("depressor_labii_inferioris")
    g_pose = (
        (levator >= G_LEVATOR)
        & (levator >= G_RATIO * np.maximum(depressor, 0.0))
        & (np.abs(state.jaw_angle) < G_MAX_JAW_DEG)
    )
    shapes: list[str] = []
    gap_level = int(np.searchsorted(GAP_THRESHOLDS, opening[0], side="right")) if n else 0
    round_level = int(np.searchsorted(ROUND_THRESHOLDS, rounding[0], side="right")) if n else 0
    for i in range(n):
        gap_level = _level(opening[i], gap_level, GAP_THRESHOLDS, GAP_HYSTERESIS)
        round_level = _level(rounding[i], round_level, ROUND_THRESHOLDS, ROUND_HYSTERESIS)
        if not active[i]:
            shapes.append("X")
        elif round_level == 0 and gap_level <= 1 and g_pose[i]:
            shapes.append("G")
        elif closed[i]:
            shapes.append("A")
        elif round_level == 2:
            shapes.append("F" if gap_level <= 2 else "E")
        elif round_level == 1:
            shapes.append("A" if gap_level == 0 else "E")
        elif gap_level == 0:
            shapes.append("A")
        elif gap_level == 1:
            shapes.append("B")
        elif gap_level == 2:
            shapes.append("H" if state.width[i] >= SPREAD_WIDTH else "C")
        else:
            shapes.append("D")
    return shapes


#: Shapes the transcript's phones set outright (:func:`apply_phone_shapes`).
PHONE_SHAPES = {"closure": "A", "labiodental": "G", "lateral": "H"}


def phone_shape(label: str, labels: str) -> str | None:
    """The shape a phone sets whatever the lip state: A for p/b/m, G for f/v, H for l (ARPAbet
    ``L`` or espeak-ng ``l``); None for any other phone."""

    t = (arpabet_target if labels == "arpabet" else espeak_target)(label)
    if t.closure:
        return PHONE_SHAPES["closure"]
    if t.labiodental:
        return PHONE_SHAPES["labiodental"]
    base = label.strip().upper().rstrip("012") if labels == "arpabet" else label.strip()[:1]
    return PHONE_SHAPES["lateral"] if base in ("L", "l") else None


def apply_phone_shapes(shapes: list[str], active: np.ndarray, alignment,
                       times: np.ndarray) -> list[str]:
    """``shapes`` with the transcript's p/b/m, f/v and l (:func:`phone_shape`) set from the
    aligned phones, where the transcript drives the mouth and the face is active (p/b/m: also
    where it is at rest, the silent closure of a stop).

    ``alignment`` is a :class:`lipmotion.transcript.TranscriptAlignment` (its ``phones``,
    ``labels`` and per-frame ``weight`` at 100 frames/s; weight >= 0.5: the transcript drives);
    ``times`` are the samples' times, seconds.
    """
    out = list(shapes)
    weight = np.asarray(alignment.weight, float)
    frame = np.clip(np.round(times * 100.0).astype(int), 0, max(weight.size - 1, 0))
    drives = weight[frame] >= 0.5 if weight.size else np.zeros(times.size, bool)
    for start, end, label in alignment.phones:
        shape = phone_shape(label, alignment.labels)
        if shape is None:
            continue
        lo, hi = np.searchsorted(times, start), np.searchsorted(times, end)
        for i in range(lo, hi):
            # a p/b/m is A even where the face is at rest (a stop's silent closure)
            if drives[i] and (active[i] or shape == PHONE_SHAPES["closure"]):
                out[i] = shape
    return out


# --- timing ----------------------------------------------------------------------------

def _kind(shape: str) -> str:
    """Rhubarb's MouthState: idle (X), closed (A) or open (everything else)."""
    return "idle" if shape == "X" else "closed" if shape == "A" else "open"


def _runs(shapes: list[str]) -> list[list]:
    """Run-length encoding: [[shape, duration_cs], ...]."""
    runs: list[list] = []
    for s in shapes:
        if runs and runs[-1][0] == s:
            runs[-1][1] += 1
        else:
            runs.append([s, 1])
    return runs


def _join(runs: list[list]) -> list[list]:
    out: list[list] = []
    for shape, d in runs:
        if d <= 0:
            continue
        if out and out[-1][0] == shape:
            out[-1][1] += d
        else:
            out.append([shape, d])
    return out


def _remove_short_cues(runs: list[list], min_cs: int, leave_pauses: bool = False) -> list[list]:
    """Step 1 of the timing: no cue shorter than ``min_cs`` (see the module docstring).

    The shortest short cue (the leftmost of equals) is settled first, again and again; the runs
    are a linked list with a heap of the short ones, so a recording's n cues take O(n log n).
    """
    runs = _join(runs)
    n = len(runs)
    if n < 2:
        return runs
    shape = [r[0] for r in runs]
    dur = [r[1] for r in runs]
    prev = list(range(-1, n - 1))
    nxt = list(range(1, n)) + [-1]
    alive = [True] * n
    version = [0] * n
    ends = [0, n - 1]  # the first and the last live run
    count = n
    heap = [(dur[i], i, 0) for i in range(n) if dur[i] < min_cs]
    heapq.heapify(heap)

    def push(i: int) -> None:
        version[i] += 1
        if alive[i] and dur[i] < min_cs:
            heapq.heappush(heap, (dur[i], i, version[i]))

    def remove(i: int) -> None:
        nonlocal count
        p, q = prev[i], nxt[i]
        alive[i] = False
        count -= 1
        if p != -1:
            nxt[p] = q
        else:
            ends[0] = q
        if q != -1:
            prev[q] = p
        else:
            ends[1] = p
        for k in (p, q):  # a run that became the first or the last may now be settled
            if k != -1:
                push(k)

    def settle(i: int) -> None:
        """Drop ``i`` if it is empty, or join it with equal neighbours (the left one stays)."""
        if dur[i] <= 0:
            p, q = prev[i], nxt[i]
            remove(i)
            if p != -1 and q != -1 and shape[p] == shape[q]:
                dur[p] += dur[q]
                remove(q)
                push(p)
            return
        p = prev[i]
        if p != -1 and shape[p] == shape[i]:
            dur[p] += dur[i]
            remove(i)
            i = p
        q = nxt[i]
        if q != -1 and shape[q] == shape[i]:
            dur[i] += dur[q]
            remove(q)
        push(i)

    while count > 1 and heap:
        d, i, v = heapq.heappop(heap)
        if not alive[i] or v != version[i] or d >= min_cs:
            continue
        p, q = prev[i], nxt[i]
        if leave_pauses and shape[i] == "X" and p != -1 and q != -1:
            continue  # an inner pause: pushed again if it becomes the first or the last
        kind = _kind(shape[i])
        neighbour_kinds = {_kind(shape[j]) for j in (p, q) if j != -1}
        if kind != "idle" and kind not in neighbour_kinds:
            # a closure or an opening of its own: lengthen it if the neighbours can spare time;
            # a lip closure (P B M) takes it whatever they keep, the mouth must show it
            need = min_cs - d
            keep = 0 if kind == "closed" else min_cs
            left_spare = dur[p] - keep if p != -1 else 0
            right_spare = dur[q] - keep if q != -1 else 0
            take_left = max(0, min(need, MAX_EXTENSION_CS, left_spare))
            take_right = max(0, min(need - take_left, right_spare))
            # a closure grows by what its neighbours have, even short of min_cs (then again)
            if take_left + take_right == need or (kind == "closed" and take_left + take_right):
                dur[i] += take_left + take_right
                push(i)
                for j, take in ((p, take_left), (q, take_right)):
                    if take:
                        dur[j] -= take
                        settle(j)
                continue

        # join the neighbour of the same kind, else the least effort, else the longer, else the left
        order = EFFORT_ORDER[shape[i]]
        j = min((k for k in (p, q) if k != -1),
                key=lambda k, kind=kind, order=order: (_kind(shape[k]) != kind, order.index(shape[k]),
                                                       -dur[k], k))
        dur[j] += d
        remove(i)
        settle(j)
    out = []
    i = ends[0]
    while i != -1:
        out.append([shape[i], dur[i]])
        i = nxt[i]
    return out


def cue_runs(shapes: list[str], extended_shapes: str | None = DEFAULT_EXTENDED_SHAPES) -> list[list]:
    """Shapes per centisecond -> [[shape, duration_cs], ...] after Rhubarb-like timing."""
    targets = parse_extended_shapes(extended_shapes)
    # like Rhubarb: the allowed shapes plus X (needed for pauses, replaced at the end)
    early = targets | {"X"}
    runs = _runs([to_target_shape(s, early) for s in shapes])
    runs = _remove_short_cues(runs, MIN_CUE_CS, leave_pauses=True)
    runs = _join([[to_target_shape(s, targets), d] for s, d in runs])
    # X -> A without X can leave a short cue beside an equal-kind one; settle once more
    return _remove_short_cues(runs, MIN_CUE_CS)


def duration_cs(duration: float) -> int:
    """A duration in whole centiseconds, truncated like Rhubarb's."""
    return max(0, int(math.floor(float(duration) * 100.0 + 1e-6)))


def mouth_cues(result: LipSyncResult, extended_shapes: str = DEFAULT_EXTENDED_SHAPES) -> list[MouthCue]:
    """Rhubarb mouth cues for ``result``, tiling [0, duration] in centiseconds.

    Parameters
    ----------
    result : LipSyncResult
        Needs ``result.mouth`` (the lip measures of the driven face).
    extended_shapes : str
        Which of the extended shapes G, H, X may be used, like Rhubarb's
        ``--extendedShapes`` (default "GHX"; "" for the six basic shapes).

    Returns
    -------
    list of MouthCue
        ``(start, end, value)`` in seconds (multiples of 0.01), contiguous, the
        first starting at 0 and the last ending at the duration truncated to a
        centisecond; empty for a recording shorter than 0.01 s.
    """
    mouth = require_mouth(result, "mouth cues")
    parse_extended_shapes(extended_shapes)
    n = duration_cs(result.duration)
    if n == 0:
        return []
    times = (np.arange(n) + 0.5) / 100.0
    state = LipState.sample(result.track, mouth, times)
    shapes = classify_shapes(state)
    alignment = getattr(result, "alignment", None)
    if alignment is not None:
        shapes = apply_phone_shapes(shapes, state.speaking, alignment, times)
    runs = cue_runs(shapes, extended_shapes)
    cues: list[MouthCue] = []
    t = 0
    for shape, d in runs:
        cues.append(MouthCue(t / 100.0, (t + d) / 100.0, shape))
        t += d
    return cues


# --- files ---------------------------------------------------------------------------------


def format_time(seconds: float) -> str:
    """Rhubarb's formatDuration: seconds with two decimals."""
    return f"{seconds:.2f}"


def escape_json_string(s: str) -> str:
    """Rhubarb's escapeJsonString (UTF-16 based, non-ASCII as lowercase \\uXXXX)."""
    out: list[str] = []
    table = {'"': '\\"', "\\": "\\\\", "\b": "\\b", "\f": "\\f", "\n": "\\n", "\r": "\\r", "\t": "\\t"}
    for unit in _utf16_units(s):
        ch = chr(unit) if unit < 0xD800 or unit > 0xDFFF else None
        if ch is not None and ch in table:
            out.append(table[ch])
        elif unit < 0x20 or unit >= 0x80:
            out.append(f"\\u{unit:04x}")
        else:
            out.append(chr(unit))
    return "".join(out)


def _utf16_units(s: str):
    data = s.encode("utf-16-le", errors="surrogatepass")
    for k in range(0, len(data), 2):
        yield data[k] | (data[k + 1] << 8)


def escape_xml(s: str) -> str:
    """Boost property_tree's encode_char_entities (what Rhubarb's XML writer uses)."""
    if s and s.strip(" ") == "":
        return "&#32;" + s[1:]
    return (
        s.replace("&", "&amp;").replace("<", "&lt;").replace(">", "&gt;")
        .replace('"', "&quot;").replace("'", "&apos;")
    )


def _closed_shape(targets: frozenset[str]) -> str:
    return to_target_shape("X", targets)


def _cues_or_dummy(cues: list[MouthCue], targets: frozenset[str]) -> list[MouthCue]:
    """Rhubarb's dummyShapeIfEmpty: a zero-length closed mouth for an empty animation."""
    return cues if cues else [MouthCue(0.0, 0.0, _closed_shape(targets))]


@dataclass(frozen=True)
class _RhubarbExporter(Exporter):
    extended_shapes: str = DEFAULT_EXTENDED_SHAPES

    def __post_init__(self) -> None:
        parse_extended_shapes(self.extended_shapes)

    @property
    def targets(self) -> frozenset[str]:
        return parse_extended_shapes(self.extended_shapes)

    def cues(self, result: LipSyncResult) -> list[MouthCue]:
        return mouth_cues(result, self.extended_shapes)

    def end_time(self, result: LipSyncResult) -> float:
        return duration_cs(result.duration) / 100.0


@dataclass(frozen=True)
class RhubarbTsvExporter(_RhubarbExporter):
    """Rhubarb's TSV: ``start<TAB>shape`` per cue, then ``end<TAB>X`` (or A)."""

    name: ClassVar[str] = "rhubarb-tsv"
    suffixes: ClassVar[tuple[str, ...]] = (".rhubarb.tsv", ".tsv")
    description: ClassVar[str] = "Rhubarb Lip Sync TSV mouth cues"

    def render(self, result: LipSyncResult) -> str:
        lines = [f"{format_time(c.start)}\t{c.value}\n" for c in self.cues(result)]
        lines.append(f"{format_time(self.end_time(result))}\t{_closed_shape(self.targets)}\n")
        return "".join(lines)


@dataclass(frozen=True)
class RhubarbJsonExporter(_RhubarbExporter):
    """Rhubarb's JSON: metadata (soundFile, duration) and mouthCues, Rhubarb's layout."""

    name: ClassVar[str] = "rhubarb-json"
    suffixes: ClassVar[tuple[str, ...]] = (".rhubarb.json", ".json")
    description: ClassVar[str] = "Rhubarb Lip Sync JSON mouth cues"

    def render(self, result: LipSyncResult) -> str:
        cues = _cues_or_dummy(self.cues(result), self.targets)
        out = [
            "{\n",
            '  "metadata": {\n',
            f'    "soundFile": "{escape_json_string(result.absolute_sound_file())}",\n',
            f'    "duration": {format_time(self.end_time(result))}\n',
            "  },\n",
            '  "mouthCues": [\n',
            ",\n".join(
                f'    {{ "start": {format_time(c.start)}, "end": {format_time(c.end)}, '
                f'"value": "{c.value}" }}'
                for c in cues
            ),
            "\n",
            "  ]\n",
            "}\n",
        ]
        return "".join(out)


@dataclass(frozen=True)
class RhubarbXmlExporter(_RhubarbExporter):
    """Rhubarb's XML: rhubarbResult / metadata / mouthCues / mouthCue start= end=."""

    name: ClassVar[str] = "rhubarb-xml"
    suffixes: ClassVar[tuple[str, ...]] = (".rhubarb.xml", ".xml")
    description: ClassVar[str] = "Rhubarb Lip Sync XML mouth cues"

    def render(self, result: LipSyncResult) -> str:
        cues = _cues_or_dummy(self.cues(result), self.targets)
        sound = result.absolute_sound_file()
        sound_line = (
            f"    <soundFile>{escape_xml(sound)}</soundFile>\n" if sound else "    <soundFile/>\n"
        )
        out = [
            '<?xml version="1.0" encoding="utf-8"?>\n',
            "<rhubarbResult>\n",
            "  <metadata>\n",
            sound_line,
            f"    <duration>{format_time(self.end_time(result))}</duration>\n",
            "  </metadata>\n",
            "  <mouthCues>\n",
        ]
        out += [
            f'    <mouthCue start="{format_time(c.start)}" end="{format_time(c.end)}">'
            f"{c.value}</mouthCue>\n"
            for c in cues
        ]
        out += ["  </mouthCues>\n", "</rhubarbResult>\n"]
        return "".join(out)


@dataclass(frozen=True)
class MohoDatExporter(_RhubarbExporter):
    """Moho / OpenToonz switch data (.dat), as Rhubarb's ``dat`` format.

    Options: ``frame_rate`` (frames/s, 24..100, default 24) and
    ``preston_blair`` (write Preston Blair shape names).
    """

    name: ClassVar[str] = "moho-dat"
    suffixes: ClassVar[tuple[str, ...]] = (".dat",)
    description: ClassVar[str] = "Moho / OpenToonz switch data (Rhubarb's dat)"

    frame_rate: float = DAT_DEFAULT_FPS
    preston_blair: bool = False

    def __post_init__(self) -> None:
        super().__post_init__()
        rate = float(self.frame_rate)
        if not (DAT_MIN_FPS <= rate <= DAT_MAX_FPS):
            raise LipmotionError(
                f"Moho .dat frame rate must be between {DAT_MIN_FPS:g} and {DAT_MAX_FPS:g} "
                f"frames/s, got {self.frame_rate}"
            )

    def frame_number(self, seconds_cs: int) -> int:
        """Rhubarb's toFrameNumber: 1 + floor(frame rate * seconds)."""
        return 1 + int(float(self.frame_rate) * (seconds_cs / 100.0))

    def shape_name(self, shape: str) -> str:
        return PRESTON_BLAIR_NAMES[shape] if self.preston_blair else shape

    def render(self, result: LipSyncResult) -> str:
        lines = ["MohoSwitch1\n"]
        last = 0
        for c in self.cues(result):
            frame = self.frame_number(round(c.start * 100))
            if frame == last:
                continue
            lines.append(f"{frame} {self.shape_name(c.value)}\n")
            last = frame
        frame = self.frame_number(duration_cs(result.duration))
        if frame == last:
            frame += 1
        lines.append(f"{frame} {self.shape_name(_closed_shape(self.targets))}\n")
        return "".join(lines)


#: The Rhubarb-family exporters with their default options.
RHUBARB_EXPORTERS: tuple[Exporter, ...] = (
    RhubarbTsvExporter(),
    RhubarbJsonExporter(),
    RhubarbXmlExporter(),
    MohoDatExporter(),
)
