"""The face: meshes, landmarks, the muscle and jaw model, the rig, the built-in head.

The usual entry point is :func:`load_face` (a mesh, its landmarks and its rig,
or the built-in head); :class:`Rig` deforms it from a control track and reads
the mouth measures. The built-in head lives in :mod:`lipmotion.face.head`.
"""

from .jaw import Jaw, LipSplit, lip_travel, tangent_travel
from .landmarks import (
    LANDMARK_NAMES,
    Landmarks,
    face_frame,
    find_landmarks,
    load_landmarks,
    save_landmarks,
)
from .measures import MouthTrack, mouth_measures
from .mesh import Mesh, face_grid, load_mesh, save_mesh
from .muscles import LinearMuscle, Sphincter
from .normals import VertexNormals, vertex_normals
from .rig import Face, Rig, load_face

__all__ = [
    "LANDMARK_NAMES",
    "Face",
    "Jaw",
    "Landmarks",
    "LinearMuscle",
    "LipSplit",
    "Mesh",
    "MouthTrack",
    "Rig",
    "Sphincter",
    "VertexNormals",
    "face_frame",
    "face_grid",
    "find_landmarks",
    "lip_travel",
    "load_face",
    "load_landmarks",
    "load_mesh",
    "mouth_measures",
    "save_landmarks",
    "save_mesh",
    "tangent_travel",
    "vertex_normals",
]
