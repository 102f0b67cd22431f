"""Which p, b and m the mouth closes on, by duration, phone and neighbours (issue 26).

``benchmarks/accuracy.py``'s ``closures`` counts a p/b/m phone (>= 30 ms) as closed when the
openness falls to <= 15 % of the file's reference somewhere in the phone +- 20 ms
(:func:`accuracy.closure_lows`, the same rule here). This prints
that share for a set, split by the phone's duration, its label and whether a vowel or a pause
comes before or after it, and how far the ones that stay open are from closing (their
smallest openness over the reference), so that a retraining knows which closures it misses.
It also counts where the lips shut away from every p/b/m (in vowels, f and v, other
consonants), which ``closures`` does not see: a rule that closes more p/b/m by closing the
lips everywhere shows there.

    python benchmarks/closures.py [--set dev-so] [--mode offline|causal]
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tools"))

import accuracy  # noqa: E402

from lipmotion.face.rig import load_face  # noqa: E402
from lipmotion.mapping.phones import frame_targets  # noqa: E402

#: Duration bins, seconds.
BINS = ((0.03, 0.05), (0.05, 0.07), (0.07, 0.10), (0.10, 0.15), (0.15, 10.0))


def _scored(it: dict, outputs: dict) -> tuple:
    """One file as ``accuracy.score`` sees it: the target's frame times, its targets, the
    openness on those times and its reference."""
    times = np.arange(int(np.floor(accuracy._duration(it) * accuracy.FRAME_RATE)) + 1)
    times = times / accuracy.FRAME_RATE
    tg = frame_targets(it["phones"], times, labels=it["labels"])
    tt, openness, _, _ = outputs[it["name"]]
    o = np.interp(times, tt, openness)
    return times, tg, o, accuracy.openness_reference(o, tg)


def closure_rows(items: list[dict], outputs: dict) -> list[dict]:
    """One row per scored p/b/m (:func:`accuracy.closure_lows`): closed or not, duration,
    smallest openness / reference, label and neighbours."""
    rows = []
    for it in items:
        times, tg, o, ref = _scored(it, outputs)
        if ref <= 0:
            continue
        labels = {round(p[0], 6): p[2] for p in it["phones"]}
        segs = tg.segments
        for k, low in accuracy.closure_lows(o, tg):
            s, e, _ = segs[k]
            prev = segs[k - 1][2] if k > 0 else None
            nxt = segs[k + 1][2] if k + 1 < len(segs) else None
            rows.append({
                "closed": low <= accuracy.CLOSED_SHARE * ref, "duration": e - s,
                "lowest": low / ref, "label": str(labels.get(round(s, 6), "?")).upper(),
                "after pause": prev is None or prev.pause, "before pause": nxt is None or nxt.pause,
                "after vowel": prev is not None and prev.vowel,
                "before vowel": nxt is not None and nxt.vowel,
            })
    return rows


#: A closed frame this near a p/b/m (seconds, either side) belongs to it.
NEAR_S = 0.03


def elsewhere_runs(items: list[dict], outputs: dict) -> tuple[list[dict], int, int]:
    """Where the lips shut away from the p/b/m: each run of closed frames (openness <= the
    closure rule's share of the reference) within speech that comes no nearer than
    :data:`NEAR_S` to a p/b/m and does not touch a pause (the mouth opening from rest or closing
    into it), as its middle frame's phone label and class (``vowel``, ``f/v``, ``consonant``);
    and the closed frames and all frames of the speech away from every p/b/m and pause."""
    runs, closed_frames, frames = [], 0, 0
    for it in items:
        times, tg, o, ref = _scored(it, outputs)
        if ref <= 0:
            continue
        labels = {round(p[0], 6): p[2] for p in it["phones"]}
        near = np.zeros(times.size, bool)
        label = np.full(times.size, "?", dtype=object)
        kind = np.full(times.size, "", dtype=object)
        for s, e, ph in tg.segments:
            inside = (times >= s) & (times < e)
            label[inside] = str(labels.get(round(s, 6), "?")).upper()
            kind[inside] = "vowel" if ph.vowel else "f/v" if ph.labiodental else "consonant"
            if ph.closure:
                near |= (times >= s - NEAR_S) & (times <= e + NEAR_S)
        speech = ~tg.pause
        closed = (o <= accuracy.CLOSED_SHARE * ref) & speech
        pause = np.concatenate([[True], tg.pause, [True]])  # before and after the file: rest
        edges = np.flatnonzero(np.diff(np.concatenate([[0], closed.astype(np.int8), [0]])))
        away = speech & ~near
        for a, b in zip(edges[::2], edges[1::2], strict=True):
            if pause[a] or pause[b + 1]:  # the run meets a pause: opening from rest, closing into it
                away[a:b] = False
        closed_frames += int((closed & away).sum())
        frames += int(away.sum())
        for a, b in zip(edges[::2], edges[1::2], strict=True):
            if away[a:b].all():
                mid = (a + b) // 2
                runs.append({"label": label[mid], "kind": kind[mid], "frames": int(b - a)})
    return runs, closed_frames, frames


def report(rows: list[dict]) -> None:
    """The shares closed, pooled over the phones (accuracy.py averages them per file first)."""
    closed = np.array([r["closed"] for r in rows])
    dur = np.array([r["duration"] for r in rows])
    low = np.array([r["lowest"] for r in rows])
    print(f"{len(rows)} p/b/m scored, {closed.mean():.3f} closed")
    for lo, hi in BINS:
        sel = (dur >= lo) & (dur < hi)
        if sel.any():
            print(f"  {1000 * lo:4.0f}-{min(1000 * hi, 999):3.0f} ms: {sel.sum():4d}, "
                  f"{closed[sel].mean():.3f} closed")
    for label in sorted({r["label"] for r in rows}):
        sel = np.array([r["label"] == label for r in rows])
        print(f"  {label}: {sel.sum():4d}, {closed[sel].mean():.3f} closed")
    for key in ("after pause", "before pause", "after vowel", "before vowel"):
        sel = np.array([r[key] for r in rows])
        if sel.any() and (~sel).any():
            print(f"  {key}: {sel.sum():4d}, {closed[sel].mean():.3f} closed; otherwise "
                  f"{(~sel).sum()}, {closed[~sel].mean():.3f}")
    if (~closed).any():
        q = np.quantile(low[~closed], [0.1, 0.25, 0.5, 0.75, 0.9])
        print("  the open ones' smallest openness / reference, percentiles 10, 25, 50, 75, 90 "
              f"(closed: <= {accuracy.CLOSED_SHARE:g}): " + ", ".join(f"{x:.2f}" for x in q))


def report_elsewhere(runs: list[dict], closed_frames: int, frames: int) -> None:
    """What :func:`elsewhere_runs` found, by class and the most frequent labels."""
    kinds = {k: sum(r["kind"] == k for r in runs) for k in ("vowel", "f/v", "consonant")}
    labels: dict[str, int] = {}
    for r in runs:
        labels[r["label"]] = labels.get(r["label"], 0) + 1
    common = sorted(labels.items(), key=lambda kv: -kv[1])[:6]
    share = closed_frames / frames if frames else float("nan")
    print(f"shut away from every p/b/m (+- {1000 * NEAR_S:.0f} ms) and pause: {len(runs)} runs ("
          + ", ".join(f"{k} {n}" for k, n in kinds.items()) + "; most in "
          + ", ".join(f"{lab} {n}" for lab, n in common) + f"), {share:.3f} of those frames")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--set", default="dev-so", help="a set of accuracy.py --dev (default dev-so)")
    ap.add_argument("--mode", default="offline", choices=("offline", "causal"))
    args = ap.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        items = [it for it in accuracy.test_set(Path(tmp), dev=True, wanted={args.set})
                 if it["set"] == args.set]
        if not items:
            print(f"{args.set}: no files (not a set of accuracy.py --dev, or its data is missing)",
                  file=sys.stderr)
            return 2
        outputs, _ = accuracy.run_lipmotion(items, args.mode, load_face())
        print(f"{args.set}, {args.mode}: ", end="")
        report(closure_rows(items, outputs))
        report_elsewhere(*elsewhere_runs(items, outputs))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
