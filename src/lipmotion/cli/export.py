"""``lipmotion export INPUT -o anim.glb``: the face with one morph target per muscle, animated
(:func:`lipmotion.pipeline.lipsync`, then the ``gltf`` exporter of :mod:`lipmotion.export`)."""

from __future__ import annotations

import argparse

from ..errors import LipmotionError
from .common import (
    add_face_options,
    add_mapping_options,
    add_transcript_options,
    fps_option,
    lipsync_of,
    report_alignment,
)


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "export",
        help="speech -> glTF 2.0 (.glb): the face, a morph target per muscle, the animation",
        description="Write a glTF 2.0 binary with the face mesh, one morph target per muscle "
        "plus two for the jaw rotation (weights sin and 1 - cos of the jaw angle, exact), and "
        "an animation of the weights over the whole audio. Target names are in "
        "mesh.extras.targetNames (Blender imports them as shape keys).",
    )
    p.add_argument("input", help="speech recording (WAV, FLAC, MP3, M4A, a video's sound, ...)")
    p.add_argument("-o", "--output", required=True, help="output .glb file")
    p.add_argument("--fps", type=float, default=30.0, help="animation keys per second (default 30)")
    p.add_argument("--seed", type=int, default=0,
                   help="seeds the blinks and head motion (default 0)")
    p.add_argument("--still", action="store_true", help="no blinks and no head rotation")
    add_face_options(p)
    add_mapping_options(p)
    add_transcript_options(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from ..controls import frame_times
    from ..export import export
    from ..io import is_stream, refuse_folder

    refuse_folder(args.output)
    if not is_stream(args.output) and not str(args.output).lower().endswith(".glb"):
        raise LipmotionError(f"{args.output}: the glTF export writes binary glTF; name it .glb")
    fps = fps_option(args.fps)
    result = lipsync_of(args, life=not args.still)
    export(result, args.output, format="gltf", fps=fps)
    face = result.face
    n_targets = 13 + (len(face.shapes) if result.life is not None else 0)
    n_keys = frame_times(result.duration, fps).size  # the exporter's key grid
    print(f"{args.output}: {face.mesh.n_vertices} vertices, {n_targets} morph targets, "
          f"{n_keys} keys over {result.duration:.2f} s")
    report_alignment(result.alignment)
    return 0
