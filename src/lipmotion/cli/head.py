"""``lipmotion head -o head.obj [--resolution N]``: write the built-in head and its landmarks."""

from __future__ import annotations

import argparse

from ..errors import LipmotionError
from ..face.head import MAX_RESOLUTION, MIN_RESOLUTION, write_head


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "head",
        help="write the built-in head mesh (.obj, .ply, .glb) and its landmarks",
        description="Generate the built-in stylised head (centimetres, +Y up, facing +Z, the "
        "subject's left +X; lips separate around a mouth slit, mouth cavity, teeth, eyes) and "
        "write it with its vertex colours, plus its landmarks as <name>.landmarks.json beside it.",
    )
    p.add_argument("-o", "--output", required=True, help="output mesh: .obj, .ply, .glb or .stl")
    p.add_argument(
        "--resolution",
        type=int,
        default=5000,
        help=f"approximate vertex count, {MIN_RESOLUTION} to {MAX_RESOLUTION} (default %(default)s)",
    )
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    try:
        mesh_path, lm_path, mesh = write_head(args.output, resolution=args.resolution)
    except OSError as exc:
        raise LipmotionError(
            f"{args.output}: cannot write it ({exc.strerror or exc}); choose a writable output path"
        ) from None
    print(
        f"{mesh_path}: built-in head, {mesh.n_vertices} vertices, {mesh.n_faces} triangles; "
        f"landmarks in {lm_path}"
    )
    return 0
