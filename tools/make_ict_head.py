"""Bundle the ICT FaceKit head (MIT) as ``src/lipmotion/face/data/ict_head.npz``.

Reads ``shared/meshes/ict/`` (see its README) and keeps what the default face
draws and animates: the skin, mouth socket, eye sockets, gums and tongue, the 32
teeth (these two re-meshed to half their triangles, :func:`_remeshed`; needs
``pip install fast-simplification``), the inner eyeballs (iris and pupil are painted on them)
and the upper eyelashes (their cards shortened to the lash line, :func:`_shortened_lashes`,
their tails below the eye left undrawn, :func:`_without_lash_tails`). Quads are split along
their flatter diagonal (:func:`_split_quad`). Dropped: the see-through shells (outer sclera/cornea,
lacrimal fluid, eye blend and occlusion), which real-time shaders draw with transparency and
which would cover the eyes when drawn opaque, and the lower eyelashes
(:func:`source_labels`).

Stored (float32 positions in cm, int32 triangles, one part label per vertex):
``vertices``, ``faces``, ``part`` (index into ``part_names``), ``landmarks``
(the eight rig landmarks), ``lip_outer`` / ``lip_inner`` (Multi-PIE 68 points
48-59 / 60-67, for painting the lips), ``brows`` (points 17-26: the eyebrows, which the head
has no geometry for, are painted along them), and the blink shapes ``eyeBlink_L/R`` as
sparse ``<name>_index`` (int32) + ``<name>_delta`` (float16, cm).

Then what the face stage and the renderer derive from the bundled head (its painted colours,
its connected parts, the rig's lip-side field, the rest pose's ambient occlusion:
:mod:`lipmotion.face.derived`) goes to
``ict_head_derived.npz`` beside it, so no command computes it again at start-up. Rerun with
``--derived-only`` after changing how the head is painted or rigged
(``tests/test_render_default_face.py`` says when).

    python tools/make_ict_head.py [--ict ../shared/meshes/ict] [-o src/lipmotion/face/data/ict_head.npz]
    python tools/make_ict_head.py --derived-only
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
DEFAULT_ICT = Path("/work/shared/meshes/ict")
DEFAULT_OUT = ROOT / "src" / "lipmotion" / "face" / "data" / "ict_head.npz"

#: Part names of the bundle (its ``part`` values index this tuple).
PART_NAMES = ("skin", "mouth_socket", "eye_sockets", "gums_upper", "gums_lower", "teeth_upper",
              "teeth_lower", "eyes", "eyelashes")
# source sub-mesh -> bundle part (None: dropped)
_SOURCE_PARTS = {
    "Face": "skin", "Head and Neck": "skin", "Mouth socket": "mouth_socket",
    "Eye socket left": "eye_sockets", "Eye socket right": "eye_sockets",
    "Gums and tongue": "gums",  # split by the jawOpen shape below
    "Teeth": "teeth",  # split into upper and lower by the named teeth
    "Sclera left": None, "Sclera right": None, "Iris left": "eyes", "Iris right": "eyes",
    "Lacrimal fluid left": None, "Lacrimal fluid right": None,
    "Eye blend left": None, "Eye blend right": None,
    "Eye occlusion left": None, "Eye occlusion right": None,
    "Eyelashes left": "eyelashes", "Eyelashes right": "eyelashes",
}
_BLINKS = ("eyeBlink_L", "eyeBlink_R")


def _read_obj(path: Path) -> tuple[np.ndarray, np.ndarray]:
    """Vertices and triangles of an OBJ, in file order: each quad split along its flatter
    diagonal (:func:`_split_quad`), other polygons fanned."""
    verts, polys = [], []
    for line in path.read_text().splitlines():
        if line.startswith("v "):
            verts.append([float(x) for x in line.split()[1:4]])
        elif line.startswith("f "):
            polys.append([int(t.split("/")[0]) - 1 for t in line.split()[1:]])
    v = np.asarray(verts)
    faces = []
    for idx in polys:
        if len(idx) == 4:
            faces += _split_quad(v, *idx)
        else:
            faces += [(idx[0], idx[k], idx[k + 1]) for k in range(1, len(idx) - 1)]
    return v, np.asarray(faces, dtype=np.int64)


def _split_quad(v: np.ndarray, a: int, b: int, c: int, d: int) -> list[tuple[int, int, int]]:
    """The two triangles of quad abcd along the diagonal whose triangles are nearer coplanar.

    ICT's quads are not flat where the skin creases (below the lower lip, at the nostrils); a
    fixed split (a-c) crosses the crease in every other quad, and the normals interpolated over
    those triangles draw the crease as a zigzag."""
    def normal(i, j, k):
        n = np.cross(v[j] - v[i], v[k] - v[i])
        return n / (np.linalg.norm(n) + 1e-30)

    if normal(a, b, c) @ normal(a, c, d) >= normal(a, b, d) @ normal(b, c, d):
        return [(a, b, c), (a, c, d)]
    return [(a, b, d), (b, c, d)]


def source_labels(ict: Path, v: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """The bundle part (index into :data:`PART_NAMES`) of each source vertex (positions ``v``,
    triangles ``faces``); -1: dropped (the see-through shells, and the lower eyelash strips:
    short, sparse lashes that barely show on a face, which as opaque cards were a pale ledge
    below each eye and, seen from behind, a dark hook at its outer corner)."""
    table = json.loads((ict / "ict_parts.json").read_text())
    parts = table["parts"]
    label = np.full(len(v), -1)
    for src, dst in _SOURCE_PARTS.items():
        a, b = parts[src]["vertices"]
        if dst is None:
            continue
        if dst == "teeth":
            for name, r in parts.items():
                if any(k in name for k in ("Molar", "Bicuspid", "Canine", "incisor", "molar")):
                    lo, hi = r["vertices"]
                    label[lo:hi] = PART_NAMES.index("teeth_lower" if " lower " in name else "teeth_upper")
            continue
        if dst == "gums":
            expressions = np.load(ict / "ict_expressions.npz")
            moved = np.linalg.norm(expressions["jawOpen"][a:b], axis=1)
            lower = moved > 0.2 * moved.max()
            label[a:b] = np.where(lower, PART_NAMES.index("gums_lower"), PART_NAMES.index("gums_upper"))
            continue
        label[a:b] = PART_NAMES.index(dst)
    from lipmotion.face.ict import _sphere_centre, _strips

    lashes = np.flatnonzero(label == PART_NAMES.index("eyelashes"))
    eyes = np.flatnonzero(label == PART_NAMES.index("eyes"))
    for strip in _strips(lashes, faces):
        ball = eyes[np.sign(v[eyes, 0]) == np.sign(v[strip, 0].mean())]
        if v[strip, 1].mean() < _sphere_centre(v[ball])[1]:
            label[strip] = -1
    return label


def build(ict: Path) -> dict[str, np.ndarray]:
    v, f = _read_obj(ict / "ict_neutral.obj")
    table = json.loads((ict / "ict_parts.json").read_text())
    label = source_labels(ict, v, f)
    keep = label >= 0
    new_index = np.cumsum(keep) - 1
    faces = f[np.all(keep[f], axis=1)]
    faces = new_index[faces]
    lm = json.loads((ict / "ict_neutral.landmarks.json").read_text())["landmarks"]
    from lipmotion.face.landmarks import LANDMARK_NAMES

    landmarks = np.array([new_index[lm[n]] for n in LANDMARK_NAMES], dtype=np.int32)
    mp = np.asarray(table["multipie68"])
    out = {
        "vertices": v[keep].astype(np.float32),
        "faces": faces.astype(np.int32),
        "part": label[keep].astype(np.uint8),
        "part_names": np.array(PART_NAMES),
        "landmarks": landmarks,
        "lip_outer": new_index[mp[48:60]].astype(np.int32),
        "lip_inner": new_index[mp[60:68]].astype(np.int32),
        "brows": new_index[mp[17:27]].astype(np.int32),
    }
    expressions = np.load(ict / "ict_expressions.npz")
    blinks = {name: expressions[name][keep].astype(np.float64) for name in _BLINKS}
    out["vertices"] = _shortened_lashes(out["vertices"].astype(np.float64), faces, label[keep],
                                        list(blinks.values())).astype(np.float32)
    out["faces"] = _without_lash_tails(out["vertices"].astype(np.float64), faces,
                                       label[keep]).astype(np.int32)
    out, old_to_new = _remeshed(out)
    blinks = {name: _moved_rows(d, old_to_new, len(out["vertices"])) for name, d in blinks.items()}
    for name in _BLINKS:
        d = blinks[name]
        moved = np.flatnonzero(np.linalg.norm(d, axis=1) > 1e-3)
        out[f"{name}_index"] = moved.astype(np.int32)
        out[f"{name}_delta"] = d[moved].astype(np.float16)
    return out


#: Parts re-meshed with fewer triangles (each group as one mesh: the upper and lower gums share
#: a seam), and the share of their triangles kept. The teeth and the gums and tongue are shells
#: inside the mouth, as dense as the skin but a few pixels a triangle even in a close-up; at half
#: their triangles the teeth stay within 0.35 mm of ICT's surfaces and the gums within 0.5 mm
#: (0.25 the share made the incisors' edges visibly chipped), and a frame's normals take 40 %
#: less CPU, its draw call 10 %.
REMESHED_PARTS = (("teeth_upper",), ("teeth_lower",), ("gums_upper", "gums_lower"))
REMESHED_SHARE = 0.5


def _remeshed(out: dict) -> tuple[dict, np.ndarray]:
    """``out`` with each group of :data:`REMESHED_PARTS` re-meshed by quadric edge collapse
    (fast-simplification, its most careful setting that reaches the share) to
    :data:`REMESHED_SHARE` of its triangles, and the old vertex indices' new ones (-1:
    re-meshed). The other vertices keep their order; the new ones follow them, each labelled
    as the nearest old vertex of its group."""
    import fast_simplification
    from scipy.spatial import cKDTree

    v, faces, part = out["vertices"].astype(np.float64), out["faces"], out["part"]
    remeshed = np.zeros(len(v), bool)
    other_faces = np.ones(len(faces), bool)
    new_v, new_f, new_p = [], [], []
    n_new = 0
    for group in REMESHED_PARTS:
        inside = np.isin(part, [PART_NAMES.index(n) for n in group])
        own = np.all(inside[faces], axis=1)
        if np.count_nonzero(np.any(inside[faces], axis=1)) != np.count_nonzero(own):
            raise SystemExit(f"{', '.join(group)} share triangles with other parts")
        used = np.flatnonzero(inside)
        local = np.full(len(v), -1)
        local[used] = np.arange(len(used))
        pv, pf = fast_simplification.simplify(v[used], local[faces[own]].astype(np.int32),
                                              target_reduction=1.0 - REMESHED_SHARE, agg=5)
        new_v.append(pv)
        new_p.append(part[used][cKDTree(v[used]).query(pv)[1]])
        new_f.append(pf.astype(np.int64) + n_new)
        n_new += len(pv)
        remeshed |= inside
        other_faces &= ~own
    keep = ~remeshed
    old_to_new = np.where(keep, np.cumsum(keep) - 1, -1)
    n_kept = int(keep.sum())
    result = dict(out)
    result["vertices"] = np.concatenate([v[keep]] + new_v).astype(np.float32)
    result["faces"] = np.concatenate([old_to_new[faces[other_faces]]]
                                     + [f + n_kept for f in new_f]).astype(np.int32)
    result["part"] = np.concatenate([part[keep]] + new_p).astype(np.uint8)
    for key in ("landmarks", "lip_outer", "lip_inner", "brows"):  # skin points
        if np.any(old_to_new[out[key]] < 0):
            raise SystemExit(f"a {key} vertex is in a re-meshed part")
        result[key] = old_to_new[out[key]].astype(np.int32)
    return result, old_to_new


def _moved_rows(delta: np.ndarray, old_to_new: np.ndarray, n: int) -> np.ndarray:
    """A per-vertex ``delta`` of the old vertices on the new ones, 0 on the re-meshed parts
    (ICT's blinks move two upper gum vertices by 0.2 mm, and nothing else there)."""
    gone = old_to_new < 0
    if np.any(np.linalg.norm(delta[gone], axis=1) > 0.05):
        raise SystemExit("a blink moves a re-meshed part by more than 0.5 mm")
    result = np.zeros((n, 3))
    result[old_to_new[~gone]] = delta[~gone]
    return result


#: The eyelash cards' length kept (from their root row at the lid margin).
LASH_LENGTH = 0.35


def _shortened_lashes(v: np.ndarray, faces: np.ndarray, label: np.ndarray,
                      deltas: list[np.ndarray]) -> np.ndarray:
    """The vertices with each eyelash strip drawn in toward its root, to :data:`LASH_LENGTH`.

    ICT's strips (three above each eye, up to 1.4 cm tall; the three below are not bundled) are
    cards for an alpha-textured shader, mostly transparent; drawn opaque they are bands of
    eyeliner above the eye. Shortened they are the lash line at the lid margin (and
    tapering to nothing over the last sixth at either end, where a wing would stick out). Each
    vertex moves toward the root it grows from (:func:`lipmotion.face.ict.lash_roots`), and
    each blink delta in ``deltas`` likewise (in place), so a blink moves the short lashes as
    the lid moves the long ones' roots.
    """
    from lipmotion.face.ict import _sphere_centre, _strips, lash_roots

    lashes = np.flatnonzero(label == PART_NAMES.index("eyelashes"))
    eyes = np.flatnonzero(label == PART_NAMES.index("eyes"))
    out = v.copy()
    for strip in _strips(lashes, faces):
        ball = eyes[np.sign(v[eyes, 0]) == np.sign(v[strip, 0].mean())]
        root = lash_roots(v, strip, _sphere_centre(v[ball]))
        x = np.abs(v[strip, 0])
        across = (x - x.min()) / np.ptp(x)  # 0 at the inner corner of the eye, 1 at the outer
        keep = LASH_LENGTH * (1.0 - np.clip((np.abs(across - 0.45) - 0.3) / 0.15, 0, 1))
        out[strip] = v[root] + keep[:, None] * (v[strip] - v[root])
        for d in deltas:
            d[strip] = d[root] + keep[:, None] * (d[strip] - d[root])
    return out


def _without_lash_tails(v: np.ndarray, faces: np.ndarray, label: np.ndarray) -> np.ndarray:
    """``faces`` less the eyelash triangles below their eyeball's centre: the strips' outer
    ends turn down past the eye's corner along the lid, and drawn opaque they were a dark hook
    there (their vertices stay, unused)."""
    from lipmotion.face.ict import _sphere_centre

    lashes = label == PART_NAMES.index("eyelashes")
    eyes = np.flatnonzero(label == PART_NAMES.index("eyes"))
    centre_y = {side: _sphere_centre(v[eyes[np.sign(v[eyes, 0]) == side]])[1] for side in (-1.0, 1.0)}
    tri = v[faces]
    side = np.sign(tri[:, :, 0].mean(axis=1))
    below = tri[:, :, 1].max(axis=1) < np.where(side > 0, centre_y[1.0], centre_y[-1.0])
    return faces[~(np.all(lashes[faces], axis=1) & below)]


def write_derived(path: Path = DEFAULT_OUT.parent / "ict_head_derived.npz") -> dict:
    """Load the installed package's default face afresh and ship what it derived (see the docstring)."""
    from lipmotion.face import derived
    from lipmotion.face.ict import load_ict_head
    from lipmotion.face.rig import builtin_face

    load_ict_head.cache_clear()
    builtin_face.cache_clear()
    from lipmotion.render import Renderer

    with derived.recording() as results:
        face = builtin_face()
        Renderer(face.mesh, face.landmarks, size=(64, 48)).close()  # its rest occlusion
    load_ict_head.cache_clear()
    builtin_face.cache_clear()
    np.savez_compressed(path, **results)
    print(f"{path}: {len(results)} arrays ({', '.join(sorted({k.split('-')[0] for k in results}))}), "
          f"{path.stat().st_size / 1e6:.2f} MB")
    return results


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--ict", type=Path, default=DEFAULT_ICT, help="the ICT FaceKit folder")
    ap.add_argument("-o", "--output", type=Path, default=DEFAULT_OUT)
    ap.add_argument("--derived-only", action="store_true",
                    help="only recompute ict_head_derived.npz from the bundled head")
    args = ap.parse_args(argv)
    if not args.derived_only:
        data = build(args.ict)
        args.output.parent.mkdir(parents=True, exist_ok=True)
        np.savez_compressed(args.output, **data)
        print(f"{args.output}: {len(data['vertices'])} vertices, {len(data['faces'])} triangles, "
              f"{args.output.stat().st_size / 1e6:.2f} MB")
        if args.output.resolve() != DEFAULT_OUT.resolve():
            return 0  # the derived results are the package's own head's
    write_derived()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
