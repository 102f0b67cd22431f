"""Rendering: the OpenGL face renderer and the MP4 writer.

- :class:`~lipmotion.render.gl.Renderer` draws a mesh (moving vertices, fixed
  faces) offscreen through EGL or into a window, as a
  :class:`~lipmotion.render.options.RenderOptions` says (view, lighting,
  shading, anti-aliasing, ...).
- :func:`~lipmotion.render.video.write_video` encodes frames to H.264/AAC MP4;
  :func:`~lipmotion.render.video.render_track` drives a face with a control
  track and writes the video.
"""

from ..face.normals import VertexNormals
from .camera import Camera, frame_face
from .gl import Renderer, create_offscreen_context
from .materials import Lighting
from .options import RenderOptions
from .video import render_track, write_video

__all__ = [
    "Camera",
    "Lighting",
    "RenderOptions",
    "Renderer",
    "VertexNormals",
    "create_offscreen_context",
    "frame_face",
    "render_track",
    "write_video",
]
