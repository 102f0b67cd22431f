"""Options shared by the subcommands that take a face or a speaker profile."""

from __future__ import annotations

import argparse

from ..controls import MAX_FPS, check_fps
from ..errors import LipmotionError


def add_face_options(p: argparse.ArgumentParser) -> None:
    """--mesh, --landmarks, --rig: the face to drive (default: the built-in head)."""
    g = p.add_argument_group("face")
    g.add_argument("--mesh", help="face mesh (OBJ, PLY, STL, OFF, glTF/GLB); default: the built-in head")
    g.add_argument("--landmarks", help="landmark JSON for --mesh (default: <mesh>.landmarks.json "
                   "beside it, else found automatically)")
    g.add_argument("--rig", help="rig JSON (from `lipmotion rig`, possibly edited)")


def model_help(which: str = "for --mode") -> str:
    """--model's help; ``which``: which of a folder's files is read."""
    return ("the mapping's network: a model file, or a folder written by "
            f"`tools/train_mapping.py --out-dir` (its file {which}); default: the shipped one")


def add_mapping_options(p: argparse.ArgumentParser) -> None:
    """--profile, --mode, --model: how speech maps to muscles."""
    g = p.add_argument_group("mapping")
    g.add_argument("--profile", help="speaker profile from `lipmotion calibrate`")
    g.add_argument("--mode", choices=("offline", "causal"), default="offline",
                   help="offline anticipates the sound (look-ahead); causal is live-style")
    g.add_argument("--model", metavar="PATH", help=model_help())


def fps_option(value, maximum: float = MAX_FPS) -> float:
    """--fps, checked by :func:`lipmotion.controls.check_fps`; the error names the flag."""
    try:
        return check_fps(value, maximum)
    except LipmotionError:
        raise LipmotionError(f"--fps {value:g}: use 1-{maximum:g} frames/s") from None
