"""The renderer's GLSL sources: package data files in ``lipmotion/render/shaders/``.

Each program is a ``.vert`` and a ``.frag`` file; ``lighting.glsl`` holds the
lighting both face shaders share, pulled in by an ``#include "lighting.glsl"``
line (GLSL has no include of its own, so :func:`shader_source` does it).
"""

from __future__ import annotations

import re
from functools import cache
from importlib import resources

_INCLUDE = re.compile(r'^#include "([\w.]+)"$', re.MULTILINE)


@cache
def shader_source(name: str) -> str:
    """The GLSL text of shader file ``name`` (e.g. ``"fxaa.frag"``), its includes filled in."""
    text = resources.files("lipmotion.render").joinpath("shaders", name).read_text(encoding="utf-8")
    return _INCLUDE.sub(lambda m: shader_source(m.group(1)), text)


def program(ctx, name: str):
    """A moderngl program from ``name.vert`` and ``name.frag``, or ``(vertex, fragment)`` file names."""
    vert, frag = (f"{name}.vert", f"{name}.frag") if isinstance(name, str) else name
    return ctx.program(vertex_shader=shader_source(vert), fragment_shader=shader_source(frag))
