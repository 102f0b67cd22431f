"""``lipmotion rig [MESH] [--landmarks FILE] -o rig.json``: fit the lip rig to a face mesh."""

from __future__ import annotations

import argparse

from ..errors import LipmotionError


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "rig",
        help="fit the muscles and the jaw to a face mesh and write the rig (JSON)",
        description="Place the paper's 11 muscles (Waters linear muscles and the orbicularis "
        "oris sphincter) and the jaw on a face mesh from its landmarks, scaled to the face, and "
        "write every parameter to a JSON file that can be edited and passed back with --rig.",
    )
    p.add_argument(
        "mesh", nargs="?", default=None,
        help="face mesh (OBJ, PLY, STL, OFF, glTF/GLB); default: the built-in head",
    )
    p.add_argument(
        "--landmarks", default=None, metavar="FILE",
        help="landmark JSON (vertex indices or points); default: <mesh>.landmarks.json beside "
        "the mesh, else found on the mesh's open mouth",
    )
    p.add_argument("-o", "--output", required=True, help="rig file to write (.json)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from ..face.rig import load_face
    from ..io import refuse_folder

    refuse_folder(args.output)
    if not str(args.output).lower().endswith(".json"):
        raise LipmotionError(f"{args.output}: a rig is written as JSON; use a .json file name")
    face = load_face(args.mesh, args.landmarks)
    face.rig.save(args.output)
    print(face.rig.summary())
    print(f"wrote {args.output}")
    return 0
