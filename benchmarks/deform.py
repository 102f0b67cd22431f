"""Frames per second of ``Rig.deform`` on faces of about 5k, 25k and 100k vertices.

Usage: ``python benchmarks/deform.py [--frames 2000] [--repeats 5] [--mesh grid|head|both]``

Meshes: the built-in head at those resolutions when :mod:`lipmotion.face.head`
is available, and the synthetic face grid (:func:`lipmotion.face.mesh.face_grid`,
a face mask with a mouth slit, where more of the mesh moves than on a head).
Each figure is the median over repeats of deforming a random control track
(all 11 muscles and the jaw moving) into a preallocated float32 array, on one
thread (BLAS limited to one core). Target: >= 2,000 frames/s at 25k vertices.
"""

from __future__ import annotations

import argparse
import os
import sys
import time

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")  # single core, before numpy loads BLAS

import numpy as np  # noqa: E402

from lipmotion.face.mesh import face_grid  # noqa: E402
from lipmotion.face.rig import Rig  # noqa: E402

SIZES = (5_000, 25_000, 100_000)
TARGET_FPS_25K = 2_000.0


def _faces(kind: str):
    for n in SIZES:
        if kind in ("head", "both"):
            try:
                from lipmotion.face.head import build_head
            except ImportError as exc:
                print(f"built-in head not available ({exc}); skipping it", file=sys.stderr)
            else:
                head = build_head(n)
                yield "built-in head", n, head.mesh, head.landmarks
        if kind in ("grid", "both"):
            yield "face grid", n, face_grid(n), None


def measure(rig: Rig, n_frames: int, repeats: int) -> float:
    rng = np.random.default_rng(0)
    contractions = rng.uniform(0.0, 1.0, (n_frames, 11))
    jaw = rng.uniform(0.0, 20.0, n_frames)
    out = np.empty((n_frames, rig.n_vertices, 3), dtype=np.float32)
    rig.deform_arrays(contractions, jaw, out=out)  # warm up
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        rig.deform_arrays(contractions, jaw, out=out)
        times.append(time.perf_counter() - t0)
    return n_frames / float(np.median(times))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=2000, help="frames per repeat")
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--mesh", choices=("grid", "head", "both"), default="both")
    args = parser.parse_args(argv)
    print(f"{'mesh':14s} {'vertices':>9s} {'moved':>7s} {'fit s':>6s} "
          f"{'frames/s':>9s} {'Mvert/s':>8s}")
    ok = True
    for label, n, mesh, landmarks in _faces(args.mesh):
        t0 = time.perf_counter()
        rig = Rig.fit(mesh, landmarks)
        fit_s = time.perf_counter() - t0
        frames = max(50, min(args.frames, int(2e8 // (mesh.n_vertices * 12))))  # <= ~200 MB
        fps = measure(rig, frames, args.repeats)
        print(f"{label:14s} {mesh.n_vertices:9d} {rig.moved.size:7d} {fit_s:6.2f} "
              f"{fps:9.0f} {fps * mesh.n_vertices / 1e6:8.0f}")
        if n == 25_000 and fps < TARGET_FPS_25K:
            ok = False
    print(f"target: >= {TARGET_FPS_25K:.0f} frames/s at ~25k vertices: {'met' if ok else 'NOT met'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
