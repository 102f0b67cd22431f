"""Where a rendered frame's CPU time goes: upload, draw, rasterise, post pass, readback.

Renders frames of the default face (the ICT head) driven by the synthetic track
of ``benchmarks/render.py``, with the head's rigid motion (blinks and nods as in
``lipmotion animate``), and times each stage of
:meth:`lipmotion.render.gl.Renderer.render_into` on its own, with a
``glFinish`` after each so that the rasteriser's threads count where they work.
CPU time (``time.process_time``: every thread of this process), in ms a frame:

    upload           positions and normals into the vertex buffers
    pose box         the redraw box of a pose (used only while the head is still)
    scene draw call  vertex shading, clipping, culling and binning (the calling thread)
    scene finish     rasterising and shading the triangles (llvmpipe's threads)
    post ...         FXAA's clear, box, edge marking and filter, or the MSAA resolve
    read             glReadPixels into the frame

    python benchmarks/render_stages.py [--frames 60] [--size 640x480]
        [--antialias auto] [--cull auto|yes|no] [--normals]
"""

from __future__ import annotations

import argparse
import sys
import time

import numpy as np
from render import load_head, synthetic_track

from lipmotion.controls import ControlTrack, frame_times
from lipmotion.face.life import LifeApplier, life_track
from lipmotion.render.gl import Renderer
from lipmotion.render.options import RenderOptions
from lipmotion.render.video import DEFAULT_CHUNK, deformed_chunks


def main(argv=None) -> int:
    from threadpoolctl import threadpool_limits

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=60)
    ap.add_argument("--size", default="640x480")
    ap.add_argument("--antialias", default="auto", help="auto, fxaa, msaa or none")
    ap.add_argument("--cull", default="auto", choices=("auto", "yes", "no"),
                    help="back-face culling: decided part by part (auto), everywhere, nowhere")
    ap.add_argument("--normals", action="store_true", help="also time the normals of the frames")
    args = ap.parse_args(argv)
    size = tuple(int(x) for x in args.size.lower().split("x"))
    face = load_head()
    k = args.frames
    track = synthetic_track(k / 30.0 + 1.0)
    times = frame_times(track.duration, 30.0, span=True)[:k]
    frames_track = track.at(times)
    sub = ControlTrack(times, frames_track.contractions, frames_track.jaw_angle, track.duration)
    life = life_track(track, seed=0)
    verts = np.concatenate(list(deformed_chunks(face.rig, sub, DEFAULT_CHUNK, life.at(times), face,
                                                rotate=False)))
    models = LifeApplier(face).model_matrices(life.at(times))
    cull = {"auto": None, "yes": True, "no": False}[args.cull]
    options = RenderOptions(antialias=args.antialias, cull_back_faces=cull)
    with threadpool_limits(limits=1, user_api="blas"), Renderer(face.mesh, face.landmarks, size, options) as r:
        w, h = r.size
        out = np.empty((h, w, 3), np.uint8)
        ctx = r.ctx
        t0 = time.process_time()
        normals = r.normals(verts)
        normals_ms = (time.process_time() - t0) / k * 1e3
        spent: dict[str, float] = {}

        def tick(name: str, since: float) -> float:
            now = time.process_time()
            spent[name] = spent.get(name, 0.0) + now - since
            return now

        for j in range(k):
            t = time.process_time()
            r.set_model(models[j])
            r.set_vertices(verts[j], normals[j])
            ctx.finish()
            t = tick("upload", t)
            r._pose_box()
            t = tick("pose box", t)
            r.draw(r._scene, flip_y=True)
            t = tick("scene draw call", t)
            ctx.finish()
            t = tick("scene finish", t)
            fb = r._output
            fb.use()
            fb.viewport = (0, 0, w, h)
            if r._post_vao is not None:
                fb.clear(*r.background, 1.0, depth=1.0)
                ctx.finish()
                t = tick("post clear", t)
                fb.scissor = r._screen_box()
                t = tick("post box", t)
                ctx.disable(ctx.CULL_FACE)
                r._scene_texture.use(0)
                if r._edges_vao is not None:
                    ctx.enable(ctx.DEPTH_TEST)
                    ctx.depth_func = "1"
                    r._edges_vao.render(mode=ctx.TRIANGLES, vertices=3)
                    ctx.finish()
                    t = tick("post FXAA edges", t)
                    ctx.depth_func = ">"
                    fb.depth_mask = False
                    r._post_vao.render(mode=ctx.TRIANGLES, vertices=3)
                    fb.depth_mask = True
                    ctx.depth_func = "<"
                    ctx.finish()
                    t = tick("post FXAA filter", t)
                else:
                    ctx.disable(ctx.DEPTH_TEST)
                    r._post_vao.render(mode=ctx.TRIANGLES, vertices=3)
                    ctx.finish()
                    t = tick("post resolve", t)
                fb.scissor = None
            fb.read_into(out, components=3, alignment=1)
            tick("read", t)
        print(f"{face.mesh.name}, {k} frames at {w}x{h}, {r.antialias}, {r.shading} shading, "
              f"back faces culled on {getattr(r, 'n_culled_faces', 'all' if r.cull_back_faces else 0)} of "
              f"{len(face.mesh.faces)} triangles; "
              f"{ctx.info['GL_RENDERER']}")
        for name, s in spent.items():
            print(f"  {name:18s} {s / k * 1e3:6.2f} ms CPU a frame")
        total = sum(v for n, v in spent.items() if n != "pose box")
        print(f"  {'total':18s} {total / k * 1e3:6.2f} ms CPU a frame (without the pose box: the head moves)")
        if args.normals:
            print(f"  {'normals':18s} {normals_ms:6.2f} ms CPU a frame (all frames in one batch)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
