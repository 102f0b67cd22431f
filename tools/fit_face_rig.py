"""Refit the lip model's muscle constants to ICT's artist mouth shapes (docs/face-model.md).

The constants of ``lipmotion.face.rig`` (``_LINEAR_LAYOUT``: each linear muscle's attachment
offset, zone angle, strength and zone reach; ``_SPHINCTER``: the orbicularis oris' pull, core,
push and roll) were fitted once with this procedure, on ICT's neutral head rigged from its eight
landmarks:

* ``--muscles``: each linear muscle in turn, by Nelder-Mead on the mean unexplained share of the
  eight left-side and symmetric shapes of ``benchmarks/face_fidelity.py`` (each shape fitted with
  all 12 controls), ``--rounds`` times over the five;
* ``--sphincter``: the sphincter's numbers on the mean of ``mouthFunnel`` and ``mouthPucker``,
  with a penalty below ``--min-protrusion`` millimetres of lip protrusion.

It starts from the shipped values and prints the new ones as Python literals to paste into
``face/rig.py``; nothing is written. After a change, the articulation recipe's spreading
(``mapping/articulation.py``) is rescaled to the new muscles' widening of the built-in head's mouth
(docs/face-model.md), the built-in head's derived data rebuilt (``tools/make_ict_head.py
--derived-only``) and the accuracy measured again (``benchmarks/accuracy.py --dev``).

    python tools/fit_face_rig.py --muscles --rounds 2       # about 20 minutes on 2 cores
    python tools/fit_face_rig.py --sphincter
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
from scipy.optimize import minimize

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))

import face_fidelity as ff  # noqa: E402

from lipmotion.face import rig as rig_module  # noqa: E402
from lipmotion.face.landmarks import load_landmarks  # noqa: E402
from lipmotion.face.mesh import load_mesh  # noqa: E402

#: The shapes scored: the right-side ones are the left ones' mirrors.
SHAPES = tuple(s for s in ff.SHAPES if not s.endswith("_R"))
#: The sphincter's fitted numbers (the ellipse's semi-axes and push_inner stay).
SPHINCTER_KEYS = ("pull", "core", "push", "push_outer", "roll", "roll_height", "upper_push")


class _Scorer:
    """Unexplained shares of ICT's artist shapes for the rig the module's constants give."""

    def __init__(self, ict: Path):
        head_obj = ict.parent / "ict_face_head.obj"
        self.mesh = load_mesh(head_obj)
        self.landmarks = load_landmarks(head_obj.with_name(head_obj.stem + ".landmarks.json"),
                                        self.mesh)
        n = self.mesh.n_vertices
        expressions = np.load(ict / "ict_expressions.npz")
        self.targets = {s: expressions[s][:n].astype(np.float64) for s in SHAPES}
        self.face = slice(0, ff.FACE_VERTICES)

    def rig(self):
        return rig_module.Rig.fit(self.mesh, self.landmarks)

    def shares(self, shapes=SHAPES, rig=None) -> dict[str, float]:
        rig = self.rig() if rig is None else rig
        return {s: ff.fit_shape(rig, self.targets[s], self.face)[0] for s in shapes}


def _layout_entry(old: tuple, p: np.ndarray, rounded: bool = False) -> tuple:
    """``old``'s ``_LINEAR_LAYOUT`` entry with the numbers ``p`` (attachment x, y, zone angle,
    strength, zone reach) put within their bounds; ``rounded``: to the digits pasted into
    ``face/rig.py``."""
    anchor, insertion, _, _, _, side, _ = old
    x, y = float(p[0]), float(p[1])
    angle, strength = float(np.clip(p[2], 5.0, 80.0)), abs(float(p[3]))
    reach = float(np.clip(p[4], 0.05, 1.5))
    if rounded:
        x, y, angle, strength, reach = (round(x, 3), round(y, 3), round(angle, 1),
                                        round(strength, 3), round(reach, 3))
    return anchor, insertion, (x, y), angle, strength, side, reach


def fit_muscles(scorer: _Scorer, rounds: int, evaluations: int) -> None:
    layout = rig_module._LINEAR_LAYOUT

    def score(stem: str, p: np.ndarray) -> float:
        old = layout[stem]
        layout[stem] = _layout_entry(old, p)
        try:
            return float(np.mean(list(scorer.shares().values())))
        finally:
            layout[stem] = old

    print(f"start: mean share {np.mean(list(scorer.shares().values())):.4f}", flush=True)
    for _ in range(rounds):
        for stem in list(layout):
            _, _, attachment, angle, strength, _, beyond = layout[stem]
            x0 = np.array([attachment[0], attachment[1], angle, strength, beyond])
            best = minimize(lambda p, stem=stem: score(stem, p), x0, method="Nelder-Mead",
                            options={"maxfev": evaluations, "xatol": 0.01, "fatol": 1e-4})
            layout[stem] = _layout_entry(layout[stem], best.x, rounded=True)
            print(f"{stem}: mean share {best.fun:.4f}", flush=True)
    for stem, value in layout.items():
        print(f"    {stem!r}: {value!r},")


def fit_sphincter(scorer: _Scorer, evaluations: int, min_protrusion_mm: float) -> None:
    sphincter = rig_module._SPHINCTER

    def score(p: np.ndarray) -> float:
        old = dict(sphincter)
        sphincter.update({k: abs(float(v)) for k, v in zip(SPHINCTER_KEYS, p, strict=True)})
        try:
            rig = scorer.rig()
            shares = scorer.shares(("mouthFunnel", "mouthPucker"), rig)
            short = max(0.0, min_protrusion_mm - ff.protrusion_mm(rig))
            return float(np.mean(list(shares.values()))) + 0.05 * short
        finally:
            sphincter.clear()
            sphincter.update(old)

    x0 = np.array([sphincter[k] for k in SPHINCTER_KEYS])
    print(f"start: {score(x0):.4f}", flush=True)
    best = minimize(score, x0, method="Nelder-Mead",
                    options={"maxfev": evaluations, "xatol": 0.005, "fatol": 2e-4})
    sphincter.update({k: round(abs(float(v)), 3) for k, v in zip(SPHINCTER_KEYS, best.x, strict=True)})
    print(f"end: {best.fun:.4f}")
    print(f"_SPHINCTER = {sphincter!r}")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--ict", type=Path, default=ff.DEFAULT_ICT, help="the ICT FaceKit folder")
    ap.add_argument("--muscles", action="store_true", help="refit the linear muscles")
    ap.add_argument("--sphincter", action="store_true", help="refit the orbicularis oris")
    ap.add_argument("--rounds", type=int, default=2, help="passes over the five muscles")
    ap.add_argument("--evaluations", type=int, default=60, help="Nelder-Mead evaluations per fit")
    ap.add_argument("--min-protrusion", type=float, default=4.4, help="mm, for --sphincter")
    args = ap.parse_args(argv)
    if not (args.ict / "ict_expressions.npz").is_file():
        print(f"{args.ict}: the ICT FaceKit files are not there; pass --ict DIR", file=sys.stderr)
        return 2
    if not (args.muscles or args.sphincter):
        print("nothing to fit: pass --muscles and/or --sphincter", file=sys.stderr)
        return 2
    scorer = _Scorer(args.ict)
    if args.muscles:
        fit_muscles(scorer, args.rounds, args.evaluations)
    if args.sphincter:
        fit_sphincter(scorer, args.evaluations, args.min_protrusion)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
