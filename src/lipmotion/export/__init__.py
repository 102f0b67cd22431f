"""Exporters: every output file of lipmotion behind one interface.

    from lipmotion.export import LipSyncResult, export
    export(LipSyncResult(track, mouth, "speech.wav"), "speech.tsv")          # by suffix
    export(result, "cues.json", format="rhubarb-json", extended_shapes="GX")
    export(result, "face.csv", format="arkit-csv", fps=30)

Formats (:data:`EXPORTERS`, by name):

* ``rhubarb-tsv``, ``rhubarb-json``, ``rhubarb-xml``, ``moho-dat``: Rhubarb Lip
  Sync's mouth cues and files (:mod:`lipmotion.export.rhubarb`); option
  ``extended_shapes`` (default "GHX"); ``moho-dat`` also ``frame_rate``
  (default 24) and ``preston_blair``.
* ``visemes-json``: the 15 MPEG-4 / Oculus visemes per frame
  (:mod:`lipmotion.export.visemes`); option ``fps``.
* ``arkit-csv`` (Live Link Face's CSV), ``arkit-json``: ARKit's 52 blendshapes
  (:mod:`lipmotion.export.arkit`); option ``fps``.
* ``track-csv``, ``track-json``: the control track itself
  (:mod:`lipmotion.export.track`); option ``fps``.
* ``gltf`` (``.glb``): the face with a morph target per muscle and the animation
  (:mod:`lipmotion.export.gltf`; the result must hold its face); option ``fps``.

A format is chosen by name or by the output's suffix (:func:`format_for_path`):
the longest matching suffix wins (``.visemes.json`` before ``.json``), then the
exporter's ``priority`` (a plain ``.csv`` or ``.json`` is the control track); a
suffix that still fits several formats is an error that names them.

Adding a format: subclass :class:`~lipmotion.export.base.Exporter` (a frozen
dataclass whose fields are its options) and :func:`register` an instance.
"""

from __future__ import annotations

import os
from pathlib import Path

from ..errors import LipmotionError, UsageError
from ..io import refuse_folder
from ..result import LipSyncResult
from .arkit import (
    ARKIT_NAMES,
    LIVE_LINK_FACE_HEADER,
    ArkitCsvExporter,
    ArkitJsonExporter,
    arkit_weights,
)
from .base import Exporter, LipState
from .gltf import GltfExporter
from .rhubarb import (
    RHUBARB_EXPORTERS,
    MohoDatExporter,
    MouthCue,
    RhubarbJsonExporter,
    RhubarbTsvExporter,
    RhubarbXmlExporter,
    mouth_cues,
)
from .track import EXPORTERS as TRACK_EXPORTERS
from .visemes import VISEME_NAMES, VisemesJsonExporter, viseme_weights

__all__ = [
    "ARKIT_NAMES",
    "EXPORTERS",
    "LIVE_LINK_FACE_HEADER",
    "VISEME_NAMES",
    "ArkitCsvExporter",
    "ArkitJsonExporter",
    "Exporter",
    "GltfExporter",
    "LipState",
    "LipSyncResult",
    "MohoDatExporter",
    "MouthCue",
    "RhubarbJsonExporter",
    "RhubarbTsvExporter",
    "RhubarbXmlExporter",
    "VisemesJsonExporter",
    "arkit_weights",
    "export",
    "format_for_path",
    "format_names",
    "get_writer",
    "mouth_cues",
    "register",
    "viseme_weights",
]

#: Every known format, by name, in the order ``--help`` lists them.
EXPORTERS: dict[str, Exporter] = {}


def register(exporter: Exporter, replace: bool = False) -> Exporter:
    """Add an exporter to :data:`EXPORTERS` under its ``name``.

    Raises :class:`ValueError` when the name is taken (unless ``replace``).
    """
    name = exporter.name
    if name in EXPORTERS and not replace and EXPORTERS[name] is not exporter:
        raise ValueError(f"an exporter named {name!r} is already registered")
    EXPORTERS[name] = exporter
    return exporter


for _exporter in (*RHUBARB_EXPORTERS, VisemesJsonExporter(), ArkitCsvExporter(), ArkitJsonExporter(),
                  *TRACK_EXPORTERS, GltfExporter()):
    register(_exporter)


def format_names() -> tuple[str, ...]:
    """Names of all known formats (for ``-f/--format`` choices)."""
    return tuple(EXPORTERS)


def _known() -> str:
    return ", ".join(format_names())


def get_writer(name: str, **options) -> Exporter:
    """The exporter called ``name``, with ``options`` applied (None values ignored).

    Raises :class:`LipmotionError` for an unknown name (listing the known ones)
    or an option the format does not have.
    """
    registry = EXPORTERS
    key = str(name).strip().lower()
    if key not in registry:
        raise UsageError(f"unknown output format {name!r}; known formats: {_known()}")
    return registry[key].with_options(**options)


def format_for_path(path: str | os.PathLike) -> str:
    """The format an output path asks for by its suffix: the longest match wins, then the
    exporter's ``priority`` (``x.csv`` is the control track, ``x.arkit.csv`` ARKit's).

    Raises :class:`LipmotionError` when no format or several fit the suffix, or ``path`` is a
    folder.
    """
    refuse_folder(path)
    file_name = Path(path).name.lower()
    best: list[str] = []
    best_key = (0, 0)
    for exporter in EXPORTERS.values():
        name, suffixes = exporter.name, tuple(exporter.suffixes)
        lengths = [len(s) for s in suffixes if file_name.endswith(s.lower()) and len(file_name) > len(s)]
        if not lengths:
            continue
        key = (max(lengths), exporter.priority)  # the longest suffix, then the priority
        if key > best_key:
            best, best_key = [name], key
        elif key == best_key:
            best.append(name)
    if not best:
        raise LipmotionError(
            f"{path}: cannot tell the output format from the file name; name one of: {_known()}",
            parameter="format")
    if len(best) > 1:
        suffix = file_name[-best_key[0]:]
        raise LipmotionError(
            f"{path}: the suffix {suffix} fits several formats ({', '.join(best)}); name one",
            parameter="format")
    return best[0]


def export(
    result: LipSyncResult, path: str | os.PathLike, format: str | None = None, **options
) -> Path:
    """Write ``result`` to ``path`` in ``format`` (default: chosen by the suffix).

    The file is written atomically: on any failure no file (and no partial
    file) is left at ``path``. ``options`` are the format's options (e.g.
    ``extended_shapes="GX"``, ``fps=30``, ``frame_rate=30``); None values are
    ignored, so a CLI can pass its unset options through.

    Returns
    -------
    Path
        ``path``.
    """
    name = format if format is not None else format_for_path(path)
    return get_writer(name, **options).write(result, path)
