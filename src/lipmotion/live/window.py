"""The live window: the head, drawn by OpenGL into a glfw window, with a text overlay.

:class:`LiveWindow` opens a glfw window with an OpenGL 3.3 core context and
draws through :class:`lipmotion.render.gl.Renderer` into its default
framebuffer. Each :meth:`LiveWindow.draw` deforms the whole mesh for one
control vector (the rig's one matrix product, on the display thread, not the
audio path), draws it, draws the overlay text (frames per second, latency,
xruns: rasterised by Pillow into a texture only when it changes) and swaps.

:func:`run_window` is the display loop used by ``lipmotion live`` and
``lipmotion play``: it asks a callback for the frame to show now, draws it and
caps the frame rate.

Needs a display: ``DISPLAY`` (X11, e.g. Xvfb on a server) or Wayland. Without
one the error says to run without the window (``--no-window``).
"""

from __future__ import annotations

import os
import time
from collections import deque
from collections.abc import Callable

import numpy as np

from ..controls import ControlVector
from ..errors import LipmotionError
from ..face.life import LifeApplier, LiveLife
from ..render.gl import Renderer, release_offscreen_context
from ..render.options import RenderOptions

_OVERLAY_VS = """
#version 330
in vec2 in_pos;
in vec2 in_uv;
out vec2 v_uv;
void main() { v_uv = in_uv; gl_Position = vec4(in_pos, 0.0, 1.0); }
"""

_OVERLAY_FS = """
#version 330
uniform sampler2D u_tex;
in vec2 v_uv;
out vec4 f_color;
void main() { f_color = texture(u_tex, v_uv); }
"""


def _font(size: int):
    from PIL import ImageFont

    try:
        return ImageFont.load_default(size=size)
    except TypeError:  # Pillow without FreeType sizes
        return ImageFont.load_default()


class _Overlay:
    """Text in the top-left corner: a Pillow-rasterised RGBA texture on a quad."""

    def __init__(self, ctx, font_size: int = 14):
        self.ctx = ctx
        self.font = _font(font_size)
        self.program = ctx.program(vertex_shader=_OVERLAY_VS, fragment_shader=_OVERLAY_FS)
        self.vbo = ctx.buffer(reserve=4 * 4 * 4, dynamic=True)
        self.vao = ctx.vertex_array(self.program, [(self.vbo, "2f 2f", "in_pos", "in_uv")])
        self.texture = None
        self.text = None
        self.size = (0, 0)

    def _raster(self, text: str) -> None:
        from PIL import Image, ImageDraw

        lines = text.split("\n")
        probe = ImageDraw.Draw(Image.new("RGBA", (1, 1)))
        boxes = [probe.textbbox((0, 0), ln or " ", font=self.font) for ln in lines]
        line_h = max(b[3] - b[1] for b in boxes) + 4
        w = max(b[2] - b[0] for b in boxes) + 12
        h = line_h * len(lines) + 8
        img = Image.new("RGBA", (w, h), (0, 0, 0, 150))
        draw = ImageDraw.Draw(img)
        for i, ln in enumerate(lines):
            draw.text((6, 4 + i * line_h), ln, font=self.font, fill=(235, 235, 235, 255))
        data = np.asarray(img)[::-1].copy()  # OpenGL rows start at the bottom
        if self.texture is None or self.size != (w, h):
            if self.texture is not None:
                self.texture.release()
            self.texture = self.ctx.texture((w, h), 4, data.tobytes())
            self.texture.filter = (self.ctx.NEAREST, self.ctx.NEAREST)
            self.size = (w, h)
        else:
            self.texture.write(data.tobytes())
        self.text = text

    def draw(self, text: str, viewport: tuple[int, int]) -> None:
        if not text:
            return
        if text != self.text:
            self._raster(text)
        vw, vh = max(viewport[0], 1), max(viewport[1], 1)
        w, h = self.size
        x0, y1 = -1.0 + 2.0 * 8 / vw, 1.0 - 2.0 * 8 / vh
        x1, y0 = x0 + 2.0 * w / vw, y1 - 2.0 * h / vh
        quad = np.array([[x0, y0, 0, 0], [x1, y0, 1, 0], [x0, y1, 0, 1], [x1, y1, 1, 1]], "f4")
        self.vbo.write(quad.tobytes())
        ctx = self.ctx
        ctx.disable(ctx.DEPTH_TEST)
        ctx.enable(ctx.BLEND)
        ctx.blend_func = ctx.SRC_ALPHA, ctx.ONE_MINUS_SRC_ALPHA
        self.texture.use(0)
        self.program["u_tex"].value = 0
        self.vao.render(mode=ctx.TRIANGLE_STRIP)
        ctx.disable(ctx.BLEND)

    def release(self) -> None:
        for obj in (self.vao, self.vbo, self.program, self.texture):
            if obj is not None:
                obj.release()


def _glfw():
    try:
        import glfw
    except ImportError:
        raise LipmotionError(
            "the live window needs the glfw package; run: pip install 'lipmotion[live]', or "
            "run without the window", parameter="window") from None
    return glfw


#: Tries and the pause between them when glfw cannot reach the X server: an X server that
#: answers most connections (measured here: Xvfb refused about one glfw.init in ten after a
#: glfw.terminate in the same process) should not end a live session.
GLFW_INIT_TRIES, GLFW_INIT_PAUSE_S = 3, 0.3


def _init_glfw(glfw) -> bool:
    for attempt in range(GLFW_INIT_TRIES):
        if glfw.init():
            return True
        if attempt + 1 < GLFW_INIT_TRIES:
            time.sleep(GLFW_INIT_PAUSE_S)
    return False


class LiveWindow:
    """A window showing the face.

    Parameters
    ----------
    face : lipmotion.face.rig.Face
    size : (int, int)
        Window size in screen pixels.
    title : str
    visible : bool
        False makes a hidden window (its framebuffer still renders; for tests).
    render_options : lipmotion.render.RenderOptions, optional
        How the face is drawn (the view, the lighting, ...); its ``samples`` is the
        window's multisampling (none where the display has none). Default ``RenderOptions()``.
    life : bool
        Blinks and head motion (:class:`lipmotion.face.life.LiveLife`).
    seed : int
        Seeds them.
    """

    def __init__(self, face, size: tuple[int, int] = (640, 480), title: str = "lipmotion",
                 visible: bool = True, render_options: RenderOptions | None = None,
                 life: bool = True, seed: int = 0):
        options = RenderOptions() if render_options is None else render_options

        glfw = _glfw()
        if not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")) and os.name == "posix":
            raise LipmotionError("no display to open a window on (DISPLAY is not set); run "
                                 "without the window, or start Xvfb and set DISPLAY",
                                 parameter="window")
        if not _init_glfw(glfw):
            raise LipmotionError("could not open a window (glfw found no usable display); "
                                 "run without the window, or check DISPLAY", parameter="window")
        self.face = face
        self.window = None
        for msaa in (int(options.samples), 0) if options.samples else (0,):
            glfw.default_window_hints()
            glfw.window_hint(glfw.CONTEXT_VERSION_MAJOR, 3)
            glfw.window_hint(glfw.CONTEXT_VERSION_MINOR, 3)
            glfw.window_hint(glfw.OPENGL_PROFILE, glfw.OPENGL_CORE_PROFILE)
            glfw.window_hint(glfw.OPENGL_FORWARD_COMPAT, True)
            glfw.window_hint(glfw.VISIBLE, bool(visible))
            glfw.window_hint(glfw.SAMPLES, msaa)
            self.window = glfw.create_window(int(size[0]), int(size[1]), title, None, None)
            if self.window:
                break
        if not self.window:
            glfw.terminate()
            raise LipmotionError("could not create an OpenGL 3.3 window; update the graphics "
                                 "driver (Mesa) or run without the window", parameter="window")
        release_offscreen_context()  # an offscreen renderer's EGL context would refuse it
        glfw.make_context_current(self.window)
        glfw.swap_interval(0)  # the display loop paces itself
        self.renderer = Renderer(face.mesh, face.landmarks, tuple(size), options, window=self.window)
        self.ctx = self.renderer.ctx
        self.overlay = _Overlay(self.ctx)
        self._verts = np.empty((1, face.mesh.n_vertices, 3), np.float32)
        self._life = self._applier = None
        if life:

            self._life, self._applier = LiveLife(seed), LifeApplier(face)
        self._times: deque[float] = deque(maxlen=120)
        self.frames_drawn = 0
        self.captured: np.ndarray | None = None
        self._closed = False

    @property
    def fps(self) -> float:
        """Frames drawn per second over the last ~2 s."""
        if len(self._times) < 2:
            return 0.0
        span = self._times[-1] - self._times[0]
        return (len(self._times) - 1) / span if span > 0 else 0.0

    @property
    def should_close(self) -> bool:
        glfw = _glfw()
        return self._closed or bool(glfw.window_should_close(self.window))

    def draw(self, controls: ControlVector, text: str = "", capture: bool = False) -> bool:
        """Deform, draw, overlay, swap. Returns False once the user closed the window.

        ``capture`` keeps the drawn image (read before the swap) in :attr:`captured`.
        """
        glfw = _glfw()
        if self._closed:
            return False
        glfw.poll_events()
        if glfw.window_should_close(self.window):
            return False
        release_offscreen_context()  # an offscreen renderer's EGL context would refuse it
        glfw.make_context_current(self.window)
        self.face.rig.deform_arrays(np.asarray(controls.contractions)[None],
                                    np.array([controls.jaw_angle]), out=self._verts)
        if self._life is not None:  # blinks on the vertices, the head's turn in the renderer
            state = self._life.step(time.perf_counter(), controls.jaw_angle, controls.contractions)
            self._applier.apply(self._verts, state, rotate=False)
            self.renderer.set_model(self._applier.model_matrices(state)[0])
        self.renderer.present(self._verts[0], swap=False)
        fw, fh = glfw.get_framebuffer_size(self.window)
        self.overlay.draw(text, (fw, fh))
        if capture:
            self.captured = self.read_pixels()
        glfw.swap_buffers(self.window)
        self._times.append(time.perf_counter())
        self.frames_drawn += 1
        return True

    def read_pixels(self) -> np.ndarray:
        """The window's back buffer (what was just drawn) as uint8 [H, W, 3], top row first."""
        glfw = _glfw()
        fw, fh = glfw.get_framebuffer_size(self.window)
        data = self.ctx.screen.read(viewport=(0, 0, fw, fh), components=3, alignment=1)
        return np.frombuffer(data, np.uint8).reshape(fh, fw, 3)[::-1].copy()

    def close(self) -> None:
        if self._closed:
            return
        self._closed = True
        glfw = _glfw()
        try:
            self.overlay.release()
            self.renderer.close()
        finally:
            glfw.destroy_window(self.window)
            glfw.terminate()

    def __enter__(self) -> LiveWindow:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def run_window(window: LiveWindow, frame_now: Callable[[], ControlVector],
               status: Callable[[], str], should_stop: Callable[[], bool],
               max_fps: float = 60.0) -> int:
    """The display loop: draw the frame of "now" until stopped or the window closes.

    Parameters
    ----------
    window : LiveWindow
    frame_now : callable
        Returns the control vector to show at this instant.
    status : callable
        Returns the overlay's second line on (latency, xruns, ...).
    should_stop : callable
        True ends the loop.
    max_fps : float
        Frame-rate cap.

    Returns
    -------
    int
        Frames drawn.
    """
    period = 1.0 / max_fps if max_fps > 0 else 0.0
    next_t = time.perf_counter()
    drawn = 0
    text_every = 0.25
    text, text_t = "", 0.0
    while not should_stop():
        now = time.perf_counter()
        if now - text_t >= text_every:
            text = f"{window.fps:5.1f} fps\n{status()}"
            text_t = now
        if not window.draw(frame_now(), text):
            break
        drawn += 1
        next_t += period
        delay = next_t - time.perf_counter()
        if delay > 0:
            time.sleep(delay)
        else:
            next_t = time.perf_counter()
    return drawn


__all__ = ["LiveWindow", "run_window"]
