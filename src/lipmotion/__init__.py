"""lipmotion: speech-driven lip animation on a physically based face model.

Implements Lin et al., "Realization of Speech-driven Facial Lip Animation" (2007):
speech -> 11,025 Hz Hamming frames -> short-time energy + LPC cepstrum -> control
vector V = (11 muscle contractions, jaw angle) -> Waters muscles + jaw on any face
mesh -> OpenGL rendering.
"""

__version__ = "0.1.0"

#: The main jobs, importable from the top level without loading everything at start-up:
#: ``lipmotion.animate(...)``, ``lipmotion.pose(...)``, ``lipmotion.lipsync(...)``,
#: ``lipmotion.speech_to_track(...)``, ``lipmotion.batch(...)``.
_LAZY = {
    "batch": "lipmotion.jobs",
    "animate": "lipmotion.pipeline",
    "pose": "lipmotion.pipeline",
    "lipsync": "lipmotion.pipeline",
    "speech_to_track": "lipmotion.pipeline",
}


def __getattr__(name: str):
    if name in _LAZY:
        import importlib

        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'lipmotion' has no attribute {name!r}")
