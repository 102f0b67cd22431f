"""Shared by tests/test_fuzz.py (a seeded slice, in CI) and benchmarks/fuzz.py (>= 10,000 inputs):
Hypothesis strategies that damage valid input files, and the property every reader must keep.

The property: a reader given any bytes either reads them or raises a one-line
:class:`~lipmotion.errors.LipmotionError` that names the file; no other exception,
no hang (each read is timed; over :data:`HANG_SECONDS` counts as a hang).
"""

from __future__ import annotations

import json
import math
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from hypothesis import strategies as st

from lipmotion.errors import LipmotionError

#: A read slower than this is a hang.
HANG_SECONDS = 10.0

#: The readers fuzzed, by name: (file suffix, what the seed file is).
READERS = {
    "audio": ".wav", "mesh-obj": ".obj", "mesh-ply": ".ply", "mesh-stl": ".stl",
    "mesh-off": ".off", "mesh-glb": ".glb", "landmarks": ".json", "rig": ".json",
    "profile": ".json", "model": ".json", "transcript": ".phones",
}
JSON_READERS = ("landmarks", "rig", "profile", "model")


def make_seeds(folder: Path) -> dict[str, bytes]:
    """A small valid file for every reader (the seeds that are damaged), and the mesh they fit."""
    import soundfile as sf

    from lipmotion.audio import sample_path
    from lipmotion.face.head import write_head
    from lipmotion.face.mesh import save_mesh
    from lipmotion.face.rig import load_face

    folder.mkdir(parents=True, exist_ok=True)
    seeds: dict[str, bytes] = {}
    x, rate = sf.read(sample_path())
    sf.write(folder / "seed.wav", x[: rate // 5], rate, subtype="PCM_16")
    seeds["audio"] = (folder / "seed.wav").read_bytes()
    mesh_path, lm_path, mesh = write_head(folder / "head.obj", resolution=500)
    for fmt in ("obj", "ply", "stl", "glb"):
        save_mesh(mesh, folder / f"seed.{fmt}")
        seeds[f"mesh-{fmt}"] = (folder / f"seed.{fmt}").read_bytes()
    v, f = mesh.vertices[:40], mesh.faces[np.all(mesh.faces < 40, axis=1)][:40]
    lines = [f"OFF\n{len(v)} {len(f)} 0"] + [f"{a:g} {b:g} {c:g}" for a, b, c in v]
    lines += [f"3 {a} {b} {c}" for a, b, c in f]
    seeds["mesh-off"] = ("\n".join(lines) + "\n").encode()
    seeds["landmarks"] = lm_path.read_bytes()
    face = load_face(mesh_path, lm_path)
    face.rig.save(folder / "seed.rig.json")
    seeds["rig"] = (folder / "seed.rig.json").read_bytes()
    seeds["profile"] = json.dumps({"format": "lipmotion-profile", "version": 1, "name": "me",
                                   "level": {"speech_db": -20.0, "noise_floor_db": -60.0},
                                   "gains": {"open": 1.1}, "jaw_max_deg": 20.0}).encode()
    from importlib import resources

    seeds["model"] = resources.files("lipmotion.mapping").joinpath(
        "data", "default_model.json").read_bytes()
    seeds["transcript"] = b"0.00 0.12\n0.12 0.30 HH\n0.30 0.52 AH0\n0.52 0.70 L\n0.70 0.95 OW1\n"
    return seeds


@dataclass
class Context:
    """What a read needs besides the file: the mesh the landmarks and rig belong to."""

    folder: Path
    seeds: dict[str, bytes]
    mesh_path: Path = field(init=False)
    landmarks_path: Path = field(init=False)

    def __post_init__(self):
        self.mesh_path = self.folder / "head.obj"
        self.landmarks_path = self.folder / "head.landmarks.json"


def read(kind: str, path: Path, ctx: Context):
    """Run the reader ``kind`` on ``path``."""
    if kind == "audio":
        from lipmotion.audio import load

        return load(path)
    if kind.startswith("mesh"):
        from lipmotion.face.mesh import load_mesh

        return load_mesh(path)
    from lipmotion.face.rig import load_face

    if kind == "landmarks":
        return load_face(ctx.mesh_path, path)
    if kind == "rig":
        return load_face(ctx.mesh_path, ctx.landmarks_path, path)
    if kind == "profile":
        from lipmotion.mapping import load_profile

        return load_profile(path)
    if kind == "model":
        from lipmotion.mapping.model import load_model

        return load_model(path)
    if kind == "transcript":
        from lipmotion.mapping.phones import read_phones

        return read_phones(path)
    raise ValueError(kind)


class Failure(AssertionError):
    """A reader broke the property (an exception other than a one-line LipmotionError, or a hang)."""


def check(kind: str, data: bytes, ctx: Context, name: str = "fuzzed") -> bool:
    """Write ``data`` as the reader's file and read it; raise :class:`Failure` if the property
    breaks. Returns True when it was read, False for a (proper) one-line error."""
    path = ctx.folder / f"{name}{READERS[kind]}"
    path.write_bytes(data)
    t0 = time.perf_counter()
    ok = True
    try:
        read(kind, path, ctx)
    except LipmotionError as exc:
        ok = False
        text = str(exc)
        if "\n" in text or str(path) not in text:
            raise Failure(f"{kind}: the error is not one line naming the file: {text!r}") from None
    except Exception as exc:
        raise Failure(f"{kind}: {type(exc).__name__}: {str(exc)[:300]}") from exc
    took = time.perf_counter() - t0
    if took > HANG_SECONDS:
        raise Failure(f"{kind}: the read took {took:.1f} s (a hang)")
    return ok


# --------------------------------------------------------------------------- strategies

_scalars = st.one_of(
    st.none(), st.booleans(), st.integers(), st.integers(min_value=-10**400, max_value=10**400),
    st.floats(allow_nan=True, allow_infinity=True), st.text(max_size=12),
    st.sampled_from([0, -1, 1e308, -1e308, 1e-320, 2**63, 2**64, "", "NaN"]),
)
json_values = st.recursive(_scalars, lambda inner: st.one_of(
    st.lists(inner, max_size=4), st.dictionaries(st.text(max_size=8), inner, max_size=4)),
    max_leaves=12)


def _paths(value, prefix=()):
    """Every path (a tuple of keys/indices) into a JSON value."""
    yield prefix
    if isinstance(value, dict):
        for k, v in value.items():
            yield from _paths(v, (*prefix, k))
    elif isinstance(value, list):
        for i, v in enumerate(value[:6]):
            yield from _paths(v, (*prefix, i))


def _replace(value, path, new):
    if not path:
        return new
    head, rest = path[0], path[1:]
    if isinstance(value, dict):
        out = dict(value)
        out[head] = _replace(value[head], rest, new)
        return out
    out = list(value)
    out[head] = _replace(value[head], rest, new)
    return out


@st.composite
def json_damage(draw, seed: bytes) -> bytes:
    """The seed JSON with one value replaced (by anything JSON holds, huge integers and
    Infinity/NaN included), a key deleted, or wrapped in deep nesting."""
    doc = json.loads(seed)
    paths = list(_paths(doc))
    path = draw(st.sampled_from(paths))
    how = draw(st.sampled_from(["replace", "replace", "delete", "nest"]))
    if how == "delete" and path:
        parent = _get(doc, path[:-1])
        parent = dict(parent) if isinstance(parent, dict) else list(parent)
        del parent[path[-1]]
        doc = _replace(doc, path[:-1], parent)
    elif how == "nest":
        depth = draw(st.sampled_from([10, 1000, 100_000]))
        text = json.dumps(_get(doc, path))
        marker = '"__deep__"'
        doc = _replace(doc, path, "__deep__")
        return json.dumps(doc).replace(marker, "[" * depth + text + "]" * depth, 1).encode()
    else:
        doc = _replace(doc, path, draw(json_values))
    return json.dumps(doc, allow_nan=True).encode()


def _get(value, path):
    for k in path:
        value = value[k]
    return value


@st.composite
def byte_damage(draw, seed: bytes) -> bytes:
    """The seed's bytes cut short, bytes flipped, inserted, deleted or a slice repeated."""
    data = bytearray(seed)
    for _ in range(draw(st.integers(1, 4))):
        n = len(data)
        op = draw(st.sampled_from(["cut", "flip", "insert", "delete", "repeat", "int"]))
        at = draw(st.integers(0, max(0, n - 1)))
        if op == "cut":
            data = data[:at]
        elif op == "flip" and n:
            data[at] ^= 1 << draw(st.integers(0, 7))
        elif op == "insert":
            data[at:at] = draw(st.binary(min_size=1, max_size=16))
        elif op == "delete":
            del data[at:at + draw(st.integers(1, 64))]
        elif op == "repeat":
            data[at:at] = data[at:at + draw(st.integers(1, 256))] * draw(st.integers(1, 8))
        elif op == "int" and n >= at + 4:  # a header count or size set to something wild
            data[at:at + 4] = draw(st.sampled_from(
                [b"\xff\xff\xff\xff", b"\x00\x00\x00\x00", b"\xff\xff\xff\x7f", b"9999"]))
    return bytes(data)


def inputs(kind: str, seeds: dict[str, bytes]):
    """The strategy of damaged files for one reader."""
    seed = seeds[kind]
    options = [byte_damage(seed), st.binary(max_size=512)]
    if kind in JSON_READERS:
        options = [json_damage(seed), json_damage(seed)] + options
    if kind == "transcript":
        options.append(st.text(max_size=200).map(lambda s: s.encode("utf-8", "surrogatepass")))
    return st.one_of(options)


def finite(x: float) -> bool:
    return isinstance(x, float) and math.isfinite(x)
