"""What the face is made of and how it is lit: albedo, gloss, baked ambient occlusion, the lights.

The renderer's material data, apart from the drawing: per-vertex linear RGB
albedo (the mesh's colours, or skin with the lips painted on), gloss, an
ambient occlusion term baked once from the rest mesh, and the light rig the
shaders' ``shade`` (``shaders/lighting.glsl``) evaluates.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import LipmotionError
from ..face import derived
from ..face.landmarks import Landmarks
from ..face.mesh import Mesh
from . import glsl
from .camera import _face_frame, _normalize

#: Skin tone for meshes without vertex colours, linear RGB in [0, 1]
#: (sRGB about 0.88, 0.70, 0.60).
DEFAULT_SKIN: tuple[float, float, float] = (0.75, 0.45, 0.32)

#: Lip tone painted on uncoloured meshes around the lip landmarks, linear RGB.
DEFAULT_LIP: tuple[float, float, float] = (0.48, 0.16, 0.14)

#: Gloss of meshes without ``vertex_gloss`` (plain skin; see the shader's ``shade``).
DEFAULT_GLOSS: float = 0.25


def paint_lips(mesh: Mesh, landmarks: Landmarks, skin=DEFAULT_SKIN, lip=DEFAULT_LIP) -> np.ndarray:
    """Per-vertex linear RGB for an uncoloured mesh: skin, with the lips tinted.

    The lip region is a lens between the mouth corners bounded by the outer
    lip midpoints (upper and lower), with a soft edge, on the front of the face.
    """
    up, fwd, left = _face_frame(landmarks)
    v = mesh.vertices
    p = landmarks.points
    cl, cr = p["mouth_corner_left"], p["mouth_corner_right"]
    centre = 0.5 * (cl + cr)
    half_w = 0.5 * float(np.linalg.norm(cl - cr))
    colors = np.tile(np.asarray(skin, np.float32), (v.shape[0], 1))
    if half_w <= 0:
        return colors
    rel = v - centre
    x = rel @ left / (half_w * 1.06)
    y = rel @ up
    z = rel @ fwd
    top = float((p["upper_lip_outer"] - centre) @ up) * 1.05
    bottom = float((p["lower_lip_outer"] - centre) @ up) * 1.05
    if top <= 0 or bottom >= 0:
        return colors
    shape = np.clip(1.0 - x * x, 0.0, None) ** 0.6  # lens: full height at the middle, 0 at corners
    yn = np.where(y >= 0, y / (top * shape + 1e-9), y / (-bottom * shape + 1e-9))
    inside = np.clip((1.0 - np.maximum(np.abs(yn), np.abs(x) ** 4)) / 0.25, 0.0, 1.0)
    # only the front surface of the lips, not the inside of the head
    depth_ok = z > -1.2 * half_w
    w = (inside * depth_ok).astype(np.float32)[:, None]
    return colors * (1.0 - w) + np.asarray(lip, np.float32) * w


def vertex_albedo(mesh: Mesh, landmarks: Landmarks | None) -> np.ndarray:
    """Per-vertex linear RGB albedo [V, 3] float32.

    The mesh's own ``vertex_colors``; for an uncoloured mesh skin, with the
    lips painted on when landmarks are given (:func:`paint_lips`).
    """
    if mesh.vertex_colors is not None:
        colors = np.asarray(mesh.vertex_colors, np.float32)
        if colors.shape != (mesh.n_vertices, 3):
            raise LipmotionError(f"{mesh.name}: vertex colours must have shape (V, 3)")
        return colors
    if landmarks is not None:
        return paint_lips(mesh, landmarks)
    return np.tile(np.asarray(DEFAULT_SKIN, np.float32), (mesh.n_vertices, 1))


def vertex_gloss(mesh: Mesh) -> np.ndarray:
    """Per-vertex gloss [V] float32 in [0, 1]: ``mesh.vertex_gloss``, else :data:`DEFAULT_GLOSS`."""
    if mesh.vertex_gloss is not None and mesh.vertex_gloss.shape == (mesh.n_vertices,):
        gloss = np.clip(mesh.vertex_gloss, 0.0, 1.0)
    else:
        gloss = np.full(mesh.n_vertices, DEFAULT_GLOSS, np.float32)
    return np.ascontiguousarray(gloss, np.float32)


def _sphere_directions(n: int) -> np.ndarray:
    """n nearly uniform unit vectors (a Fibonacci sphere), [n, 3]."""
    k = np.arange(n) + 0.5
    z = 1.0 - 2.0 * k / n
    r = np.sqrt(np.clip(1.0 - z * z, 0.0, None))
    phi = k * math.pi * (3.0 - math.sqrt(5.0))
    return np.column_stack([r * np.cos(phi), r * np.sin(phi), z])


def bake_occlusion(
    ctx, vertices: np.ndarray, faces: np.ndarray, normals: np.ndarray,
    n_directions: int = 64, resolution: int = 256,
) -> np.ndarray:
    """Ambient occlusion per vertex: the cosine-weighted share of the sky each vertex sees.

    The mesh is drawn into a depth map from each of ``n_directions`` directions
    around it (orthographic); a vertex is lit from a direction when nothing
    lies in front of it there. 1 = open, 0 = fully enclosed (the inside of
    the mouth, nostrils, eye sockets, creases).

    Parameters
    ----------
    ctx : moderngl.Context
    vertices : ndarray (V, 3)
        Positions, mesh units.
    faces : ndarray (F, 3)
    normals : ndarray (V, 3)
        Unit vertex normals.
    n_directions, resolution : int
        Directions sampled and depth map size in texels.

    Returns
    -------
    ndarray (V,), float32 in [0, 1]
    """
    v = np.asarray(vertices, np.float64)
    n = np.asarray(normals, np.float64)
    centre = 0.5 * (v.min(axis=0) + v.max(axis=0))
    radius = float(np.max(np.linalg.norm(v - centre, axis=1))) * 1.02 or 1.0
    rel = (v - centre) / radius
    prog = glsl.program(ctx, "depth")
    vbo = ctx.buffer(np.ascontiguousarray(v, np.float32).tobytes())
    ibo = ctx.buffer(np.ascontiguousarray(faces, np.int32).tobytes())
    vao = ctx.vertex_array(prog, [(vbo, "3f", "in_position")], index_buffer=ibo, index_element_size=4)
    depth = ctx.depth_texture((resolution, resolution))
    fbo = ctx.framebuffer(depth_attachment=depth)
    seen = np.zeros(len(v))
    weight = np.zeros(len(v))
    try:
        fbo.use()
        fbo.viewport = (0, 0, resolution, resolution)
        ctx.enable(ctx.DEPTH_TEST)
        ctx.depth_func = "<"
        ctx.disable(ctx.CULL_FACE)
        for d in _sphere_directions(n_directions):
            helper = np.array([0.0, 1.0, 0.0]) if abs(d[1]) < 0.9 else np.array([1.0, 0.0, 0.0])
            x = _normalize(np.cross(helper, d))
            y = np.cross(d, x)
            m = np.eye(4)
            m[0, :3], m[1, :3], m[2, :3] = x / radius, y / radius, -d / radius
            m[:3, 3] = -m[:3, :3] @ centre
            prog["u_mvp"].write(m.T.astype("f4").tobytes())
            fbo.clear(depth=1.0)
            vao.render(mode=ctx.TRIANGLES)
            dmap = np.frombuffer(depth.read(), dtype=np.float32).reshape(resolution, resolution)
            px = np.clip(((rel @ x + 1.0) * 0.5 * resolution).astype(int), 0, resolution - 1)
            py = np.clip(((rel @ y + 1.0) * 0.5 * resolution).astype(int), 0, resolution - 1)
            vd = 0.5 * (1.0 - rel @ d)  # the vertex's own depth in the map
            cos = n @ d
            tan = np.sqrt(np.clip(1.0 - cos * cos, 0.0, None)) / np.maximum(cos, 0.2)
            bias = (1.5 + 1.5 * tan) / resolution
            w = np.clip(cos, 0.0, None)
            seen += w * (vd <= dmap[py, px] + bias)
            weight += w
    finally:
        for obj in (vao, fbo, depth, ibo, vbo, prog):
            obj.release()
    return np.where(weight > 0, seen / np.maximum(weight, 1e-12), 1.0).astype(np.float32)


def rest_occlusion(
    ctx, vertices: np.ndarray, faces: np.ndarray, normals: np.ndarray,
    n_directions: int = 64, resolution: int = 256,
) -> np.ndarray:
    """:func:`bake_occlusion`, or for the built-in head its result shipped with the package
    (:mod:`lipmotion.face.derived`: 64 depth maps read back cost 0.3-0.7 s of every start)."""
    v = np.ascontiguousarray(vertices, np.float64)
    f = np.ascontiguousarray(faces, np.int64)
    n = np.ascontiguousarray(normals, np.float64)
    return derived.cached("occlusion", (v, f, n, int(n_directions), int(resolution)),
                          lambda: bake_occlusion(ctx, v, f, n, n_directions, resolution))


@dataclass(frozen=True)
class Lighting:
    """Light rig in camera space (x right, y up, z toward the viewer); colours linear RGB.

    A warm key from the upper left, a weaker cool fill from the right, a rim
    light from behind, a sky/ground hemisphere ambient and a little specular.
    """

    key_dir: tuple[float, float, float] = (-0.65, 0.50, 0.55)
    key_col: tuple[float, float, float] = (1.10, 1.02, 0.92)
    fill_dir: tuple[float, float, float] = (0.80, 0.0, 0.60)
    fill_col: tuple[float, float, float] = (0.17, 0.19, 0.24)
    rim_dir: tuple[float, float, float] = (0.55, 0.45, -0.70)
    rim_col: tuple[float, float, float] = (0.28, 0.28, 0.32)
    sky: tuple[float, float, float] = (0.08, 0.09, 0.11)
    ground: tuple[float, float, float] = (0.04, 0.035, 0.03)
    wrap: tuple[float, float, float] = (0.25, 0.12, 0.08)
    specular: float = 0.20
    exposure: float = 1.0
