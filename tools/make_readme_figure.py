"""Regenerate docs/lipmotion.png, the README's picture: the default face driven by the
bundled sample at four moments (rest, an open vowel, a rounded vowel, a lip closure),
above the jaw angle and orbicularis oris curves.

    python tools/make_readme_figure.py
"""

from __future__ import annotations

import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from lipmotion.audio import sample_path  # noqa: E402
from lipmotion.face.rig import load_face  # noqa: E402
from lipmotion.pipeline import (
    speech_to_track,  # noqa: E402
    still_render_options,  # noqa: E402
)
from lipmotion.render.gl import Renderer  # noqa: E402

OUT = Path(__file__).resolve().parents[1] / "docs" / "lipmotion.png"


def main() -> int:
    face = load_face()
    track = speech_to_track(sample_path(), fps=100)
    mouth = face.rig.mouth_track(track)
    gap = mouth.lip_gap_norm
    oo = track.muscle("orbicularis_oris")
    speaking = gap > 0.02
    picks = {
        "rest (silence)": int(np.argmin(np.abs(track.times - 0.2))),
        "open vowel": int(np.argmax(track.jaw_angle)),
        "rounded vowel": int(np.argmax(np.where(speaking, oo, -1))),
    }
    # a lip closure: lips shut between two open frames, inside the speech
    rest_gap = mouth.rest_lip_gap / mouth.face_size
    closed = np.flatnonzero((gap < rest_gap + 0.012) & (track.times > 1.0)
                            & (track.times < track.duration - 1.0))
    inside = [k for k in closed if gap[max(0, k - 15):k].max() > 0.08 and gap[k:k + 15].max() > 0.08]
    if inside:
        picks["lips closed (p, b, m)"] = int(inside[len(inside) // 2])
    frames = {}
    with Renderer(face.mesh, face.landmarks, (400, 400), still_render_options(zoom=1.7)) as renderer:
        # look at the lower face: the whole-head framing moved down to the nose tip
        from dataclasses import replace

        cam = renderer.camera
        shift = 0.5 * (face.landmarks.points["nose_tip"] + face.landmarks.points["chin"]) - cam.target
        shift = shift - (shift @ face.landmarks.forward) * face.landmarks.forward
        renderer.camera = replace(cam, eye=cam.eye + shift, target=cam.target + shift)
        for label, k in picks.items():
            frames[label] = renderer.render(face.rig.deform_frame(track.frame(k)))

    fig = plt.figure(figsize=(12, 5.2), dpi=100)
    grid = fig.add_gridspec(2, len(frames), height_ratios=[3, 1.3])
    for i, (label, image) in enumerate(frames.items()):
        ax = fig.add_subplot(grid[0, i])
        ax.imshow(image)
        ax.set_title(f"{label}\nt = {track.times[picks[label]]:.2f} s", fontsize=10)
        ax.axis("off")
    ax = fig.add_subplot(grid[1, :])
    ax.plot(track.times, track.jaw_angle, color="tab:red", label="jaw angle (deg)")
    ax2 = ax.twinx()
    ax2.plot(track.times, oo, color="tab:blue", label="orbicularis oris")
    ax2.plot(track.times, gap, color="0.4", lw=0.8, label="lip gap / mouth width")
    for k in picks.values():
        ax.axvline(track.times[k], color="0.6", lw=0.8, ls=":")
    ax.set_xlabel("time (s): the bundled sample, 'Hello, I am lipmotion. Watch my lips: papa, mama. ...'")
    ax.set_ylabel("jaw (deg)")
    ax2.set_ylabel("contraction, gap")
    ax.set_xlim(0, track.duration)
    lines = ax.get_lines()[:1] + ax2.get_lines()
    ax.legend(lines, [ln.get_label() for ln in lines], loc="upper right", fontsize=8, ncol=3)
    fig.tight_layout()
    fig.savefig(OUT)
    print(f"{OUT}: {', '.join(f'{k} @ {track.times[v]:.2f} s' for k, v in picks.items())}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
