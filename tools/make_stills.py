"""Regenerate the stills in docs/stills/: the default face on the bundled sample.

rest, an open vowel, a rounded vowel, a p/b/m closure, a blink and a
three-quarter view (640x480, as `lipmotion animate` frames them), plus close-ups
of the mouth for the same moments (``*_mouth.png``).

    python tools/make_stills.py
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
from PIL import Image

from lipmotion.audio import sample_path
from lipmotion.face.life import LifeApplier, LifeTrack
from lipmotion.face.rig import load_face
from lipmotion.pipeline import speech_to_track, still_render_options
from lipmotion.render.gl import Renderer

OUT = Path(__file__).resolve().parents[1] / "docs" / "stills"


def moments(face, track) -> dict[str, int]:
    """Frame indices of rest, the widest open vowel, the roundest vowel and a lip closure."""
    mouth = face.rig.mouth_track(track)
    gap = mouth.lip_gap_norm
    oo = track.muscle("orbicularis_oris")
    speaking = gap > 0.02
    picks = {
        "rest": int(np.argmin(np.abs(track.times - 0.2))),
        "open_vowel": int(np.argmax(track.jaw_angle)),
        "rounded_vowel": int(np.argmax(np.where(speaking, oo, -1))),
    }
    rest_gap = mouth.rest_lip_gap / mouth.face_size
    closed = np.flatnonzero((gap < rest_gap + 0.012) & (track.times > 1.0)
                            & (track.times < track.duration - 1.0))
    inside = [k for k in closed if gap[max(0, k - 15):k].max() > 0.08 and gap[k:k + 15].max() > 0.08]
    picks["closure"] = int(inside[len(inside) // 2]) if inside else picks["rest"]
    return picks


def main() -> int:
    OUT.mkdir(parents=True, exist_ok=True)
    face = load_face()
    track = speech_to_track(sample_path(), fps=100)
    picks = moments(face, track)
    applier = LifeApplier(face)
    shut = LifeTrack(np.zeros(1), np.ones(1), np.ones(1) * 0.98, np.zeros(1), np.zeros(1), np.zeros(1))
    poses = {name: face.rig.deform_frame(track.frame(k)) for name, k in picks.items()}
    blink = poses["rest"].astype(np.float32)[None].copy()
    applier.apply(blink, shut)
    poses["blink"] = blink[0]
    for view, zoom, suffix in (("front", 1.0, ""), ("front", 2.6, "_mouth")):
        with Renderer(face.mesh, face.landmarks, (640, 480),
                      still_render_options(view=view, zoom=zoom)) as renderer:
            if suffix:  # the close-up looks at the mouth
                from dataclasses import replace

                cam = renderer.camera
                mouth = 0.5 * (face.landmarks.points["upper_lip_inner"]
                               + face.landmarks.points["lower_lip_inner"])
                shift = mouth - cam.target
                renderer.camera = replace(cam, eye=cam.eye + shift, target=cam.target + shift)
            for name, v in poses.items():
                Image.fromarray(renderer.render(v)).save(OUT / f"{name}{suffix}.png")
    with Renderer(face.mesh, face.landmarks, (640, 480),
                  still_render_options(view="three-quarter")) as renderer:
        Image.fromarray(renderer.render(poses["open_vowel"])).save(OUT / "three_quarter.png")
    with Renderer(face.mesh, face.landmarks, (640, 480), still_render_options(view="profile")) as renderer:
        Image.fromarray(renderer.render(poses["rounded_vowel"])).save(OUT / "profile.png")
    print(f"{OUT}: " + ", ".join(f"{k} @ {track.times[v]:.2f} s" for k, v in picks.items()))
    return 0


if __name__ == "__main__":
    sys.exit(main())
