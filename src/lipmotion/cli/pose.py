"""``lipmotion pose --set risorius_left=0.6 --set jaw_angle=12 -o pose.png``: look at one pose."""

from __future__ import annotations

import argparse

from ..controls import CONTROL_NAMES
from ..errors import UsageError
from .common import add_face_options, face_of, size_option


def parse_setting(text: str) -> list[tuple[str, float]]:
    """``NAME=VALUE`` -> [(control, value)]; a muscle named without ``_left``/``_right`` sets
    both sides."""
    name, sep, value = text.partition("=")
    if not sep:
        raise UsageError(f"--set {text!r}: write NAME=VALUE, e.g. risorius_left=0.6")
    name = name.strip()
    names = [name] if name in CONTROL_NAMES else [
        side for side in (f"{name}_left", f"{name}_right") if side in CONTROL_NAMES]
    if not names:
        raise UsageError(f"--set {text!r}: unknown control {name!r}; known: {', '.join(CONTROL_NAMES)}"
                         " (a muscle without _left/_right sets both sides)")
    try:
        number = float(value)
    except ValueError:
        raise UsageError(f"--set {text!r}: {value!r} is not a number") from None
    return [(n, number) for n in names]


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "pose",
        help="render one control vector as a still (.png) or write the deformed mesh (.obj/.ply/.glb)",
        description="Set muscle contractions (0 = rest, 1 = full) and the jaw angle (degrees) "
        f"and render the face, or write the deformed mesh. Controls: {', '.join(CONTROL_NAMES)}.",
    )
    p.add_argument("--set", action="append", default=[], metavar="NAME=VALUE",
                   help="a control value (a muscle without _left/_right: both sides); repeat "
                        "for several")
    p.add_argument("-o", "--output", required=True, help=".png/.jpg still, or .obj/.ply/.glb/.stl mesh")
    p.add_argument("--size", default="640x480", help="image WIDTHxHEIGHT (default 640x480)")
    p.add_argument("--view", default="front", choices=("front", "three-quarter", "profile", "three_quarter"), help="camera")
    add_face_options(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from ..pipeline import IMAGE_SUFFIXES, pose, still_render_options

    values = dict(pair for s in args.set for pair in parse_setting(s))
    options = {}
    if str(args.output).lower().endswith(IMAGE_SUFFIXES):
        options = {"size": size_option(args.size), "render_options": still_render_options(view=args.view)}
    pose(values, args.output, face=face_of(args), **options)
    shown = ", ".join(f"{k}={v:g}" for k, v in values.items()) or "rest"
    print(f"{args.output}: {shown}")
    return 0
