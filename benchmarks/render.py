"""Render + encode speed: a 60-s talking-head clip at 640x480, 30 frames/s.

Prints the wall time of the whole path (resample, deform, blinks and head
motion, normals, render, H.264 + AAC encode, mux) for the default face (the ICT
head) driven by a synthetic control track (sinusoidal jaw and contractions at
syllable rate), and frames per second
of each stage alone: deform, normals, render (draw + MSAA resolve + readback),
encode. Target: total <= 20 s on the project's 2-core machine (3x real time).

    python benchmarks/render.py [--seconds 60] [--size 640x480] [--fps 30]
                                [--samples 4] [--shading auto] [--preset veryfast]
                                [--repeats 3] [--full-redraw]
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import soundfile

from lipmotion.controls import N_MUSCLES, ControlTrack, frame_times
from lipmotion.face.life import life_track
from lipmotion.render.gl import Renderer
from lipmotion.render.options import RenderOptions
from lipmotion.render.video import DEFAULT_CHUNK, deformed_chunks, render_track, write_video

TARGET_S = 20.0


def synthetic_track(seconds: float, rate: float = 100.0) -> ControlTrack:
    """Speech-like controls: jaw 0-12 degrees and contractions 0-0.6 at 3-6 Hz."""
    t = np.arange(int(seconds * rate) + 1) / rate
    rng = np.random.default_rng(0)
    freq = rng.uniform(2.5, 6.0, N_MUSCLES)
    phase = rng.uniform(0, 2 * np.pi, N_MUSCLES)
    c = 0.3 * (1 + np.sin(2 * np.pi * freq[None] * t[:, None] + phase[None])) * 0.6
    jaw = 6.0 * (1 + np.sin(2 * np.pi * 4.3 * t)) * (0.6 + 0.4 * np.sin(2 * np.pi * 0.37 * t))
    return ControlTrack(t, c, jaw, float(seconds))


def load_head():
    """The default face (Face with mesh, landmarks, rig)."""
    from lipmotion.face.rig import load_face

    return load_face()


def _cpu() -> tuple[float, float]:
    """CPU seconds used so far by this process and by its finished children (ffmpeg)."""
    import resource

    me = resource.getrusage(resource.RUSAGE_SELF)
    kids = resource.getrusage(resource.RUSAGE_CHILDREN)
    return me.ru_utime + me.ru_stime, kids.ru_utime + kids.ru_stime


def best_of(fn, repeats: int = 3) -> float:
    best = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def main(argv=None) -> int:
    from threadpoolctl import threadpool_limits

    with threadpool_limits(limits=1, user_api="blas"):  # as render_track does
        return run(argv)


def run(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=60.0)
    ap.add_argument("--size", default="640x480")
    ap.add_argument("--fps", type=float, default=30.0)
    ap.add_argument("--samples", type=int, default=4)
    ap.add_argument("--antialias", default="auto", help="auto, msaa, fxaa or none")
    ap.add_argument("--shading", default="auto")
    ap.add_argument("--preset", default=None, help="x264 preset (default: lipmotion's)")
    ap.add_argument("--repeats", type=int, default=3, help="runs of the whole path (the median is reported)")
    ap.add_argument("--full-redraw", action="store_true",
                    help="redraw every pixel of every frame (RenderOptions(incremental=False)), for comparison")
    ap.add_argument("--still", action="store_true",
                    help="no blinks and no head motion (`lipmotion animate --still`)")
    ap.add_argument("--keep", help="also keep the clip at this path")
    args = ap.parse_args(argv)
    w, h = (int(x) for x in args.size.lower().split("x"))
    size = (w, h)
    opts = RenderOptions(samples=args.samples, shading=args.shading, antialias=args.antialias,
                         incremental=not args.full_redraw)

    t0 = time.perf_counter()
    face = load_head()
    print(f"mesh: {face.mesh.name}, {face.mesh.n_vertices} vertices, {len(face.mesh.faces)} triangles "
          f"(built in {time.perf_counter() - t0:.2f} s)")
    track = synthetic_track(args.seconds)
    times = frame_times(track.duration, args.fps, span=True)
    n = len(times)
    frames_track = track.at(times)
    print(f"clip: {args.seconds:g} s at {args.fps:g} frames/s = {n} frames, {w}x{h}, "
          f"{os.cpu_count()} CPUs")

    # -- stages alone ---------------------------------------------------------
    k = min(n, 300)
    sub = ControlTrack(times[:k], frames_track.contractions[:k], frames_track.jaw_angle[:k], track.duration)
    dt = best_of(lambda: [None for _ in deformed_chunks(face.rig, sub)])
    print(f"deform only:   {k / dt:8.0f} frames/s")
    verts = np.concatenate(list(deformed_chunks(face.rig, sub)))
    with Renderer(face.mesh, face.landmarks, size, opts, probe_vertices=verts[::30]) as r:
        c = DEFAULT_CHUNK
        dt = best_of(lambda: [r.normals(verts[i:i + c]) for i in range(0, k, c)])
        print(f"normals only:  {k / dt:8.0f} frames/s  (batched per {c} frames)")
        out = np.empty((h, w, 3), np.uint8)
        normals = r.normals(verts)

        def render_only():
            for i in range(k):
                r.render_into(verts[i], out, normals[i])

        dt = best_of(render_only, 2)
        print(f"render only:   {k / dt:8.0f} frames/s  (upload + draw + resolve + readback; "
              f"{r.shading} shading, {r.antialias}{f' {r.samples}x' if r.samples else ''}, "
              f"back faces culled on {r.n_culled_faces} of {len(face.mesh.faces)} triangles, "
              f"{r.ctx.info['GL_RENDERER']})")
        stills = [r.render(verts[i]) for i in range(0, k, max(1, k // 60))]

    with tempfile.TemporaryDirectory() as tmp:
        wav = Path(tmp) / "audio.wav"
        sr = 22050
        ts = np.arange(int(args.seconds * sr)) / sr
        soundfile.write(wav, (0.2 * np.sin(2 * np.pi * 180 * ts) * (1 + np.sin(2 * np.pi * 4 * ts))).astype(np.float32), sr)
        enc_opts = {} if args.preset is None else {"preset": args.preset}
        m = min(n, 600)
        t0 = time.perf_counter()
        write_video((stills[i % len(stills)] for i in range(m)), Path(tmp) / "enc.mp4", args.fps, size, **enc_opts)
        dt = time.perf_counter() - t0
        print(f"encode only:   {m / dt:8.0f} frames/s  (H.264, no audio, {m} frames)")

        # -- the whole path -------------------------------------------------------
        out_path = Path(args.keep) if args.keep else Path(tmp) / "clip.mp4"
        runs = []
        for _ in range(max(1, args.repeats)):
            t0 = time.perf_counter()
            cpu0, child0 = _cpu()
            life = None if args.still else life_track(track, seed=0)  # as `lipmotion animate`
            info = render_track(face, track, out_path, fps=args.fps, size=size, audio_path=wav, quiet=True,
                                life=life, options=opts, **enc_opts)
            total = time.perf_counter() - t0
            cpu1, child1 = _cpu()
            runs.append((total, cpu1 - cpu0, child1 - child0))
            print(f"  run {len(runs)}: {total:6.2f} s wall, {cpu1 - cpu0:.2f} s CPU here + "
                  f"{child1 - child0:.2f} s ffmpeg", flush=True)
        mb = out_path.stat().st_size / 1e6
    total, cpu, child = (float(np.median([r[i] for r in runs])) for i in range(3))
    verdict = "OK" if total <= TARGET_S * args.seconds / 60.0 else "SLOWER THAN TARGET"
    print(f"total:         {total:8.2f} s (median of {len(runs)}) for {info.n_frames} frames = "
          f"{info.n_frames / total:.0f} frames/s, {args.seconds / total:.1f}x real time, {mb:.1f} MB, "
          f"target <= {TARGET_S * args.seconds / 60.0:g} s: {verdict}")
    print(f"CPU time:      {cpu:8.2f} s here (render, deform, piping) + {child:.2f} s ffmpeg = "
          f"{(cpu + child) / info.n_frames * 1e3:.1f} ms/frame (medians); load average "
          f"{os.getloadavg()[0]:.1f} (other work on the machine slows the wall time)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
