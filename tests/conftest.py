"""Shared fixtures: paths to the shared test data, the bundled sample, tmp audio writers."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[1]
SHARED = REPO.parent / "shared"
SPEECH = SHARED / "speech"
MESHES = SHARED / "meshes"


def shared_speech_files() -> list[Path]:
    """Every real-speech WAV in ../shared/speech (empty if the folder is absent)."""
    return sorted(SPEECH.glob("*/*.wav")) if SPEECH.is_dir() else []


@pytest.fixture(scope="session")
def speech_files() -> list[Path]:
    files = shared_speech_files()
    if not files:
        pytest.skip("../shared/speech is not present")
    return files


@pytest.fixture(scope="module")
def face():
    """The built-in head with its rig (mesh, landmarks, rig); a module may override it."""
    from lipmotion.face.rig import load_face

    return load_face()


def write_speech_clip(path: Path, pad_before_s: float, start_s: float, end_s: float,
                      pad_after_s: float) -> Path:
    """Write [start_s, end_s) of the bundled sample between two silences, as a WAV at its rate."""
    import soundfile as sf

    from lipmotion.audio import sample_path

    x, rate = sf.read(sample_path(), dtype="float32")
    x = np.concatenate([np.zeros(int(pad_before_s * rate)), x[int(start_s * rate):int(end_s * rate)],
                        np.zeros(int(pad_after_s * rate))]).astype(np.float32)
    sf.write(path, x, rate)
    return path


def write_closed_mouth_model(folder: Path, mode: str) -> Path:
    """Write into ``folder`` (made if missing) the shipped network of ``mode`` with its openness
    output pinned near 0, under the file name a train_mapping --out-dir folder gives that mode."""
    import json

    from lipmotion.mapping import default_model
    from lipmotion.mapping.model import MODEL_FILES

    d = default_model(mode).to_dict()
    d["w2"] = [[0.0, *row[1:]] for row in d["w2"]]
    d["b2"] = [-6.0, *d["b2"][1:]]
    d["meta"] = {"note": "openness pinned"}
    folder.mkdir(parents=True, exist_ok=True)
    (folder / MODEL_FILES[mode]).write_text(json.dumps(d))
    return folder


@pytest.fixture
def tone():
    """A 1-s 220 Hz tone with harmonics at 11,025 Hz (a vowel-like test signal)."""
    rate = 11025
    t = np.arange(rate) / rate
    x = sum(0.3 / k * np.sin(2 * np.pi * 220 * k * t) for k in range(1, 8))
    return x.astype(np.float32), rate
