"""The built-in head: size, validity, anatomy of its landmarks, the mouth slit, colours, CLI."""

from __future__ import annotations

import json

import numpy as np
import pytest
import trimesh

from lipmotion.cli import main
from lipmotion.errors import LipmotionError
from lipmotion.face.head import Head, build_head, landmarks_path_for
from lipmotion.face.landmarks import load_landmarks
from lipmotion.face.mesh import load_mesh

LUMA = np.array([0.2126, 0.7152, 0.0722])


@pytest.fixture(scope="module")
def head() -> Head:
    return build_head()


def _edges(faces: np.ndarray) -> np.ndarray:
    e = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
    return np.sort(e, axis=1)


@pytest.mark.parametrize("resolution", [500, 1000, 3000, 5000, 20000, 100000])
def test_vertex_count_tracks_resolution(resolution):
    n = build_head(resolution).mesh.n_vertices
    assert abs(n - resolution) <= 0.1 * resolution, (resolution, n)


def test_default_resolution_is_about_5000(head):
    assert 4500 <= head.mesh.n_vertices <= 6000


@pytest.mark.parametrize("bad", [0, 499, 400_001, 10**7, -5])
def test_resolution_out_of_range_is_a_clear_error(bad):
    with pytest.raises(LipmotionError, match="resolution"):
        build_head(bad)


@pytest.mark.parametrize("bad", [5000.5, "5000", None, True])
def test_resolution_must_be_an_integer(bad):
    with pytest.raises(LipmotionError, match="resolution"):
        build_head(bad)


def test_deterministic():
    a, b = build_head(3000), build_head(3000)
    assert np.array_equal(a.mesh.vertices, b.mesh.vertices)
    assert np.array_equal(a.mesh.faces, b.mesh.faces)
    assert np.array_equal(a.mesh.vertex_colors, b.mesh.vertex_colors)
    assert a.landmarks.indices == b.landmarks.indices
    # building another size in between changes nothing
    build_head(1200)
    c = build_head(3000)
    assert np.array_equal(a.mesh.vertices, c.mesh.vertices)


def test_mesh_is_finite_valid_and_without_degenerate_faces(head):
    m = head.mesh
    assert m.vertices.dtype == np.float64 and m.faces.dtype == np.int64
    assert np.all(np.isfinite(m.vertices))
    assert m.faces.min() == 0 and m.faces.max() == m.n_vertices - 1
    # every vertex is used, no face repeats a vertex, no face has (near) zero area
    assert np.unique(m.faces).size == m.n_vertices
    f = m.faces
    assert np.all((f[:, 0] != f[:, 1]) & (f[:, 1] != f[:, 2]) & (f[:, 0] != f[:, 2]))
    v = m.vertices[f]
    area = 0.5 * np.linalg.norm(np.cross(v[:, 1] - v[:, 0], v[:, 2] - v[:, 0]), axis=1)
    assert area.min() > 1e-5  # cm^2
    assert np.unique(np.sort(f, axis=1), axis=0).shape[0] == f.shape[0]


@pytest.mark.parametrize("resolution", [1000, 5000])
def test_closed_and_consistently_wound_outward(resolution):
    """Skin + mouth cavity form one closed surface (no hole to the background however
    the jaw moves); eyes, teeth and ears are closed too; all wound outward (CCW)."""
    m = build_head(resolution).mesh
    tm = trimesh.Trimesh(m.vertices, m.faces, process=False)
    assert tm.is_watertight
    assert tm.is_winding_consistent
    parts = tm.split(only_watertight=False)
    assert len(parts) == 7  # head (skin + cavity), 2 eyes, 2 rows of teeth, 2 ears
    assert all(p.volume > 0 for p in parts)


@pytest.mark.parametrize("resolution", [500, 5000, 100000])
def test_skin_grid_does_not_fold(resolution):
    """Every skin vertex lies on its grid ray from the centre of the head: seen from
    there, all skin triangles turn the same way (no flipped or overlapping triangles),
    however dense the rows at the lips get."""
    h = build_head(resolution)
    v, f = h.mesh.vertices, h.mesh.faces
    skin = np.zeros(len(v), bool)
    skin[h.regions["skin"]] = True
    d = v / np.linalg.norm(v, axis=1, keepdims=True)
    t = d[f[skin[f].all(axis=1)]]
    turn = np.einsum("ij,ij->i", t[:, 0], np.cross(t[:, 1], t[:, 2]))
    assert np.all(turn > 0)


def test_mirror_symmetric(head):
    """Left and right mirror each other exactly (so left/right muscles can be compared)."""
    from scipy.spatial import cKDTree

    v = head.mesh.vertices
    dist, idx = cKDTree(v).query(v * np.array([-1.0, 1.0, 1.0]))
    assert dist.max() < 1e-9
    assert np.allclose(head.mesh.vertex_colors[idx], head.mesh.vertex_colors, atol=1e-6)


def test_size_and_orientation(head):
    v = head.mesh.vertices[head.regions["skin"]]
    height = v[:, 1].max() - v[:, 1].min()
    assert 30 < height < 40  # crown to the bottom of the neck, cm
    p = head.landmarks.points
    top = v[np.argmax(v[:, 1])]
    assert top[1] > p["nose_tip"][1] + 12  # +Y up
    assert p["nose_tip"][2] > v[:, 2].max() - 0.5  # the face looks toward +Z
    length = v[:, 2].max() - v[:, 2].min()
    assert 19 < length < 25  # back of the head to the nose tip


def test_landmarks_anatomy(head):
    lm = head.landmarks
    p = lm.points
    assert set(p) == set(lm.indices)
    width = np.linalg.norm(p["mouth_corner_left"] - p["mouth_corner_right"])
    assert 4.5 <= width <= 5.5
    # corners on the correct side of the subject
    assert (p["mouth_corner_left"] - p["mouth_corner_right"]) @ lm.subject_left > 4.0
    assert p["mouth_corner_left"][0] > 0 > p["mouth_corner_right"][0]
    # vertical order: nose tip, upper lip (outer, inner), lower lip (inner, outer), chin
    ys = [p[n][1] for n in ("nose_tip", "upper_lip_outer", "upper_lip_inner",
                            "lower_lip_inner", "lower_lip_outer", "chin")]
    assert all(a > b for a, b in zip(ys, ys[1:], strict=False)), ys
    # the lips at rest nearly touch
    gap = np.linalg.norm(p["upper_lip_inner"] - p["lower_lip_inner"])
    assert 0.04 <= gap <= 0.15
    # vermilion heights like FACE.md (8 and 10 mm), to within the grid spacing
    assert 0.5 < p["upper_lip_outer"][1] - p["upper_lip_inner"][1] < 1.1
    assert 0.6 < p["lower_lip_inner"][1] - p["lower_lip_outer"][1] < 1.3
    # nose tip well in front of the lips; lips in front of the corners
    assert p["nose_tip"][2] > p["upper_lip_outer"][2] + 1.0
    assert p["upper_lip_outer"][2] > p["mouth_corner_left"][2] + 0.7
    # the chin below the lips, a little behind the lower lip
    assert 2.5 < p["lower_lip_inner"][1] - p["chin"][1] < 6.0
    assert p["chin"][2] < p["lower_lip_outer"][2]
    # midline landmarks on the midline, corners mirror each other
    for n in ("upper_lip_outer", "lower_lip_outer", "upper_lip_inner", "lower_lip_inner",
              "chin", "nose_tip"):
        assert abs(p[n][0]) < 1e-9
    assert np.allclose(p["mouth_corner_left"] * [-1, 1, 1], p["mouth_corner_right"])
    # all on the skin
    skin = set(head.regions["skin"].tolist())
    assert all(i in skin for i in lm.indices.values())


def test_jaw_pivot_behind_and_above_the_lips(head):
    p = head.landmarks.points
    lips = 0.5 * (p["upper_lip_inner"] + p["lower_lip_inner"])
    assert head.jaw_pivot[2] == pytest.approx(p["upper_lip_outer"][2] - 9.5)
    assert head.jaw_pivot[1] == pytest.approx(lips[1] + 3.5)
    assert head.jaw_pivot[0] == 0.0


def test_lips_are_separate_across_the_slit(head):
    """No edge joins the upper lip edge to the lower lip edge between the corners, and
    no face touches both, so the lower lip and jaw can rotate away from the upper lip."""
    up = head.regions["slit_upper"]
    lo = head.regions["slit_lower"]
    assert up[0] == lo[0] and up[-1] == lo[-1]  # the two corners are shared
    assert set(up[[0, -1]]) == {head.landmarks.indices["mouth_corner_right"],
                                head.landmarks.indices["mouth_corner_left"]}
    up_in, lo_in = set(up[1:-1].tolist()), set(lo[1:-1].tolist())
    assert not up_in & lo_in
    assert head.landmarks.indices["upper_lip_inner"] in up_in
    assert head.landmarks.indices["lower_lip_inner"] in lo_in
    f = head.mesh.faces
    touches_up = np.isin(f, list(up_in)).any(axis=1)
    touches_lo = np.isin(f, list(lo_in)).any(axis=1)
    assert not np.any(touches_up & touches_lo)
    e = _edges(f)
    bad = np.isin(e[:, 0], list(up_in | lo_in)) & np.isin(e[:, 1], list(up_in | lo_in))
    bad &= np.isin(e, list(up_in)).any(axis=1) & np.isin(e, list(lo_in)).any(axis=1)
    assert not bad.any()
    # the slit is open a little at the midline and closes at the corners
    v = head.mesh.vertices
    gaps = v[up[1:-1], 1] - v[lo[1:-1], 1]
    assert np.all(gaps > 0) and gaps.max() <= 0.15
    assert gaps[len(gaps) // 2] == pytest.approx(gaps.max())


def test_jaw_region_rotates_without_tearing(head):
    """Rotating everything below the slit (lower lip, lower cavity, lower teeth) about the
    jaw pivot opens the mouth: the lip gap grows, the mesh stays closed."""
    v = head.mesh.vertices.copy()
    reg = head.regions
    y_line = head.landmarks.points["upper_lip_inner"][1]
    lower = np.zeros(len(v), bool)
    sk = reg["skin"]
    lower[sk[(v[sk, 1] < y_line) & (v[sk, 2] > 6.0) & (v[sk, 1] > y_line - 8.0)]] = True
    lower[reg["slit_upper"]] = False
    lower[reg["cavity_lower"]] = True
    lower[reg["cavity_upper"]] = False
    lower[reg["teeth_lower"]] = True
    a = np.radians(15.0)
    d = v[lower] - head.jaw_pivot
    rot = np.array([[1, 0, 0], [0, np.cos(a), -np.sin(a)], [0, np.sin(a), np.cos(a)]])
    v[lower] = head.jaw_pivot + d @ rot.T
    i_up, i_lo = head.landmarks.indices["upper_lip_inner"], head.landmarks.indices["lower_lip_inner"]
    assert v[i_up, 1] - v[i_lo, 1] > 2.0  # ~ Dis(P, C) tan(15 deg) = 2.6 cm
    tm = trimesh.Trimesh(v, head.mesh.faces, process=False)
    assert tm.is_watertight
    # the teeth moved with their jaws: lower teeth rotated, upper teeth did not
    assert np.allclose(v[reg["teeth_upper"]], head.mesh.vertices[reg["teeth_upper"]])
    assert np.all(v[reg["teeth_lower"], 1] < head.mesh.vertices[reg["teeth_lower"], 1].max())


def test_teeth_and_cavity_sit_inside_the_head(head):
    from lipmotion.face.head import _skin_sdf  # the skin's own distance field

    v = head.mesh.vertices
    reg = head.regions
    y_line = head.landmarks.points["upper_lip_inner"][1]
    for name in ("cavity", "teeth_upper", "teeth_lower"):
        assert np.all(_skin_sdf(v[reg[name]]) < 0.0), name
    # upper teeth above the lip line, lower teeth below it, both in front of the jaw pivot
    assert v[reg["teeth_upper"], 1].min() > y_line
    assert v[reg["teeth_lower"], 1].max() < y_line
    for name in ("teeth_upper", "teeth_lower"):
        assert v[reg[name], 2].min() > head.jaw_pivot[2] + 5.0
    # the pouch reaches well behind the lips
    depth = head.landmarks.points["upper_lip_inner"][2] - v[reg["cavity"], 2].min()
    assert depth > 4.0


def test_mouth_region_is_dense(head):
    """Enough vertices around the mouth for smooth muscle deformation at the default size."""
    v = head.mesh.vertices[head.regions["skin"]]
    p = head.landmarks.points
    y = 0.5 * (p["upper_lip_inner"][1] + p["lower_lip_inner"][1])
    box = (np.abs(v[:, 0]) < 2.8) & (np.abs(v[:, 1] - y) < 1.2) & (v[:, 2] > 8.5)
    assert box.sum() >= 250
    slit = head.regions["slit_upper"]
    step = np.linalg.norm(np.diff(head.mesh.vertices[slit], axis=0), axis=1)
    assert step.max() < 0.3  # cm between neighbours along the lip edge


def test_colours(head):
    c = head.mesh.vertex_colors
    reg = head.regions
    assert c is not None and c.shape == (head.mesh.n_vertices, 3) and c.dtype == np.float32
    assert c.min() >= 0.0 and c.max() <= 1.0
    lips = np.concatenate([reg["upper_lip"], reg["lower_lip"]])
    assert len(reg["upper_lip"]) > 20 and len(reg["lower_lip"]) > 20
    v = head.mesh.vertices
    face_skin = reg["skin"][(v[reg["skin"], 2] > 7.0) & (np.abs(v[reg["skin"], 1] + 4.0) < 3.0)]
    face_skin = np.setdiff1d(face_skin, lips)
    redness = c[:, 0] / np.maximum(c[:, 1], 1e-6)
    assert np.median(redness[lips]) > 1.5 * np.median(redness[face_skin])
    luma = c @ LUMA
    # the cavity is dark (its deep part near black), the teeth bright
    cav = v[reg["cavity"]]
    deep = reg["cavity"][(cav[:, 2] < head.landmarks.points["upper_lip_inner"][2] - 2.0)
                         & (np.abs(cav[:, 0]) < 1.5)]
    assert luma[reg["cavity"]].mean() < 0.1 and luma[deep].max() < 0.1
    assert luma[reg["teeth_upper"]].mean() > 3 * luma[reg["cavity"]].mean()
    # eyes: white sclera and a dark iris and pupil
    eye = luma[reg["eyes"]]
    assert eye.max() > 0.6 and eye.min() < 0.02


def test_cli_writes_obj_and_landmarks(tmp_path, capsys):
    out = tmp_path / "head.obj"
    assert main(["head", "-o", str(out), "--resolution", "2000"]) == 0
    lm_path = tmp_path / "head.landmarks.json"
    assert landmarks_path_for(out) == lm_path
    assert out.is_file() and lm_path.is_file()
    assert "head.obj" in capsys.readouterr().out
    ref = build_head(2000)
    mesh = load_mesh(out)
    assert mesh.n_vertices == ref.mesh.n_vertices
    assert np.allclose(mesh.vertices, ref.mesh.vertices, atol=1e-6)
    assert np.array_equal(mesh.faces, ref.mesh.faces)
    assert mesh.vertex_colors is not None
    assert np.allclose(mesh.vertex_colors, ref.mesh.vertex_colors, atol=0.01)
    lm = load_landmarks(lm_path, mesh)
    assert lm.indices == ref.landmarks.indices
    assert json.loads(lm_path.read_text())["up"] == [0.0, 1.0, 0.0]
    # no temporary files left behind
    assert sorted(p.name for p in tmp_path.iterdir()) == ["head.landmarks.json", "head.obj"]


@pytest.mark.parametrize("suffix", [".ply", ".glb"])
def test_cli_writes_ply_and_glb_with_colours(tmp_path, suffix):
    out = tmp_path / f"face{suffix}"
    assert main(["head", "-o", str(out), "--resolution", "1000"]) == 0
    ref = build_head(1000)
    mesh = load_mesh(out)
    assert mesh.n_vertices == ref.mesh.n_vertices
    assert np.allclose(mesh.vertices, ref.mesh.vertices, atol=1e-4)
    assert mesh.vertex_colors is not None
    assert (tmp_path / "face.landmarks.json").is_file()


@pytest.mark.parametrize(
    "args, message",
    [
        (["--resolution", "100"], "resolution"),
        (["--resolution", "500000"], "resolution"),
        (["-o", "{tmp}/no/such/folder/head.obj"], "does not exist"),
        (["-o", "{tmp}/head.xyz"], "format"),
        (["-o", "{tmp}"], "folder"),
    ],
)
def test_cli_errors_are_one_line(tmp_path, capsys, args, message):
    argv = ["head", "-o", str(tmp_path / "head.obj")]
    argv += [a.replace("{tmp}", str(tmp_path)) for a in args]
    assert main(argv) == 1
    err = capsys.readouterr().err.strip()
    assert message in err and "\n" not in err and "Traceback" not in err
    assert not list(tmp_path.glob("*.obj"))
