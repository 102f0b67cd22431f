"""The OpenGL renderer: a lit, anti-aliased face, offscreen or in a window.

Real OpenGL through moderngl. Offscreen it uses a headless EGL context (Mesa's
llvmpipe on a machine without a GPU or display); a window's context can be
passed in instead, and the same drawing code then targets the window's default
framebuffer (:meth:`Renderer.draw` draws into any framebuffer).

Per frame only the vertex positions and the recomputed per-vertex normals are
uploaded; the triangle indices, colours and baked ambient occlusion stay on the
GPU. Lighting is done in linear RGB (a warm key, a cool fill, a rim light from
behind, a hemisphere ambient, a little specular, wrap diffuse that lets red
scatter further as skin does) and written out gamma-encoded as sRGB.

Offscreen frames go through a depth-tested scene framebuffer and then an
anti-aliasing pass: MSAA (a multisampled scene resolved into a plain
framebuffer) or FXAA (a post filter on the edges); on llvmpipe FXAA is the
default because MSAA costs about three times the drawing there. The readback
is top row first without a flip (the offscreen projection is mirrored).

A renderer belongs to the thread that made it (OpenGL contexts are per thread).

The rest of the render stage is plain data and numpy: :mod:`.options` (the
:class:`~lipmotion.render.options.RenderOptions` a renderer is made with),
:mod:`.camera` (the framing), :mod:`.materials` (albedo, gloss, ambient
occlusion, the lights), :mod:`.mouth_socket` and the GLSL files in
``shaders/`` (:mod:`.glsl`); the normals come from :mod:`lipmotion.face.normals`.
"""

from __future__ import annotations

import ctypes
import os
from collections.abc import Iterable, Iterator

import numpy as np

from ..errors import LipmotionError
from ..face.landmarks import Landmarks
from ..face.mesh import Mesh
from ..face.normals import VertexNormals
from . import glsl
from .camera import Camera, _face_frame, _normalize, frame_face
from .materials import rest_occlusion, vertex_albedo, vertex_gloss
from .mouth_socket import SOCKET_COLOUR, SOCKET_OCCLUSION, MouthSocket
from .options import RenderOptions

APT_PACKAGES = "libegl1 libegl-mesa0 libgl1-mesa-dri libgl1"


# --------------------------------------------------------------------------- context


_EGL_USED = False  # set once create_offscreen_context made an EGL context
_EGL = None  # libEGL (release_offscreen_context)


def create_offscreen_context():
    """A headless OpenGL 3.3+ context: EGL first, then the platform default.

    Returns
    -------
    moderngl.Context

    Raises
    ------
    LipmotionError
        When no context can be made (names the apt packages to install).
    """
    try:
        import moderngl
    except ImportError as exc:  # pragma: no cover - a declared dependency
        raise LipmotionError(f"moderngl is not installed ({exc}); run: pip install moderngl") from None
    errors = []
    backends: list[str | None] = ["egl"]
    if os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY") or os.name != "posix":
        backends.append(None)
    global _EGL_USED
    for backend in backends:
        try:
            if backend is None:
                return moderngl.create_standalone_context(require=330)
            ctx = moderngl.create_standalone_context(require=330, backend=backend)
            _EGL_USED = True
            return ctx
        except Exception as exc:  # moderngl raises plain Exception subclasses
            errors.append(f"{backend or 'default'}: {str(exc).splitlines()[0] if str(exc) else exc}")
    raise LipmotionError(
        "could not create an OpenGL context (" + "; ".join(errors) + "); install Mesa's "
        f"OpenGL and EGL libraries: apt-get install {APT_PACKAGES}"
    )


def release_offscreen_context() -> None:
    """Leave no EGL context current in this thread (``eglReleaseThread``), if EGL is loaded.

    libglvnd refuses to make a GLX context (a window's) current on a thread that still has an
    EGL one: the X error (BadAccess) ends the process. An offscreen renderer's context stays
    current after it is released, so closing one calls this, and so does a window before it
    makes its own context current.
    """
    global _EGL
    if not _EGL_USED:  # a window-only process never made an EGL context
        return
    if _EGL is None:
        try:
            _EGL = ctypes.CDLL("libEGL.so.1", mode=os.RTLD_NOLOAD | os.RTLD_GLOBAL)
        except OSError:
            return
    _EGL.eglReleaseThread()


def _ahead(items: Iterable, work) -> Iterator:
    """``work(item)`` for each item, computed one item ahead in a worker thread, in order.

    The worker stops when the consumer stops (the generator is closed or
    collected); its exception is raised in the consumer at the failed item.
    """
    import queue
    import threading

    done = object()
    slots: queue.Queue = queue.Queue(maxsize=1)
    stop = threading.Event()

    def put(result) -> bool:
        while not stop.is_set():
            try:
                slots.put(result, timeout=0.1)
                return True
            except queue.Full:
                continue
        return False

    def run():
        try:
            for item in items:
                if not put((work(item), None)):
                    return
        except BaseException as exc:  # handed to the consumer
            put((None, exc))
            return
        put((done, None))

    worker = threading.Thread(target=run, name="lipmotion-deform", daemon=True)
    worker.start()
    try:
        while True:
            value, exc = slots.get()
            if exc is not None:
                raise exc
            if value is done:
                return
            yield value
    finally:
        stop.set()
        try:  # let a worker blocked on put() see the stop
            slots.get_nowait()
        except queue.Empty:
            pass
        worker.join(timeout=5.0)


def _face_groups(mesh: Mesh, faces: np.ndarray) -> np.ndarray:
    """Group of each face for per-group back-face culling: its first vertex's part, or 0.

    A mesh without parts is one group (culled or not as a whole).
    """
    labels = getattr(mesh, "part_labels", None)
    if labels is None or len(faces) == 0:
        return np.zeros(len(faces), np.int64)
    labels = np.asarray(labels, np.int64)
    _, group = np.unique(labels[faces[:, 0]], return_inverse=True)
    return group.reshape(-1).astype(np.int64)

#: Pixels around a redrawn region that the post pass also redraws (FXAA reads up to 4 px away).
POST_MARGIN_PX = 8


def _union_box(a, b):
    """Smallest (x, y, w, h) box holding both (None: an empty box)."""
    if a is None or a[2] <= 0 or a[3] <= 0:
        return b
    if b is None or b[2] <= 0 or b[3] <= 0:
        return a
    x0, y0 = min(a[0], b[0]), min(a[1], b[1])
    x1, y1 = max(a[0] + a[2], b[0] + b[2]), max(a[1] + a[3], b[1] + b[3])
    return (x0, y0, x1 - x0, y1 - y0)


def _intersect_box(a, b):
    x0, y0 = max(a[0], b[0]), max(a[1], b[1])
    x1, y1 = min(a[0] + a[2], b[0] + b[2]), min(a[1] + a[3], b[1] + b[3])
    return (x0, y0, max(x1 - x0, 0), max(y1 - y0, 0))


#: Renderer strings of software rasterisers (where "auto" anti-aliasing picks FXAA).
SOFTWARE_RENDERERS = ("llvmpipe", "softpipe", "swrast", "software")

#: Back faces may cover at most this share of the image for culling to be harmless: 2 pixels
#: at 320x240 (the default head's lip corners show one each at a 14-degree jaw there), 9 at 640x480.
CULL_TOLERANCE = 3e-5

#: In "auto" mode, lighting is evaluated per pixel when the median triangle on
#: screen is larger than this many pixels, per vertex otherwise.
PIXEL_SHADING_MIN_AREA_PX = 40.0


# --------------------------------------------------------------------------- renderer


def _median_screen_area(vertices, faces, camera: Camera, size) -> float:
    """Median on-screen area (pixels) of the front-facing triangles inside the frame."""
    w, h = size
    v4 = np.c_[vertices, np.ones(len(vertices))]
    clip = v4 @ (camera.projection_matrix(w / h) @ camera.view_matrix()).T
    wc = clip[:, 3:4]
    ndc = clip[:, :2] / np.where(np.abs(wc) < 1e-12, 1e-12, wc)
    px = (ndc + 1.0) * 0.5 * np.array([w, h])
    a, b, c = px[faces[:, 0]], px[faces[:, 1]], px[faces[:, 2]]
    area = 0.5 * ((b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (c[:, 0] - a[:, 0]))
    centre = (a + b + c) / 3.0
    inside = (area > 0) & np.all((centre >= 0) & (centre <= [w, h]), axis=1) & np.all(wc[faces, 0] > 0, axis=1)
    return float(np.median(area[inside])) if np.any(inside) else 0.0


class Renderer:
    """Draws one mesh (fixed topology, moving vertices) with OpenGL.

    Parameters
    ----------
    mesh : Mesh
        The face at rest: its faces, rest vertices (for framing) and colours
        (``mesh.vertex_colors``, linear RGB; uncoloured meshes get skin, with
        the lips tinted when landmarks are given:
        :func:`~lipmotion.render.materials.vertex_albedo`).
    landmarks : Landmarks, optional
        Used to frame the face (see :func:`~lipmotion.render.camera.frame_face`)
        and to tint the lips.
    size : (int, int)
        Image width and height in pixels.
    options : RenderOptions, optional
        How to draw (:class:`~lipmotion.render.options.RenderOptions`: the
        view, the lighting, the shading, the anti-aliasing, ...); default
        ``RenderOptions()``. :attr:`shading`, :attr:`antialias` and
        :attr:`samples` say what "auto" became; :attr:`n_culled_faces` says
        how many triangles are drawn with their back faces culled, and
        :attr:`cull_back_faces` is True when that is all of them.
    window : glfw window, optional
        Draw into this window: its OpenGL context is made current and wrapped,
        and :meth:`present` draws into its default framebuffer.
    context : moderngl.Context, optional
        Use an existing context (e.g. ``moderngl.create_context()`` of a window
        the caller made current); :meth:`close` does not release it.
    probe_vertices : iterable of ndarray (V, 3), optional
        Extreme poses (e.g. the widest jaw opening of a track) to include in
        the decision on back-face culling (``options.cull_back_faces`` None).
    """

    def __init__(
        self,
        mesh: Mesh,
        landmarks: Landmarks | None = None,
        size: tuple[int, int] = (640, 480),
        options: RenderOptions | None = None,
        *,
        window=None,
        context=None,
        probe_vertices: Iterable[np.ndarray] | None = None,
    ):
        import moderngl

        width, height = (int(size[0]), int(size[1]))
        if width <= 0 or height <= 0:
            raise LipmotionError(f"image size must be positive, got {size[0]}x{size[1]}")
        if mesh.faces.size == 0:
            raise LipmotionError(f"{mesh.name}: the mesh has no faces; nothing to render")
        options = RenderOptions() if options is None else options
        self.options = options
        self.mesh = mesh
        self.landmarks = landmarks
        self.size = (width, height)
        self._matrix_cache: dict = {}
        self.background = tuple(float(c) for c in options.background)
        self.window = window
        self._closed = True
        self._owns_context = False
        self._objects: list = []  # GL objects to release, in creation order
        if context is not None:
            self.ctx = context
        elif window is not None:
            import glfw

            glfw.make_context_current(window)
            self.ctx = moderngl.create_context()
        else:
            self.ctx = create_offscreen_context()
            self._owns_context = True
        ctx = self.ctx
        self.n_vertices = mesh.n_vertices
        self.normals = VertexNormals(mesh.faces, mesh.n_vertices, mesh.corneas)
        faces = self._oriented_faces(mesh)
        self._camera = options.camera or frame_face(mesh.vertices, landmarks, width / height,
                                                    options.view, options.zoom)
        self.lighting = options.lighting
        shading = options.shading
        if shading == "auto":
            area = _median_screen_area(mesh.vertices, faces, self.camera, self.size)
            shading = "pixel" if area > PIXEL_SHADING_MIN_AREA_PX else "vertex"
        self.shading = shading
        renderer_name = str(ctx.info.get("GL_RENDERER", "")).lower()
        self.software = any(name in renderer_name for name in SOFTWARE_RENDERERS)
        antialias, samples = options.antialias, int(options.samples)
        if antialias == "auto":
            antialias = "none" if samples <= 1 else ("fxaa" if self.software else "msaa")
        max_samples = int(getattr(ctx, "max_samples", 0) or 0)
        self.samples = min(samples, max_samples) if antialias == "msaa" else 0
        if antialias == "msaa" and self.samples < 2:
            antialias = "none"
            self.samples = 0
        self.antialias = antialias if window is None else "none"

        colors = vertex_albedo(mesh, landmarks)

        def keep(obj):
            self._objects.append(obj)
            return obj

        if shading == "vertex":
            self.program = keep(glsl.program(ctx, "face_vertex_lit"))
        else:
            self.program = keep(glsl.program(ctx, "face_pixel_lit"))
        nbytes = mesh.n_vertices * 12
        self._vbo_pos = keep(ctx.buffer(reserve=nbytes, dynamic=True))
        self._vbo_nrm = keep(ctx.buffer(reserve=nbytes, dynamic=True))
        if options.occlusion:
            self.occlusion = rest_occlusion(ctx, mesh.vertices, faces,
                                            self.normals(mesh.vertices))
        else:
            self.occlusion = np.ones(mesh.n_vertices, np.float32)
        albedo_ao = np.column_stack([np.clip(colors, 0, 1), self.occlusion]).astype(np.float32)
        self._vbo_col = keep(ctx.buffer(np.ascontiguousarray(albedo_ao).tobytes()))
        self._vbo_gloss = keep(ctx.buffer(vertex_gloss(mesh).tobytes()))
        self._ibo = keep(ctx.buffer(np.ascontiguousarray(faces, np.int32).tobytes()))
        content = [
            (self._vbo_pos, "3f", "in_position"),
            (self._vbo_nrm, "3f", "in_normal"),
            (self._vbo_col, "4f", "in_color"),
            (self._vbo_gloss, "1f", "in_gloss"),
        ]
        self.vao = keep(ctx.vertex_array(self.program, content, index_buffer=self._ibo, index_element_size=4))
        self._set_uniforms()

        # offscreen: draw into `_scene`, post-process (FXAA / MSAA resolve) into `_output`
        self._scene = self._output = None
        self._post = self._post_vao = None
        self._edges = self._edges_vao = None
        self._scene_texture = None
        if window is None:
            w_h = self.size
            if self.antialias == "none":
                self._scene = keep(ctx.framebuffer(
                    color_attachments=[keep(ctx.renderbuffer(w_h, components=4))],
                    depth_attachment=keep(ctx.depth_renderbuffer(w_h)),
                ))
                self._output = self._scene
            else:
                out_depth = None
                if self.antialias == "fxaa":
                    tex = keep(ctx.texture(w_h, 4))
                    tex.filter = (moderngl.LINEAR, moderngl.LINEAR)
                    tex.repeat_x = tex.repeat_y = False
                    depth = keep(ctx.depth_renderbuffer(w_h))
                    out_depth = keep(ctx.depth_renderbuffer(w_h))
                    self._post = keep(glsl.program(ctx, ("fullscreen.vert", "fxaa.frag")))
                    self._post["u_texel"].value = (1.0 / w_h[0], 1.0 / w_h[1])
                    self._edges = keep(glsl.program(ctx, ("fullscreen.vert", "fxaa_edges.frag")))
                    self._edges["u_image"].value = 0
                    self._edges_vao = keep(ctx.vertex_array(self._edges, []))
                else:
                    tex = keep(ctx.texture(w_h, 4, samples=self.samples))
                    depth = keep(ctx.depth_renderbuffer(w_h, samples=self.samples))
                    self._post = keep(glsl.program(ctx, ("fullscreen.vert", "msaa_resolve.frag")))
                    self._post["u_samples"].value = self.samples
                self._post["u_image"].value = 0
                self._scene_texture = tex
                self._scene = keep(ctx.framebuffer(color_attachments=[tex], depth_attachment=depth))
                self._output = keep(ctx.framebuffer(
                    color_attachments=[keep(ctx.renderbuffer(w_h, components=4))], depth_attachment=out_depth,
                ))
                self._post_vao = keep(ctx.vertex_array(self._post, []))
        self._closed = False
        self.cull_back_faces = False
        self.n_culled_faces = 0
        self._faces = faces
        if options.cull_back_faces is None:
            poses = [mesh.vertices] + [np.asarray(p) for p in ([] if probe_vertices is None else probe_vertices)]
            group = _face_groups(mesh, faces)
            shown = np.zeros(int(group.max()) + 1)
            for p in poses:
                np.maximum(shown, self._back_face_share_by_group(p, group), out=shown)
            cullable = shown[group] <= CULL_TOLERANCE
            if cullable.any() and not cullable.all():
                # the groups whose back faces never show first (drawn culled), the others after;
                # stable, so each group keeps its order (and the depth ties their outcome)
                order = np.argsort(~cullable, kind="stable")
                self._faces = faces = np.ascontiguousarray(faces[order])
                self._ibo.write(np.ascontiguousarray(faces, np.int32).tobytes())
            self.n_culled_faces = int(cullable.sum())
        elif options.cull_back_faces:
            self.n_culled_faces = len(faces)
        self.cull_back_faces = self.n_culled_faces == len(faces)
        self.incremental = bool(options.incremental)
        self._face_columns = tuple(np.ascontiguousarray(faces[:, k]) for k in range(3))
        self._region_valid = False
        self._last_pose_box = None
        self.socket = None
        if options.mouth_socket and landmarks is not None and "mouth_socket" not in (mesh.part_names or ()):
            self.socket = MouthSocket.derive(mesh, landmarks)
        self._socket_vao = None
        if self.socket is not None:
            sk = self.socket
            n = sk.n_vertices
            self._socket_pos = keep(ctx.buffer(reserve=n * 12, dynamic=True))
            fwd = np.asarray(_face_frame(landmarks)[1], np.float32)
            nrm = np.tile(fwd, (n, 1)).astype(np.float32)  # the cavity faces the mouth's opening
            k = len(sk.loop)  # darker toward the back: rim, inner ring, centre
            ao = np.r_[np.full(k, SOCKET_OCCLUSION[0]), np.full(k, SOCKET_OCCLUSION[1]), SOCKET_OCCLUSION[2]]
            col = np.column_stack([np.tile(SOCKET_COLOUR, (n, 1)), ao]).astype(np.float32)
            self._socket_vao = keep(ctx.vertex_array(self.program, [
                (self._socket_pos, "3f", "in_position"),
                (keep(ctx.buffer(np.ascontiguousarray(nrm).tobytes())), "3f", "in_normal"),
                (keep(ctx.buffer(np.ascontiguousarray(col).tobytes())), "4f", "in_color"),
                (keep(ctx.buffer(np.zeros(n, np.float32).tobytes())), "1f", "in_gloss"),
            ], index_buffer=keep(ctx.buffer(np.ascontiguousarray(sk.faces, np.int32).tobytes())),
                index_element_size=4))
        self.set_vertices(mesh.vertices)
        self._rest_vertices = self._vertices.copy()
        self._rest_normals = self._normals.copy()

    @property
    def camera(self) -> Camera:
        """The camera; assign a new :class:`Camera` to move it."""
        return self._camera

    @camera.setter
    def camera(self, camera: Camera) -> None:
        self._camera = camera
        self._matrix_cache.clear()
        self._region_valid = False
        self._set_uniforms()

    # -- setup helpers -------------------------------------------------------

    @staticmethod
    def _oriented_faces(mesh: Mesh) -> np.ndarray:
        """Faces wound so that their normals point out of the surface (all flipped if not)."""
        v = mesh.vertices
        f = mesh.faces
        a, b, c = v[f[:, 0]], v[f[:, 1]], v[f[:, 2]]
        n = np.cross(b - a, c - a)
        centroid = (a + b + c) / 3.0
        centre = 0.5 * (v.min(axis=0) + v.max(axis=0))
        outward = float(np.sum(n * (centroid - centre)))
        return f[:, [0, 2, 1]] if outward < 0 else f

    def _set_uniforms(self) -> None:
        lt = self.lighting
        values = {
            "u_key_dir": _normalize(np.asarray(lt.key_dir, float)),
            "u_fill_dir": _normalize(np.asarray(lt.fill_dir, float)),
            "u_rim_dir": _normalize(np.asarray(lt.rim_dir, float)),
            "u_key_col": lt.key_col,
            "u_fill_col": lt.fill_col,
            "u_rim_col": lt.rim_col,
            "u_sky": lt.sky,
            "u_ground": lt.ground,
            "u_wrap": lt.wrap,
            "u_spec": lt.specular,
            "u_exposure": lt.exposure,
        }
        for name, value in values.items():
            if name in self.program:  # the GLSL compiler drops unused uniforms
                v = np.asarray(value, float)
                self.program[name].value = float(v) if v.ndim == 0 else tuple(float(x) for x in v)
        self.program["u_view"].write(self._model_view().T.astype("f4").tobytes())

    def _model_view(self) -> np.ndarray:
        """The camera's view matrix times the head's rigid motion (:meth:`set_model`)."""
        model = getattr(self, "_model", None)
        view = self.camera.view_matrix()
        return view if model is None else view @ model

    def set_model(self, model: np.ndarray | None) -> None:
        """Move the whole mesh rigidly: a 4x4 matrix (mesh units) or None (identity).

        Cheaper than moving every vertex (the normals and the unchanged pixels
        stay valid): a head that turns while its lips move. A change redraws the
        whole frame.
        """
        m = None if model is None else np.asarray(model, dtype=np.float64)
        if m is not None and np.array_equal(m, np.eye(4)):
            m = None
        old = getattr(self, "_model", None)
        if (m is None and old is None) or (m is not None and old is not None and np.array_equal(m, old)):
            return
        self._model = m
        self._model_changed = True
        self._matrix_cache.clear()  # draw() writes the new model-view

    def back_face_share(self, vertices: np.ndarray) -> float:
        """Share of the image where a back face is the nearest surface, for one pose."""
        return float(self._back_face_share_by_group(vertices, np.zeros(len(self._faces), np.int64))[0])

    def _back_face_share_by_group(self, vertices: np.ndarray, group: np.ndarray) -> np.ndarray:
        """Share of the image where a back face of each face group is the nearest surface.

        Parameters
        ----------
        vertices : ndarray (V, 3)
            One pose, mesh units (uploaded: the next frame uploads its own).
        group : ndarray (F,), int
            Group of each face of the index buffer (in its order), 0..G-1.

        Returns
        -------
        ndarray (G,), float64: pixels / all pixels of the image, per group.
        """
        self._check_open()
        ctx = self.ctx
        v = np.ascontiguousarray(vertices, dtype=np.float32)
        if v.shape != (self.n_vertices, 3):
            raise ValueError(f"vertices must have shape ({self.n_vertices}, 3), got {v.shape}")
        w, h = self.size
        prog = glsl.program(ctx, "back_face_probe")
        color = ctx.renderbuffer((w, h), components=4)
        depth = ctx.depth_renderbuffer((w, h))
        fbo = ctx.framebuffer(color_attachments=[color], depth_attachment=depth)
        vao = ctx.vertex_array(prog, [(self._vbo_pos, "3f", "in_position")], index_buffer=self._ibo,
                               index_element_size=4)
        n_groups = int(group.max()) + 1 if len(group) else 1
        try:
            self._vbo_pos.write(v)
            prog["u_view"].write(self.camera.view_matrix().T.astype("f4").tobytes())
            prog["u_proj"].write(self.camera.projection_matrix(w / h).T.astype("f4").tobytes())
            fbo.use()
            fbo.viewport = (0, 0, w, h)
            ctx.enable(ctx.DEPTH_TEST)
            ctx.disable(ctx.CULL_FACE)
            ctx.front_face = "ccw"
            fbo.clear(0.0, 0.0, 0.0, 0.0, depth=1.0)
            vao.render(mode=ctx.TRIANGLES)
            rgba = np.frombuffer(fbo.read(components=4, alignment=1), dtype=np.uint8).reshape(-1, 4)
            back = rgba[rgba[:, 3] > 127, :3].astype(np.int64)  # alpha: a back face is nearest
            face = back[:, 0] | (back[:, 1] << 8) | (back[:, 2] << 16)  # its primitive number
            face = face[face < len(group)]
            return np.bincount(group[face], minlength=n_groups)[:n_groups] / float(w * h)
        finally:
            for obj in (vao, fbo, color, depth, prog):
                obj.release()

    # -- per frame -------------------------------------------------------------

    def set_vertices(self, vertices: np.ndarray, normals: np.ndarray | None = None) -> None:
        """Upload one frame: positions [V, 3] in mesh units, normals [V, 3] (computed if None)."""
        self._check_open()
        v = np.ascontiguousarray(vertices, dtype=np.float32)
        if v.shape != (self.n_vertices, 3):
            raise ValueError(f"vertices must have shape ({self.n_vertices}, 3), got {v.shape}")
        if normals is not None:
            n = np.ascontiguousarray(normals, dtype=np.float32)
        elif getattr(self, "_rest_vertices", None) is not None:
            n = self.normals.partial(v[None], self._rest_vertices)[0]  # only around what moved
        else:
            n = self.normals(v)
        self._vbo_pos.write(v)
        self._vbo_nrm.write(n)
        if self.socket is not None:
            self._socket_pos.write(self.socket.positions(v))
        self._vertices = v
        self._normals = n

    def draw(self, framebuffer, flip_y: bool = False, viewport: tuple[int, int, int, int] | None = None,
             scissor: tuple[int, int, int, int] | None = None) -> None:
        """Clear ``framebuffer`` and draw the current vertices into it (no post-processing).

        Works on any moderngl framebuffer: the offscreen one, or a window's
        ``ctx.screen``. ``flip_y`` draws upside down (for top-row-first readback).
        ``scissor`` (x, y, w, h) limits the clear and the drawing to that box.
        """
        self._check_open()
        ctx = self.ctx
        framebuffer.use()
        if viewport is None:
            w, h = framebuffer.size if framebuffer.size[0] > 0 else self.size
            viewport = (0, 0, w, h)
        framebuffer.viewport = viewport
        aspect = viewport[2] / max(viewport[3], 1)
        self.program["u_proj"].write(self._matrices(aspect, flip_y)[0])
        self.program["u_view"].write(self._model_view().T.astype("f4").tobytes())
        ctx.enable(ctx.DEPTH_TEST)
        ctx.depth_func = "<"
        # a flipped projection mirrors the winding; keep gl_FrontFacing true outside
        ctx.front_face = "cw" if flip_y else "ccw"
        r, g, b = self.background
        framebuffer.scissor = scissor
        framebuffer.clear(r, g, b, 1.0, depth=1.0, viewport=scissor)
        n_all, n_cull = len(self._faces), self.n_culled_faces
        if n_cull:  # the first n_cull faces: their back faces never show
            ctx.enable(ctx.CULL_FACE)
            ctx.cull_face = "back"
            self.vao.render(mode=ctx.TRIANGLES, vertices=3 * n_cull)
        if n_cull < n_all:
            ctx.disable(ctx.CULL_FACE)
            self.vao.render(mode=ctx.TRIANGLES, vertices=3 * (n_all - n_cull), first=3 * n_cull)
        if self._socket_vao is not None:  # last: only where the face leaves a hole in front of it
            ctx.disable(ctx.CULL_FACE)
            self._socket_vao.render(mode=ctx.TRIANGLES)
        framebuffer.scissor = None

    def _matrices(self, aspect: float, flip_y: bool) -> tuple[bytes, np.ndarray]:
        """(projection as GL bytes, float32 [4, 4] projection @ view), cached per target."""
        key = (round(aspect, 6), flip_y)
        hit = self._matrix_cache.get(key)
        if hit is None:
            proj = self.camera.projection_matrix(aspect, flip_y)
            full = (proj @ self._model_view()).astype(np.float32)
            hit = (proj.T.astype("f4").tobytes(), np.ascontiguousarray(full[[0, 1, 3]].T))
            self._matrix_cache[key] = hit
        return hit

    def project(self, points: np.ndarray) -> np.ndarray:
        """Image coordinates of 3-D points: [N, 3] mesh units -> [N, 2] pixels.

        x to the right and y down from the top-left corner of the rendered
        image (row = y, column = x); points behind the camera give nan.
        """
        w, h = self.size
        p = np.atleast_2d(np.asarray(points, dtype=np.float64))
        m = self.camera.projection_matrix(w / h) @ self.camera.view_matrix()
        clip = p @ m[:3, :3].T + m[:3, 3]
        cw = p @ m[3, :3] + m[3, 3]
        with np.errstate(divide="ignore", invalid="ignore"):
            ndc = clip[:, :2] / cw[:, None]
        ndc[cw <= 0] = np.nan
        return np.column_stack([(ndc[:, 0] + 1) * 0.5 * w, (1 - ndc[:, 1]) * 0.5 * h])

    def _screen_box(self) -> tuple[int, int, int, int]:
        """Pixel box (x, y, w, h) of the framebuffer that the flipped drawing covers, padded."""
        return self._project_box(self._vertices)

    def _pose_box(self) -> tuple[int, int, int, int] | None:
        """Framebuffer box (x, y, w, h) of the triangles that differ from the rest pose, padded.

        A triangle differs when one of its vertices moved or its normal turned.
        None when nothing differs (the rest pose). Boxes are in the flipped
        framebuffer's pixels, like :meth:`_screen_box`.
        """
        moved = ((self._vertices != self._rest_vertices) | (self._normals != self._rest_normals)).any(axis=1)
        if not moved.any():
            return None
        corners = self._face_columns
        tri = moved[corners[0]] | moved[corners[1]] | moved[corners[2]]  # ~2x a gather of [F, 3]
        touched = np.zeros(self.n_vertices, dtype=bool)  # a mask, not np.unique: 20x cheaper
        for column in corners:
            touched[column[tri]] = True
        points = self._vertices[touched]
        if self.socket is not None and moved[self.socket.loop].any():
            points = np.concatenate([points, self.socket.positions(self._vertices),
                                     self.socket.positions(self._rest_vertices)])
        return self._project_box(points)

    def _project_box(self, points: np.ndarray, pad: int = 3) -> tuple[int, int, int, int]:
        w, h = self.size
        m = self._matrices(w / h, True)[1]  # [4, 3]: clip x, y, w from homogeneous positions
        # rows x, y, w over the points (contiguous: 3-4 times as fast as columns of [N, 3])
        clip = np.ascontiguousarray(m[:3].T) @ np.asarray(points, np.float32).T
        clip += m[3][:, None]
        cw = clip[2]
        if not cw.min() > 1e-9:
            return (0, 0, w, h)  # geometry behind the eye: no safe box
        x = clip[0] / cw
        y = clip[1] / cw
        x0 = max(int(np.floor((x.min() + 1) * 0.5 * w)) - pad, 0)
        x1 = min(int(np.ceil((x.max() + 1) * 0.5 * w)) + pad, w)
        y0 = max(int(np.floor((y.min() + 1) * 0.5 * h)) - pad, 0)
        y1 = min(int(np.ceil((y.max() + 1) * 0.5 * h)) + pad, h)
        if x1 <= x0 or y1 <= y0:
            return (0, 0, 0, 0)
        return (x0, y0, x1 - x0, y1 - y0)

    def _finish_offscreen(self) -> None:
        """Draw the scene offscreen and post-process it into the output framebuffer.

        The post pass (FXAA or MSAA resolve) only runs over the box the mesh
        covers; the rest of the output is plain background.

        After the first frame only the region that can have changed is drawn
        again: the box of the triangles that differ from the rest pose now,
        joined with that box of the previous frame (where the face may have
        returned to rest), and for the post pass a margin around it (FXAA reads
        a few pixels away). Outside that region every pixel already holds what
        a full redraw would give, because the triangles there are at rest. A
        speaking face moves its jaw and lips while the rest of the head stays
        still, so on a software rasteriser this saves about a sixth of the
        render time (benchmarks/render.py --full-redraw), and a pause costs
        no drawing at all.
        """
        w, h = self.size
        if getattr(self, "_model_changed", False):  # the whole head moved
            self._region_valid = False
            self._model_changed = False
        if getattr(self, "_model", None) is not None:
            pose = (0, 0, w, h)  # a moved head differs from its rest pose everywhere
        else:
            pose = self._pose_box()
        if self._region_valid and self.incremental:
            region = _union_box(pose, self._last_pose_box)
        else:
            region = (0, 0, w, h)
        self._last_pose_box = pose
        self._region_valid = True
        if region is None or region[2] <= 0 or region[3] <= 0:
            return  # nothing differs from the last frame
        full = region == (0, 0, w, h)
        ctx = self.ctx
        self.draw(self._scene, flip_y=True, scissor=None if full else region)
        if self._post_vao is None:
            return
        out = self._output
        out.use()
        out.viewport = (0, 0, w, h)
        box = self._screen_box()
        if not full:  # the post pass's margin, within the face's box
            m = POST_MARGIN_PX
            grown = (region[0] - m, region[1] - m, region[2] + 2 * m, region[3] + 2 * m)
            region = _intersect_box(grown, (0, 0, w, h))
            box = _intersect_box(box, region)
        r, g, b = self.background
        out.scissor = None if full else region
        out.clear(r, g, b, 1.0, depth=1.0, viewport=None if full else region)
        if box[2] > 0 and box[3] > 0:
            out.scissor = box
            ctx.disable(ctx.CULL_FACE)
            self._scene_texture.use(0)
            if self._edges_vao is not None:
                # pass 1: copy + mark edges (depth 0); pass 2: FXAA where depth 0.5 > 0
                ctx.enable(ctx.DEPTH_TEST)
                ctx.depth_func = "1"
                self._edges_vao.render(mode=ctx.TRIANGLES, vertices=3)
                ctx.depth_func = ">"
                out.depth_mask = False
                self._post_vao.render(mode=ctx.TRIANGLES, vertices=3)
                out.depth_mask = True
                ctx.depth_func = "<"
            else:
                ctx.disable(ctx.DEPTH_TEST)
                self._post_vao.render(mode=ctx.TRIANGLES, vertices=3)
        out.scissor = None

    def render_into(
        self, vertices: np.ndarray | None, out: np.ndarray, normals: np.ndarray | None = None
    ) -> np.ndarray:
        """Render one frame into ``out`` (uint8 [H, W, 3], C-contiguous) and return it.

        ``vertices`` None re-renders the last uploaded frame.
        """
        self._check_open()
        if self._output is None:
            raise LipmotionError("this renderer draws into a window; use present() or draw()")
        w, h = self.size
        if out.shape != (h, w, 3) or out.dtype != np.uint8 or not out.flags.c_contiguous:
            raise ValueError(f"out must be a C-contiguous uint8 array of shape ({h}, {w}, 3)")
        if vertices is not None:
            self.set_vertices(vertices, normals)
        self._finish_offscreen()
        self._output.read_into(out, components=3, alignment=1)
        return out

    def render(self, vertices: np.ndarray | None = None) -> np.ndarray:
        """One frame: vertices [V, 3] (None: the last uploaded) -> uint8 [H, W, 3], top row first."""
        w, h = self.size
        return self.render_into(vertices, np.empty((h, w, 3), np.uint8))

    def render_many(self, vertices_iter: Iterable[np.ndarray],
                    models: Iterable[np.ndarray] | None = None) -> Iterator[np.ndarray]:
        """Render a sequence lazily: each item is one frame [V, 3] or a chunk [T, V, 3].

        Yields a new uint8 [H, W, 3] image per frame (the caller may keep it);
        the normals of a chunk are computed in one batch. ``models``: one 4x4
        rigid motion per frame (:meth:`set_model`), e.g. the head's turn.

        The next item is taken from ``vertices_iter`` (e.g. deformed) and its
        normals computed in a worker thread while this one is drawn: numpy
        works outside the GIL, so on two cores it overlaps with the OpenGL
        calls, which wait for the rasteriser's threads. At most two items are
        ahead (one waiting, one being worked on); an error in the worker is
        raised here, at that item.
        """
        w, h = self.size
        model_iter = iter(models) if models is not None else None
        rest = self._rest_vertices

        def with_normals(item):
            arr = np.asarray(item, dtype=np.float32)
            if arr.ndim == 3:
                return arr, self.normals.partial(arr, rest)
            return arr, None

        for arr, normals in _ahead(vertices_iter, with_normals):
            if arr.ndim == 2:
                if model_iter is not None:
                    self.set_model(next(model_iter))
                yield self.render_into(arr, np.empty((h, w, 3), np.uint8))
            elif arr.ndim == 3:
                for k in range(arr.shape[0]):
                    if model_iter is not None:
                        self.set_model(next(model_iter))
                    yield self.render_into(arr[k], np.empty((h, w, 3), np.uint8), normals[k])
            else:
                raise ValueError(f"expected vertices of shape (V, 3) or (T, V, 3), got {arr.shape}")

    def present(self, vertices: np.ndarray | None = None, swap: bool = True) -> None:
        """Window mode: draw into the default framebuffer (``ctx.screen``), then swap buffers."""
        self._check_open()
        if vertices is not None:
            self.set_vertices(vertices)
        screen = self.ctx.screen
        if self.window is not None:
            import glfw

            fw, fh = glfw.get_framebuffer_size(self.window)
            self.draw(screen, viewport=(0, 0, max(fw, 1), max(fh, 1)))
            if swap:
                glfw.swap_buffers(self.window)
        else:
            self.draw(screen)

    # -- lifetime ----------------------------------------------------------------

    def _check_open(self) -> None:
        if self._closed:
            raise LipmotionError("the renderer is closed")
        self._make_current()

    def _make_current(self) -> None:
        """Make this renderer's own offscreen context current in this thread, if it is not.

        OpenGL calls go to the thread's current context: without this, a
        renderer made before another one (two alive at once) would draw with
        the newer one's state and objects. About 2 us a call (eglMakeCurrent
        of the current context), so it is done on every call, whatever else
        (a window) made its context current in between.
        """
        if self._owns_context:
            self.ctx.__enter__()

    def close(self) -> None:
        """Release the GPU objects (and the context, if this renderer made it). Idempotent."""
        if getattr(self, "_closed", True):
            return
        self._make_current()  # release the objects in their own context
        self._closed = True
        for obj in reversed(self._objects):
            obj.release()
        self._objects.clear()
        if self._owns_context:
            self.ctx.release()
            release_offscreen_context()

    def __enter__(self) -> Renderer:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
