"""The camera: a perspective :class:`Camera` and :func:`frame_face`, which frames the head.

Coordinates: mesh units, +Y up and +Z forward unless the landmarks say
otherwise (:class:`~lipmotion.face.landmarks.Landmarks` carries the face's up,
forward and subject-left directions); a view is a yaw about the face's up axis.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np

from ..errors import LipmotionError
from ..face.landmarks import Landmarks

#: Camera yaw of the three-quarter view, degrees (toward the subject's left).
THREE_QUARTER_YAW_DEG: float = 32.0

#: Vertical field of view of the default camera, degrees (a portrait lens).
DEFAULT_FOV_Y_DEG: float = 22.0


def _normalize(v: np.ndarray) -> np.ndarray:
    n = float(np.linalg.norm(v))
    if n == 0.0:
        raise ValueError("zero vector")
    return v / n


@dataclass(frozen=True)
class Camera:
    """A perspective camera.

    Attributes
    ----------
    eye, target : ndarray (3,)
        Camera position and the point it looks at, mesh units.
    up : ndarray (3,)
        Approximate up direction of the image.
    fov_y_deg : float
        Vertical field of view, degrees.
    near, far : float
        Clip distances, mesh units.
    """

    eye: np.ndarray
    target: np.ndarray
    up: np.ndarray
    fov_y_deg: float
    near: float
    far: float

    def view_matrix(self) -> np.ndarray:
        """World to camera (right-handed, camera looks along -Z), float64 [4, 4], read-only.

        Computed once per camera: a moving head asks for it twice a frame."""
        return self._view

    @functools.cached_property
    def _view(self) -> np.ndarray:
        f = _normalize(np.asarray(self.target, float) - np.asarray(self.eye, float))
        r = _normalize(np.cross(f, self.up))
        u = np.cross(r, f)
        m = np.eye(4)
        m[0, :3], m[1, :3], m[2, :3] = r, u, -f
        m[:3, 3] = -m[:3, :3] @ np.asarray(self.eye, float)
        m.setflags(write=False)
        return m

    def projection_matrix(self, aspect: float, flip_y: bool = False) -> np.ndarray:
        """OpenGL perspective projection, float64 [4, 4]; ``flip_y`` mirrors rows.

        A flipped projection makes the framebuffer's first row (OpenGL's bottom
        row) the top of the image, so readback needs no flip.
        """
        t = 1.0 / math.tan(math.radians(self.fov_y_deg) / 2.0)
        n, f = self.near, self.far
        m = np.zeros((4, 4))
        m[0, 0] = t / aspect
        m[1, 1] = -t if flip_y else t
        m[2, 2] = (f + n) / (n - f)
        m[2, 3] = 2.0 * f * n / (n - f)
        m[3, 2] = -1.0
        return m


def _face_frame(landmarks: Landmarks | None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    if landmarks is None:
        return np.array([0.0, 1.0, 0.0]), np.array([0.0, 0.0, 1.0]), np.array([1.0, 0.0, 0.0])
    up = _normalize(np.asarray(landmarks.up, float))
    fwd = np.asarray(landmarks.forward, float)
    fwd = _normalize(fwd - up * np.dot(fwd, up))
    left = np.cross(up, fwd)  # right-handed: up x forward = subject's left
    return up, fwd, left


#: Named camera views: yaw about the face's up axis, degrees toward the subject's left.
VIEWS: dict[str, float] = {
    "front": 0.0, "three-quarter": THREE_QUARTER_YAW_DEG, "three_quarter": THREE_QUARTER_YAW_DEG,
    "3/4": THREE_QUARTER_YAW_DEG, "profile": 90.0,
}
#: The names the command line offers for ``--view``.
VIEW_CHOICES = ("front", "three-quarter", "profile", "three_quarter")

#: Share of the frame left free around the head (each side).
FRAME_MARGIN = 0.05


def view_yaw(view: str | float) -> float:
    """A view name (see :data:`VIEWS`) or an angle in degrees -> the camera yaw, degrees."""
    if isinstance(view, str):
        if view not in VIEWS:
            raise LipmotionError(
                f"unknown view {view!r}; use 'front', 'three-quarter', 'profile' or an angle in degrees"
            )
        return VIEWS[view]
    return float(view)


def check_zoom(zoom: float) -> float:
    """``zoom`` as a float; a zoom that is not positive is an error."""
    if not zoom > 0:
        raise LipmotionError(f"zoom must be positive, got {zoom}")
    return float(zoom)


def frame_face(
    vertices: np.ndarray,
    landmarks: Landmarks | None = None,
    aspect: float = 4.0 / 3.0,
    view: str | float = "front",
    zoom: float = 1.0,
    fov_y_deg: float = DEFAULT_FOV_Y_DEG,
) -> Camera:
    """A camera that frames the whole head from the chosen side.

    The head is every vertex above a floor just below the chin (0.45 d below it,
    d the chin to nose-tip height; the neck and shoulders below are cut): the
    camera looks along the view's direction at the middle of the head's extent
    and backs off until every head vertex falls inside the frame, with
    :data:`FRAME_MARGIN` free on each side (the perspective is taken into
    account, so near parts such as the nose never leave the frame). Without
    landmarks the mesh is assumed to face +Z with +Y up and all of it is framed.

    Parameters
    ----------
    vertices : ndarray (V, 3)
        Rest positions, mesh units.
    landmarks : Landmarks, optional
    aspect : float
        Width / height of the image.
    view : "front", "three-quarter", "profile" or float
        Camera yaw about the face's up axis; a number is degrees toward the
        subject's left.
    zoom : float
        > 1 moves in (the framed extent shrinks by this factor).
    fov_y_deg : float
        Vertical field of view, degrees.
    """
    v = np.asarray(vertices, dtype=np.float64)
    yaw = view_yaw(view)
    check_zoom(zoom)
    up, fwd, left = _face_frame(landmarks)
    a = math.radians(yaw)
    direction = math.cos(a) * fwd + math.sin(a) * left  # from the head toward the camera
    right = np.cross(-direction, up)
    head = v
    if landmarks is not None:
        p = landmarks.points
        d = float((p["nose_tip"] - p["chin"]) @ up)
        width = float(np.linalg.norm(p["mouth_corner_left"] - p["mouth_corner_right"]))
        if not (0.7 * width <= d <= 3.0 * width):
            d = 1.5 * width if width > 0 else 0.3 * float(np.ptp(v @ up))
        floor = float(p["chin"] @ up) - 0.45 * d
        above = v @ up >= floor
        if above.sum() >= 3:
            head = v[above]
    x, y, z = head @ right, head @ up, head @ direction
    if landmarks is not None and head is not v:
        y_lo = floor
    else:
        y_lo = float(y.min())
    cx, cy = 0.5 * (x.min() + x.max()), 0.5 * (y_lo + y.max())
    cz = 0.5 * (z.min() + z.max())
    tan_v = math.tan(math.radians(fov_y_deg) / 2.0) * (1.0 - 2.0 * FRAME_MARGIN) * zoom
    tan_h = tan_v * aspect
    # distance from the target plane (depth cz) at which every head vertex fits
    reach = np.maximum(np.abs(x - cx) / tan_h, np.abs(y - cy) / tan_v)
    dist = float(np.max(reach + (z - cz))) if head.size else 1.0
    dist = max(dist, 1e-6)
    target = cx * right + cy * up + cz * direction
    eye = target + direction * dist
    radius = float(np.max(np.linalg.norm(v - target, axis=1))) if v.size else 1.0
    near = max(dist - radius, dist * 0.02)
    far = dist + radius * 1.05 + 1e-6
    return Camera(eye, target, up, float(fov_y_deg), float(near), float(far))
