"""Train the mapping's frame model on your own aligned speech (``lipmotion train``).

    pip install "lipmotion[train]"          # praatio (TextGrids), pocketsphinx (transcripts)
    lipmotion train --corpus my_corpus -o my_model
    lipmotion animate speech.wav -o talk.mp4 --model my_model

Python::

    from lipmotion.train import train
    files = train(["my_corpus"], "my_model", mode="offline")   # {"offline": .../offline_model.json}

A corpus is a folder of recordings with their phone times (:mod:`lipmotion.train.corpus`:
``<utt>.wav`` with an MFA-style ``<utt>.TextGrid`` or a ``<utt>.phones`` file beside it, ARPAbet
labels or a phone map, or, for US English, only a ``<utt>.txt`` transcript, aligned by
pocketsphinx). Each recording is used as recorded, in recording-condition variants and at
higher speeds (:mod:`lipmotion.train.conditions`), and the networks are fitted as the shipped
ones are (:mod:`lipmotion.train.fit`); the result is a model folder that ``--model`` reads
(:func:`lipmotion.mapping.load_model`). The speaker-calibration reference is the shipped
model's (the held vowels of its 37 training voices), so speaker profiles work with it as with
the shipped mapping.

The shipped networks are trained on the project's own corpora as well (espeak-ng, Festival and
MBROLA voices, speechocean762): they need Debian voice packages and the developer tools of the
source tree, ``python tools/train_mapping.py``, which builds on this package.
"""

from __future__ import annotations

import os
import time
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

from ..errors import LipmotionError
from ..mapping.model import MODEL_FILES
from .corpus import CorpusError, Utterance, load_folder, read_phone_map, summary

if TYPE_CHECKING:
    from .fit import NetworkSettings, Progress

#: The variants and the fit (scipy.signal, scipy.optimize: seconds to import), loaded on first
#: use: the corpus builders import :mod:`lipmotion.train.corpus` in every fresh process they
#: synthesize in. ``from lipmotion.train import NetworkSettings`` works as usual.
_LAZY = {name: "conditions" for name in ("CONDITION_VARIANTS", "SPEED_FACTORS", "speed_perturb",
                                         "versions")} | {
         name: "fit" for name in ("DYNAMICS", "MLP", "Item", "NetworkSettings", "base_network",
                                  "check_model_dir", "fit_models", "fit_network", "grow_network",
                                  "training_items", "write_models")}

__all__ = [
    "CONDITION_VARIANTS", "DYNAMICS", "MLP", "MODES", "SPEED_FACTORS", "CorpusError", "Item",
    "NetworkSettings", "Utterance", "about", "base_network", "check_model_dir", "fit_models",
    "fit_network", "grow_network", "load_folder", "modes_of", "read_corpora", "read_phone_map",
    "speed_perturb", "train", "training_items", "versions", "write_models",
]


def __getattr__(name: str):
    if name in _LAZY:
        import importlib

        return getattr(importlib.import_module(f"{__name__}.{_LAZY[name]}"), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


#: The mapping modes ``mode`` may name: one network, or both.
MODES = ("both",) + tuple(MODEL_FILES)


def modes_of(mode: str) -> tuple[str, ...]:
    """The networks ``mode`` trains: ``"both"`` -> every one of :data:`MODEL_FILES`."""
    if mode not in MODES:
        raise LipmotionError(f"unknown mapping mode {mode!r}; use {', '.join(MODES)}")
    return tuple(MODEL_FILES) if mode == "both" else (mode,)


def read_corpora(folders: Sequence[str | os.PathLike], phone_map: dict[str, str] | None = None,
                 progress: Progress = None) -> list[Utterance]:
    """The utterances of every folder (:func:`lipmotion.train.corpus.load_folder`), in order;
    a line per folder to ``progress`` (recordings, seconds, files left out and why)."""
    utts: list[Utterance] = []
    for folder in folders:
        skipped: list = []
        found = load_folder(folder, phone_map, skipped)
        if progress:
            progress(summary(folder, found, skipped))
        utts += found
    return utts


def about(script: str, parts: Sequence[str] = (), folders: Sequence[str | os.PathLike] = (),
          languages: Sequence[str] = (), voices: Sequence[str] = (),
          sets: Sequence[str] = ()) -> dict:
    """What a model was trained on, the first entries of its ``meta``: the ``script``, the
    corpus ``parts`` then the corpus ``folders`` (named by their folder), languages, voices and
    sets."""
    from .conditions import CONDITION_VARIANTS

    names = [Path(folder).name for folder in folders]
    parts = list(parts) + [f"aligned corpus {name} (lipmotion.train)" for name in names]
    return {"script": script,
            "corpus": ", ".join(parts) + f" (+{CONDITION_VARIANTS} recording-condition variants "
                                         "each, + speed-perturbed versions)",
            "languages": list(languages), "voices": list(voices),
            "sets": list(sets) + [f"corpus:{name}" for name in names]}


def train(corpora: Sequence[str | os.PathLike], output: str | os.PathLike, *, mode: str = "both",
          phone_map: str | os.PathLike | dict[str, str] | None = None,
          settings: NetworkSettings | None = None, progress: Progress = None,
          grow: bool = False) -> dict[str, Path]:
    """Train the frame model on aligned speech and write it as a model folder.

    Parameters
    ----------
    corpora : sequence of path
        Folders of aligned recordings (:mod:`lipmotion.train.corpus`), trained on together.
    output : path
        The model folder to write (:data:`~lipmotion.mapping.model.MODEL_FILES`' file per
        mode; ``--model`` reads it). A new folder appears whole at the end; in an existing
        one the mode's files are replaced and the others kept.
    mode : {"both", "offline", "causal"}
        The networks to train (both: the same frames, two look-aheads).
    phone_map : path or dict, optional
        ``label<TAB>ARPAbet`` lines (:func:`~lipmotion.train.corpus.read_phone_map`) or the
        map itself, for labels other than ARPAbet (IPA, a language's own symbols).
    settings : NetworkSettings, optional
        The network and its fit, e.g. ``NetworkSettings(seed=3, max_iter=200)`` (default: the
        shipped networks').
    progress : callable, optional
        Gets one line at a time: each folder read, the recordings, each network's fit.
    grow : bool
        Grow the shipped networks by ``settings.grow_units`` units trained on the corpora
        (:func:`~lipmotion.train.fit.grow_network`) instead of training new ones on them alone:
        the shipped mapping stays where the corpora add nothing, so a small corpus will do.

    Returns
    -------
    dict
        Each mode's model file written.

    Raises
    ------
    LipmotionError
        One line, before any training when the input is the problem: no corpus, a missing
        folder, one without aligned recordings, an unreadable label file or recording, a bad
        phone map, praatio or pocketsphinx missing, an output that cannot be a folder.
    """
    from ..mapping.model import default_model
    from .conditions import versions
    from .fit import NetworkSettings, check_model_dir, fit_models, training_items, write_models

    started = time.time()
    settings = settings or NetworkSettings()
    modes = modes_of(mode)
    check_model_dir(output)
    if not corpora:
        raise LipmotionError("give at least one corpus folder of aligned recordings")
    if phone_map is not None and not isinstance(phone_map, dict):
        phone_map = read_phone_map(phone_map)
    utts = read_corpora(corpora, phone_map, progress)
    items = training_items(versions([(u, "arpabet") for u in utts], settings.seed))
    # the shipped model's calibration reference: profiles scale a speaker onto the same vowels
    shipped = default_model("offline")
    reference = f"the shipped model's: {shipped.meta.get('calibration_reference', 'held vowels')}"
    bases = {m: default_model(m) for m in modes} if grow else None
    models = fit_models(items, modes, shipped.vowel_prototypes, about("lipmotion train",
                        folders=corpora), reference, settings, progress, started, bases)
    return write_models(models, output)
