"""Render quick previews of the built-in head (front, 3/4, side; rest and jaw open).

A look-at-it tool for the head's author, independent of the project's renderer:
a minimal moderngl (headless EGL) pass with vertex colours, two lights and 4x
MSAA. The "jaw open" row rotates the jaw part (the lower lip, chin, lower half of
the mouth cavity and the lower teeth, blended into the cheeks) about the jaw
pivot, as the rig would.

    python tools/preview_head.py -o head_preview.png [--resolution N] [--jaw 15]
"""

from __future__ import annotations

import argparse

import moderngl
import numpy as np
from PIL import Image

from lipmotion.face.head import build_head

VS = """
#version 330
uniform mat4 mvp;
uniform mat4 model;
in vec3 in_pos; in vec3 in_nrm; in vec3 in_col;
out vec3 v_nrm; out vec3 v_col; out vec3 v_pos;
void main() {
    gl_Position = mvp * vec4(in_pos, 1.0);
    v_nrm = mat3(model) * in_nrm; v_col = in_col; v_pos = (model * vec4(in_pos, 1.0)).xyz;
}
"""
FS = """
#version 330
in vec3 v_nrm; in vec3 v_col; in vec3 v_pos;
out vec4 f_color;
void main() {
    vec3 n = normalize(v_nrm);
    if (!gl_FrontFacing) n = -n;
    vec3 key = normalize(vec3(0.5, 0.6, 1.0));
    vec3 fill = normalize(vec3(-0.7, 0.1, 0.6));
    vec3 view = normalize(vec3(0.0, 0.0, 60.0) - v_pos);
    float d = max(dot(n, key), 0.0) * 0.85 + max(dot(n, fill), 0.0) * 0.3 + 0.12;
    vec3 h = normalize(key + view);
    float s = pow(max(dot(n, h), 0.0), 40.0) * 0.12;
    vec3 c = v_col * d + vec3(s);
    f_color = vec4(pow(c, vec3(1.0 / 2.2)), 1.0);
}
"""


def vertex_normals(v, f):
    n = np.zeros_like(v)
    fn = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
    for k in range(3):
        np.add.at(n, f[:, k], fn)
    return n / np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-12)


def perspective(fovy, aspect, near, far):
    t = 1.0 / np.tan(np.radians(fovy) / 2)
    return np.array(
        [[t / aspect, 0, 0, 0], [0, t, 0, 0],
         [0, 0, (far + near) / (near - far), 2 * far * near / (near - far)], [0, 0, -1, 0]]
    )


def rot_y(deg):
    a = np.radians(deg)
    return np.array([[np.cos(a), 0, np.sin(a), 0], [0, 1, 0, 0], [-np.sin(a), 0, np.cos(a), 0], [0, 0, 0, 1]])


def jaw_open(head, degrees):
    """Rotate the jaw part of the head about the pivot (x axis) by ``degrees``."""
    v = head.mesh.vertices.copy()
    reg = head.regions
    y0 = head.landmarks.points["upper_lip_inner"][1]
    w = np.zeros(len(v))
    sk = reg["skin"]
    ps = v[sk]
    # below the lip line: fully under the lips, fading into the cheeks and the neck
    band = 0.05 + 1.2 * np.maximum(np.abs(ps[:, 0]) - 2.2, 0.0) ** 2
    below = np.clip((y0 - ps[:, 1]) / band, 0.0, 1.0)
    below = below * below * (3 - 2 * below)
    lateral = np.clip(1.0 - (np.abs(ps[:, 0]) - 3.5) / 3.0, 0.0, 1.0)
    front = np.clip((ps[:, 2] - 1.0) / 4.0, 0.0, 1.0)
    neck = np.clip(1.0 - ((y0 - 5.5) - ps[:, 1]) / 3.0, 0.0, 1.0)
    w[sk] = below * lateral * front * np.where(ps[:, 1] < y0 - 5.5, neck, 1.0)
    w[reg["slit_lower"][1:-1]] = 1.0
    w[reg["slit_upper"]] = 0.0
    w[reg["cavity_lower"]] = 1.0
    w[reg["cavity_upper"]] = 0.0
    w[reg["teeth_lower"]] = 1.0
    p = head.jaw_pivot
    a = np.radians(degrees) * w
    d = v - p
    c, s = np.cos(a), np.sin(a)
    y = d[:, 1] * c - d[:, 2] * s
    z = d[:, 1] * s + d[:, 2] * c
    v[:, 1] = p[1] + y
    v[:, 2] = p[2] + z
    return v


def render(ctx, v, f, col, yaw, size=(480, 560), dist=62.0, target=(0.0, -3.0, 2.0)):
    w, h = size
    n = vertex_normals(v, f)
    data = np.hstack([v, n, col]).astype("f4")
    prog = ctx.program(vertex_shader=VS, fragment_shader=FS)
    vbo = ctx.buffer(data.tobytes())
    ibo = ctx.buffer(f.astype("i4").tobytes())
    vao = ctx.vertex_array(prog, [(vbo, "3f 3f 3f", "in_pos", "in_nrm", "in_col")], ibo)
    fbo = ctx.framebuffer(
        color_attachments=[ctx.renderbuffer((w, h), samples=4)],
        depth_attachment=ctx.depth_renderbuffer((w, h), samples=4),
    )
    out = ctx.framebuffer(color_attachments=[ctx.renderbuffer((w, h))])
    fbo.use()
    ctx.enable(moderngl.DEPTH_TEST)
    ctx.clear(0.25, 0.28, 0.33)
    model = rot_y(yaw) @ np.array(
        [[1, 0, 0, -target[0]], [0, 1, 0, -target[1]], [0, 0, 1, -target[2]], [0, 0, 0, 1]], float
    )
    view = np.eye(4)
    view[2, 3] = -dist
    mvp = perspective(30.0, w / h, 1.0, 200.0) @ view @ model
    prog["mvp"].write(mvp.T.astype("f4").tobytes())
    prog["model"].write(model.T.astype("f4").tobytes())
    vao.render()
    ctx.copy_framebuffer(out, fbo)
    img = Image.frombytes("RGB", (w, h), out.read(components=3)).transpose(Image.FLIP_TOP_BOTTOM)
    for o in (vao, vbo, ibo, prog, fbo, out):
        o.release()
    return img


def main():
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("-o", "--output", default="head_preview.png")
    ap.add_argument("--resolution", type=int, default=5000)
    ap.add_argument("--jaw", type=float, default=15.0)
    ap.add_argument("--zoom", action="store_true", help="close-up of the face")
    ap.add_argument("--target", type=float, nargs=3, help="look at this point (cm)")
    ap.add_argument("--dist", type=float, default=62.0, help="camera distance (cm)")
    ap.add_argument("--views", type=float, nargs="+", default=[0.0, -35.0, -90.0],
                    help="yaw angles in degrees (negative: from the subject's left)")
    args = ap.parse_args()
    head = build_head(args.resolution)
    m = head.mesh
    ctx = moderngl.create_standalone_context(backend="egl")
    kw = {}
    if args.zoom:
        kw = {"dist": 36.0, "target": (0.0, -3.5, 6.0)}
    if args.target:
        kw = {"dist": args.dist, "target": tuple(args.target)}
    views = args.views
    rows = []
    for verts in (m.vertices, jaw_open(head, args.jaw)):
        rows.append([render(ctx, verts, m.faces, m.vertex_colors, yaw, **kw) for yaw in views])
    w, h = rows[0][0].size
    sheet = Image.new("RGB", (w * len(views), h * len(rows)))
    for r, row in enumerate(rows):
        for c, img in enumerate(row):
            sheet.paste(img, (c * w, r * h))
    sheet.save(args.output)
    print(f"{args.output}: {m.n_vertices} vertices, {len(m.faces)} faces")


if __name__ == "__main__":
    main()
