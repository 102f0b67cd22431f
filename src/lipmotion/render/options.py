"""How the renderer draws: one frozen :class:`RenderOptions`, checked when it is made.

Built once where the choices are made (the command line's flags, a library
caller) and handed down to :class:`~lipmotion.render.gl.Renderer` as it is;
what the renderer makes of ``"auto"`` (the shading, the anti-aliasing, the
back faces to cull) it decides from the mesh and the OpenGL context, and says
in its own attributes.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from ..errors import LipmotionError
from .camera import Camera, check_zoom, view_yaw
from .materials import Lighting

#: Default background, sRGB in [0, 1] (a dark blue-grey).
DEFAULT_BACKGROUND: tuple[float, float, float] = (0.15, 0.16, 0.19)

#: Anti-aliasing modes of :class:`RenderOptions`.
ANTIALIAS_MODES = ("auto", "msaa", "fxaa", "none")

#: Shading modes of :class:`RenderOptions`.
SHADING_MODES = ("auto", "vertex", "pixel")


@dataclass(frozen=True)
class RenderOptions:
    """The renderer's drawing options.

    Attributes
    ----------
    samples : int
        Multisampling samples for ``antialias="msaa"`` (clamped to what the
        context offers); 0 or 1 with ``antialias="auto"`` turns anti-aliasing
        off. A live window asks its display for this many.
    background : (float, float, float)
        Clear colour, sRGB in [0, 1].
    view : "front", "three-quarter", "profile" or float
        Camera yaw (see :func:`~lipmotion.render.camera.frame_face`).
    zoom : float
        Camera zoom (> 1 closer).
    camera : Camera, optional
        Overrides the automatic framing (``view`` and ``zoom`` are then unused).
    lighting : Lighting
        The light rig (:class:`~lipmotion.render.materials.Lighting`).
    shading : "auto", "vertex" or "pixel"
        Where the lighting is evaluated. Per vertex is several times cheaper on
        a software rasteriser and looks the same on a dense mesh; "auto" picks
        per pixel when the median triangle covers more than
        :data:`~lipmotion.render.gl.PIXEL_SHADING_MIN_AREA_PX` pixels.
    antialias : "auto", "msaa", "fxaa" or "none"
        Offscreen anti-aliasing. "msaa" draws into a multisampled framebuffer
        and resolves it; "fxaa" post-filters the edges. "auto" is MSAA on a GPU
        and FXAA on a software rasteriser (llvmpipe), where MSAA costs about
        three times as much as drawing and FXAA looks nearly the same.
    cull_back_faces : bool or None
        Skip back faces (about 40 % less rasterising on a closed head). None
        decides by looking, part by part (the mesh's ``part_labels``; a mesh
        without parts is one part): a part's back faces are culled when they
        cover at most :data:`~lipmotion.render.gl.CULL_TOLERANCE` of the image
        at rest and in every pose the renderer is given to probe; parts whose
        back faces show (the ICT head's eyelash cards, eye holes or a mouth
        that shows the inside of an open mesh) keep drawing them, darkened as
        a cavity, in a second draw call.
    occlusion : bool
        Bake ambient occlusion of the rest mesh once
        (:func:`~lipmotion.render.materials.bake_occlusion`, 0.3-0.7 s; shipped for the
        built-in head) so creases, nostrils and the mouth cavity darken.
    incremental : bool
        Offscreen, redraw only the region where the face differs from its rest
        pose (and did in the last frame); the image is the same as a full
        redraw. False redraws every pixel of every frame.
    mouth_socket : bool
        A mesh with a hole for the mouth and no part named "mouth_socket" gets
        a dark cavity behind its lips
        (:class:`~lipmotion.render.mouth_socket.MouthSocket`), so an open mouth
        does not show the background. False draws the mesh alone.

    Raises
    ------
    LipmotionError
        For an unknown shading, anti-aliasing or view, or a zoom that is not positive.
    """

    samples: int = 4
    background: tuple[float, float, float] = DEFAULT_BACKGROUND
    view: str | float = "front"
    zoom: float = 1.0
    camera: Camera | None = None
    lighting: Lighting = field(default_factory=Lighting)
    shading: str = "auto"
    antialias: str = "auto"
    cull_back_faces: bool | None = None
    occlusion: bool = True
    incremental: bool = True
    mouth_socket: bool = True

    def __post_init__(self) -> None:
        if self.shading not in SHADING_MODES:
            raise LipmotionError(f"unknown shading {self.shading!r}; use one of {', '.join(SHADING_MODES)}")
        if self.antialias not in ANTIALIAS_MODES:
            raise LipmotionError(
                f"unknown anti-aliasing {self.antialias!r}; use one of {', '.join(ANTIALIAS_MODES)}"
            )
        view_yaw(self.view)
        check_zoom(self.zoom)
