"""``lipmotion export INPUT -o anim.glb``: the face with one morph target per muscle, animated."""

from __future__ import annotations

import argparse

from ..errors import LipmotionError
from .common import (
    add_face_options,
    add_mapping_options,
    add_transcript_options,
    fps_option,
    report_alignment,
    transcript_of,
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
    p.add_argument("input", help="speech recording (WAV, FLAC, OGG, ...)")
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
    from ..export.gltf import export_gltf
    from ..face.rig import load_face
    from ..io import is_stream, require_file
    from ..mapping import speech_to_track_aligned

    if not is_stream(args.output) and not str(args.output).lower().endswith(".glb"):
        raise LipmotionError(f"{args.output}: the glTF export writes binary glTF; name it .glb")
    fps = fps_option(args.fps)
    require_file(args.input, "audio file")
    face = load_face(args.mesh, args.landmarks, args.rig)
    track, alignment = speech_to_track_aligned(args.input, args.profile, args.mode, args.model,
                                               transcript_of(args), args.language)
    track = track.resample(fps)
    life = None
    if not args.still:
        from ..pipeline import speech_life

        life = speech_life(track, args.input, args.seed)
    export_gltf(face.rig, track, args.output, face, life)
    n_targets = 13 + (len(face.shapes) if life is not None else 0)
    print(f"{args.output}: {face.mesh.n_vertices} vertices, {n_targets} morph targets, "
          f"{track.n_frames} keys over {track.duration:.2f} s")
    report_alignment(alignment)
    return 0
