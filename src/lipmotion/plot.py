"""One picture of the whole pipeline: waveform, energy, LPCC, muscles and jaw over time.

Every panel shares one time axis (seconds), so a reader can follow a sound to
the lip motion it produced.
"""

from __future__ import annotations

import os

import numpy as np

from .audio import Audio
from .controls import MUSCLE_NAMES, ControlTrack
from .features import Features
from .io import atomic_output


def _short(name: str) -> str:
    words = name.split("_")
    side = {"left": " L", "right": " R"}.get(words[-1], "")
    core = words[:-1] if side else words
    return " ".join(core).replace("labii ", "l. ").replace("anguli ", "a. ") + side


def plot_pipeline(
    audio: Audio,
    features: Features,
    track: ControlTrack,
    path: str | os.PathLike,
    title: str | None = None,
    dpi: int = 110,
) -> None:
    """Write a PNG (or PDF/SVG by suffix) of the pipeline, atomically.

    Parameters
    ----------
    audio : Audio
        The analysed speech (for the waveform).
    features : Features
        Its analysis (energy in dB and the LPC cepstrum).
    track : ControlTrack
        The muscle contractions and jaw angle mapped from it.
    path : path-like
        Output image; the format follows the suffix (.png, .pdf, .svg).
    title : str, optional
        Figure title (default: the audio's file name).
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(
        5, 1, figsize=(12, 10), sharex=True,
        gridspec_kw={"height_ratios": [1.0, 0.8, 1.2, 1.8, 0.9]},
    )
    t_audio = np.arange(audio.samples.size) / audio.rate
    ax = axes[0]
    ax.plot(t_audio, audio.samples, lw=0.4, color="0.25")
    ax.set_ylabel("waveform")
    peak = 1.05 * max(1e-3, float(np.max(np.abs(audio.samples))))
    ax.set_ylim(-peak, peak)

    ax = axes[1]
    ax.plot(features.times, features.energy_db, lw=0.9, color="tab:orange")
    ax.set_ylabel("energy (dB)")
    lo = np.percentile(features.energy_db, 2) if features.n_frames else -120
    ax.set_ylim(max(lo - 3, -120), features.energy_db.max() + 3 if features.n_frames else 0)

    ax = axes[2]
    q = features.lpcc.shape[1]
    hop = 1.0 / features.frame_rate
    extent = (features.times[0] - hop / 2, features.times[-1] + hop / 2, q + 0.5, 0.5)
    lim = np.percentile(np.abs(features.lpcc), 99) or 1.0
    im = ax.imshow(features.lpcc.T, aspect="auto", extent=extent, cmap="RdBu_r",
                   vmin=-lim, vmax=lim, interpolation="nearest")
    ax.set_ylabel("LPCC index")
    ax.set_yticks(sorted({1, *range(4, q + 1, 4), q}))
    fig.colorbar(im, ax=ax, pad=0.01, fraction=0.02)

    ax = axes[3]
    cmap = plt.get_cmap("tab20")
    for j, name in enumerate(MUSCLE_NAMES):
        style = "--" if name.endswith("_right") else "-"
        ax.plot(track.times, track.contractions[:, j], style, lw=1.0,
                color=cmap((j + 1) // 2 * 2 / 20), label=_short(name))
    ax.set_ylabel("contraction")
    ax.set_ylim(-0.05, max(1.0, float(track.contractions.max()) + 0.05))
    ax.legend(ncol=4, fontsize=7, loc="upper right", framealpha=0.8)

    ax = axes[4]
    ax.plot(track.times, track.jaw_angle, lw=1.2, color="tab:red")
    ax.set_ylabel("jaw angle (deg)")
    ax.set_xlabel("time (s)")
    ax.set_xlim(0, max(audio.duration, track.duration))

    for ax in axes:
        ax.grid(alpha=0.25)
    fig.suptitle(title or os.path.basename(audio.path or "speech"))
    fig.tight_layout()
    suffix = os.path.splitext(str(path))[1].lower().lstrip(".") or "png"
    with atomic_output(path) as tmp:
        fig.savefig(tmp, dpi=dpi, format=suffix)
    plt.close(fig)
