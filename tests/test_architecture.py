"""The stage order of the README's architecture section, checked on the import graph.

audio -> features -> mapping -> transcript -> face -> result -> render / export / plot ->
live / train -> pipeline -> jobs -> cli: a module imports only from its own stage or a lower
one; stages of one rank (render, export, plot; live, train) do not import each other. The shared
base (errors, io, threads, controls) is below every stage. Imports inside functions count too.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "src" / "lipmotion"

#: Each stage's rank: a module may import a stage of its rank or lower.
RANKS = {
    "errors": 0, "io": 0, "controls": 0, "threads": 0, "__init__": 0,
    "audio": 1,
    "features": 2,
    "mapping": 3,
    "transcript": 4,
    "face": 5,
    "result": 6,
    "render": 7, "export": 7, "plot": 7,
    "live": 8, "train": 8,
    "pipeline": 9,
    "jobs": 10,
    "cli": 11, "__main__": 12,
}


def _module(path: Path) -> tuple[str, str]:
    """(dotted module name, its package) of a file under src/lipmotion."""
    parts = list(path.relative_to(SRC.parent).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
        return ".".join(parts), ".".join(parts)
    return ".".join(parts), ".".join(parts[:-1])


def _stage(module: str) -> str:
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else "__init__"


def imports(source: str, package: str) -> list[tuple[str, int]]:
    """The package's own modules a module of ``package`` imports, anywhere in it: (module, line)."""
    found = []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")[: len(package.split(".")) - node.level + 1]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            if target == "lipmotion" or target.startswith("lipmotion."):
                if node.module is None or target == "lipmotion":  # from . import x / from lipmotion import x
                    found += [(f"{target}.{a.name}", node.lineno) for a in node.names]
                else:
                    found.append((target, node.lineno))
        elif isinstance(node, ast.Import):
            found += [(a.name, node.lineno) for a in node.names if a.name.startswith("lipmotion")]
    return found


FILES = sorted(SRC.rglob("*.py"))


def test_every_stage_has_a_rank():
    stages = {_stage(_module(f)[0]) for f in FILES}
    assert stages <= set(RANKS), f"stages without a rank: {sorted(stages - set(RANKS))}"


@pytest.mark.parametrize("path", FILES, ids=lambda p: str(p.relative_to(SRC)))
def test_no_module_imports_a_higher_stage(path):
    module, package = _module(path)
    upward = upward_imports(path.read_text(encoding="utf-8"), module, package)
    assert not upward, f"{module} ({_stage(module)}) imports a higher stage: {upward}"


def upward_imports(source: str, module: str, package: str) -> list[str]:
    """The imports of a stage of the same or a higher rank than ``module``'s (not its own)."""
    stage = _stage(module)
    rank = RANKS[stage]
    return [f"line {line}: {target}" for target, line in imports(source, package)
            if target != "lipmotion.__version__" and _stage(target) != stage
            and RANKS.get(_stage(target), 0) >= max(rank, 1)]


def test_the_checker_sees_an_upward_import_inside_a_function():
    """Not vacuous: the mapping's old lipsync imported the export stage in its body."""
    source = "def lipsync():\n    from ..export.base import LipSyncResult\n    return LipSyncResult\n"
    assert upward_imports(source, "lipmotion.mapping.probe", "lipmotion.mapping") == [
        "line 2: lipmotion.export.base"]
    assert upward_imports("from ..controls import ControlTrack\n", "lipmotion.mapping.probe",
                          "lipmotion.mapping") == []
    assert upward_imports("from ..render.gl import Renderer\n", "lipmotion.export.gltf",
                          "lipmotion.export") == ["line 1: lipmotion.render.gl"]
