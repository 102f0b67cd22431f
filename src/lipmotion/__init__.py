"""lipmotion: speech-driven lip animation on a physically based face model.

Implements Lin et al., "Realization of Speech-driven Facial Lip Animation" (2007):
speech -> 11,025 Hz Hamming frames -> short-time energy + LPC cepstrum -> control
vector V = (11 muscle contractions, jaw angle) -> Waters muscles + jaw on any face
mesh -> OpenGL rendering.
"""

__version__ = "0.1.0"
