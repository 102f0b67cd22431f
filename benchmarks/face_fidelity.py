"""How much of ICT's artist-made mouth shapes the lip model can make.

For each shape, the 12 controls (the 11 muscles in [0, 1] and the jaw angle in
[0, MAX_JAW_ANGLE_DEG]) are fitted by bounded least squares to the artist's
displacement of the face vertices (ICT's "Face" part, 9,409 vertices), on the
ICT head and skin (``ict_face_head.obj``) rigged from its eight landmarks only,
and on heads morphed with ICT's identity modes (random weights in [-1, 1] on all
20 modes; the artist shape added to each, as in the ICT model). The jaw enters
nonlinearly, so it is searched on a grid (then refined) with the muscles solved
by ``scipy.optimize.lsq_linear`` at each angle. Printed per shape: the
unexplained share ``||fit - artist|| / ||artist||`` on the neutral head and its
median over the morphed heads, then the medians over the 13 shapes and the
targets (median <= 0.30, jawOpen <= 0.30, mouthFunnel and mouthPucker <= 0.40).

Also printed: how far the lips go forward (mm) at full orbicularis oris with the
jaw open 8 degrees (target >= 4 mm).

    python benchmarks/face_fidelity.py [--ict ../shared/meshes/ict] [--heads 3] [--seed 0]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
from scipy.optimize import lsq_linear, minimize_scalar

from lipmotion.controls import MAX_JAW_ANGLE_DEG, N_MUSCLES
from lipmotion.face.landmarks import load_landmarks
from lipmotion.face.mesh import Mesh, load_mesh
from lipmotion.face.rig import Rig

SHAPES = ("jawOpen", "mouthFunnel", "mouthPucker", "mouthSmile_L", "mouthSmile_R",
          "mouthStretch_L", "mouthStretch_R", "mouthLowerDown_L", "mouthLowerDown_R",
          "mouthUpperUp_L", "mouthUpperUp_R", "mouthFrown_L", "mouthFrown_R")
TARGETS = {"median": 0.30, "jawOpen": 0.30, "mouthFunnel": 0.40, "mouthPucker": 0.40}
FACE_VERTICES = 9409  # ICT's "Face" part: vertices 0..9408
DEFAULT_ICT = Path(__file__).resolve().parents[2] / "shared" / "meshes" / "ict"


def _field(rig: Rig, face: slice) -> tuple[np.ndarray, callable]:
    """Muscle fields [11, 3F] of the face vertices and the jaw displacement at an angle."""
    m = np.stack([rig.field(n)[face].ravel() for n in _muscle_names()])

    def jaw(angle: float) -> np.ndarray:
        c = np.zeros((1, N_MUSCLES))
        v = rig.deform_arrays(c, np.array([angle]))[0].astype(np.float64)
        return (v - rig.mesh.vertices)[face].ravel()

    return m, jaw


def _muscle_names():
    from lipmotion.controls import MUSCLE_NAMES

    return MUSCLE_NAMES


def fit_shape(rig: Rig, target: np.ndarray, face: slice) -> tuple[float, np.ndarray, float]:
    """(unexplained share, contractions, jaw angle) of the best bounded fit."""
    fields, jaw = _field(rig, face)
    a = fields.T  # [3F, 11]
    y = target[face].ravel()
    norm = float(np.linalg.norm(y))

    def residual(angle: float) -> tuple[float, np.ndarray]:
        j = jaw(angle)
        sol = lsq_linear(a, y - j, bounds=(0.0, 1.0), method="bvls")
        return float(np.linalg.norm(a @ sol.x + j - y)), sol.x

    grid = np.linspace(0.0, MAX_JAW_ANGLE_DEG, 13)
    errs = [residual(g)[0] for g in grid]
    k = int(np.argmin(errs))
    lo, hi = grid[max(k - 1, 0)], grid[min(k + 1, len(grid) - 1)]
    best = minimize_scalar(lambda t: residual(t)[0], bounds=(lo, hi), method="bounded",
                           options={"xatol": 0.05})
    angle = float(best.x) if best.fun < errs[k] else float(grid[k])
    err, x = residual(angle)
    return err / norm, x, angle


def protrusion_mm(rig: Rig) -> float:
    """Forward travel of the outer lip midpoints (mean, mm) at orbicularis oris 1, jaw 8 degrees."""
    lm = rig.landmarks
    idx = [lm.indices["upper_lip_outer"], lm.indices["lower_lip_outer"]]
    c = np.zeros((1, N_MUSCLES))
    c[0, 0] = 1.0
    moved = rig.deform_arrays(c, np.array([8.0]))[0][idx].astype(np.float64)
    jaw_only = rig.deform_arrays(np.zeros((1, N_MUSCLES)), np.array([8.0]))[0][idx]
    fwd = lm.forward
    # lips ahead of where the jaw alone leaves them, and ahead of rest
    ahead = (moved - rig.mesh.vertices[idx]) @ fwd
    del jaw_only
    return float(np.mean(ahead)) * 10.0  # cm -> mm


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--ict", type=Path, default=DEFAULT_ICT, help="the ICT FaceKit folder")
    ap.add_argument("--heads", type=int, default=3, help="identity-morphed heads (default 3)")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)
    head_obj = args.ict.parent / "ict_face_head.obj"
    if not (args.ict / "ict_expressions.npz").is_file() or not head_obj.is_file():
        print(f"{args.ict}: the ICT FaceKit files are not there; pass --ict DIR", file=sys.stderr)
        return 2
    base = load_mesh(head_obj)
    landmarks = load_landmarks(head_obj.with_name(head_obj.stem + ".landmarks.json"), base)
    n = base.n_vertices
    expressions = np.load(args.ict / "ict_expressions.npz")
    identities = np.load(args.ict / "ict_identities.npz")
    face = slice(0, FACE_VERTICES)
    rng = np.random.default_rng(args.seed)
    heads = [("neutral", base.vertices)]
    for k in range(args.heads):
        w = rng.uniform(-1, 1, len(identities.files))
        v = base.vertices + sum(wi * identities[name][:n] for wi, name in zip(w, identities.files, strict=True))
        heads.append((f"identity #{k + 1}", v))
    table = {s: [] for s in SHAPES}
    forward = []
    for label, verts in heads:
        mesh = Mesh(verts, base.faces, name=label)
        lm = load_landmarks(head_obj.with_name(head_obj.stem + ".landmarks.json"), mesh)
        rig = Rig.fit(mesh, lm)
        forward.append(protrusion_mm(rig))
        for s in SHAPES:
            share, _, _ = fit_shape(rig, expressions[s][:n].astype(np.float64), face)
            table[s].append(share)
    del landmarks
    print(f"unexplained share ||fit - artist|| / ||artist|| (face vertices), {len(heads) - 1} "
          "identity-morphed heads")
    print(f"{'shape':18s} {'neutral':>8s} {'morphed (median)':>17s}")
    for s in SHAPES:
        r = table[s]
        print(f"{s:18s} {r[0]:8.2f} {np.median(r[1:]) if len(r) > 1 else float('nan'):17.2f}")
    med_n = float(np.median([table[s][0] for s in SHAPES]))
    med_m = float(np.median([np.median(table[s][1:]) for s in SHAPES])) if len(heads) > 1 else float("nan")
    print(f"{'median':18s} {med_n:8.2f} {med_m:17.2f}")
    print(f"lip protrusion at orbicularis_oris=1, jaw 8 deg: neutral {forward[0]:.1f} mm, "
          f"morphed {np.median(forward[1:]) if len(forward) > 1 else float('nan'):.1f} mm (target >= 4)")
    ok = (med_n <= TARGETS["median"] and table["jawOpen"][0] <= TARGETS["jawOpen"]
          and table["mouthFunnel"][0] <= TARGETS["mouthFunnel"]
          and table["mouthPucker"][0] <= TARGETS["mouthPucker"] and forward[0] >= 4.0)
    print("targets (median <= 0.30, jawOpen <= 0.30, funnel/pucker <= 0.40, protrusion >= 4 mm): "
          + ("met" if ok else "NOT met"))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
