"""Mesh loading/saving (vertex order kept, clear errors) and automatic landmarks."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import trimesh

from lipmotion.errors import LipmotionError
from lipmotion.face.landmarks import (
    LANDMARK_NAMES,
    face_frame,
    find_landmarks,
    load_landmarks,
)
from lipmotion.face.mesh import Mesh, face_grid, load_mesh, save_mesh
from lipmotion.face.normals import VertexNormals

SHARED = Path(__file__).resolve().parents[1].parent / "shared"
MESHES = SHARED / "meshes"
SHARED_MESHES = ["ict_face_head", "mediapipe_canonical_face_model_mouth_open"]
needs_shared = pytest.mark.skipif(not MESHES.is_dir(), reason="shared meshes not present")


def _obj_vertices(path: Path) -> np.ndarray:
    rows = [line.split()[1:4] for line in path.read_text().splitlines() if line.startswith("v ")]
    return np.asarray(rows, dtype=np.float64)


@needs_shared
@pytest.mark.parametrize("name", SHARED_MESHES)
def test_load_keeps_the_vertex_order_of_the_file(name):
    path = MESHES / f"{name}.obj"
    mesh = load_mesh(path)
    np.testing.assert_array_equal(mesh.vertices, _obj_vertices(path))
    assert mesh.faces.shape[1] == 3 and mesh.faces.max() < mesh.n_vertices
    assert mesh.name == path.name


@needs_shared
def test_quads_are_triangulated():
    mesh = load_mesh(MESHES / "ict_face_head.obj")  # 11,144 quads
    assert mesh.n_faces == 2 * 11144


@pytest.mark.parametrize("suffix", [".obj", ".ply", ".glb"])
def test_save_and_load_round_trip_keeps_order_and_colours(tmp_path, suffix):
    grid = face_grid(400)
    colours = np.random.default_rng(0).uniform(0, 1, (grid.n_vertices, 3)).astype(np.float32)
    mesh = Mesh(grid.vertices, grid.faces, colours, "grid")
    moved = mesh.vertices + 0.25
    out = save_mesh(mesh, tmp_path / f"m{suffix}", vertices=moved)
    back = load_mesh(out)
    assert back.n_vertices == mesh.n_vertices
    np.testing.assert_allclose(back.vertices, moved, atol=1e-5)
    np.testing.assert_array_equal(back.faces, mesh.faces)
    np.testing.assert_allclose(back.vertex_colors, colours, atol=0.01)


def test_stl_merges_corner_copies(tmp_path):
    mesh = face_grid(400)
    back = load_mesh(save_mesh(mesh, tmp_path / "m.stl"))
    assert back.n_vertices == mesh.n_vertices and back.n_faces == mesh.n_faces
    np.testing.assert_allclose(np.sort(back.vertices, axis=0), np.sort(mesh.vertices, axis=0),
                               atol=1e-5)
    # the triangles are the same triangles
    np.testing.assert_allclose(back.vertices[back.faces], mesh.vertices[mesh.faces], atol=1e-5)


def test_off_and_glb_scene_of_several_meshes(tmp_path):
    box = trimesh.creation.box()
    box.export(tmp_path / "b.off")
    assert load_mesh(tmp_path / "b.off").n_vertices == 8
    scene = trimesh.Scene([trimesh.creation.box(), trimesh.creation.icosphere(subdivisions=1)])
    scene.export(tmp_path / "s.glb")
    both = load_mesh(tmp_path / "s.glb")
    assert both.n_vertices == 8 + 42 and both.n_faces == 12 + 80


def test_save_is_atomic_and_checks_its_input(tmp_path):
    mesh = face_grid(300)
    target = tmp_path / "m.obj"
    with pytest.raises(LipmotionError, match="nan"):
        save_mesh(mesh, target, vertices=np.full_like(mesh.vertices, np.nan))
    with pytest.raises(LipmotionError, match="shape"):
        save_mesh(mesh, target, vertices=mesh.vertices[:10])
    with pytest.raises(LipmotionError, match="cannot write"):
        save_mesh(mesh, tmp_path / "m.xyz")
    with pytest.raises(LipmotionError, match="does not exist"):
        save_mesh(mesh, tmp_path / "nofolder" / "m.obj")
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize(
    "name, content, message",
    [
        ("garbage.obj", "hello world\n", "no faces"),
        ("points.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\n", "not a triangle mesh"),
        ("nan.obj", "v 0 0 nan\nv 1 0 0\nv 0 1 0\nf 1 2 3\n", "non-finite"),
        ("inf.ply", "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\n"
         "property float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n"
         "0 0 inf\n1 0 0\n0 1 0\n3 0 1 2\n", "non-finite"),
        ("broken.glb", "\x00\x01not a glb at all", "could not read it as a GLB mesh"),
        ("faces_past_vertices.obj", "v 1 2\nf 1 2 3\n", "could not read it as an OBJ mesh"),
        ("empty.obj", "", "empty"),
        ("face.xyz", "1 2 3\n", "unsupported"),
    ],
)
def test_bad_meshes_get_clear_errors(tmp_path, name, content, message):
    path = tmp_path / name
    path.write_text(content)
    with pytest.raises(LipmotionError, match=message) as info:
        load_mesh(path)
    assert str(path) in str(info.value) and "\n" not in str(info.value)


def test_missing_mesh_file(tmp_path):
    with pytest.raises(LipmotionError, match="no such mesh file"):
        load_mesh(tmp_path / "nothere.obj")


# --------------------------------------------------------------------------- landmarks


@needs_shared
@pytest.mark.parametrize("name", SHARED_MESHES)
def test_find_landmarks_matches_the_landmark_files(name):
    mesh = load_mesh(MESHES / f"{name}.obj")
    given = load_landmarks(MESHES / f"{name}.landmarks.json", mesh)
    found = find_landmarks(mesh)
    width = given.mouth_width
    for lm in LANDMARK_NAMES:
        err = np.linalg.norm(found.points[lm] - given.points[lm]) / width
        # the corners found are the ends of the slit, up to 0.1 W inside the skin's corners
        assert err < (0.12 if lm.startswith("mouth_corner") else 0.1), (lm, err)
    assert found.mouth_width == pytest.approx(width, rel=0.2)


def test_find_landmarks_on_the_face_grid():
    mesh = face_grid(3000, mouth_width=5.0, lip_gap=0.3)
    lm = find_landmarks(mesh)
    p = lm.points
    assert p["mouth_corner_left"][0] == pytest.approx(-p["mouth_corner_right"][0])
    assert p["mouth_corner_left"][0] > 2.4
    np.testing.assert_allclose(p["upper_lip_inner"][:2], [0.0, 0.15], atol=1e-9)
    np.testing.assert_allclose(p["lower_lip_inner"][:2], [0.0, -0.15], atol=1e-9)
    assert p["upper_lip_outer"][1] > 0.3 and p["lower_lip_outer"][1] < -0.3
    assert -5.5 < p["chin"][1] < -3.5
    assert 3.0 < p["nose_tip"][1] < 4.5
    for name in LANDMARK_NAMES:
        if name != "mouth_corner_left" and name != "mouth_corner_right":
            assert p[name][0] == pytest.approx(0.0, abs=1e-9)


def test_find_landmarks_honours_the_declared_frame():
    mesh = face_grid(2000)
    rot = trimesh.transformations.rotation_matrix(0.7, [0.3, 1.0, 0.2])[:3, :3]
    turned = Mesh(mesh.vertices @ rot.T, mesh.faces, name="turned")
    found = find_landmarks(turned, up=rot @ [0, 1, 0], forward=rot @ [0, 0, 1],
                           subject_left=rot @ [1, 0, 0])
    assert found.indices == find_landmarks(mesh).indices


def test_find_landmarks_says_what_is_missing_and_how_to_pass_a_file():
    closed = trimesh.creation.icosphere(subdivisions=2)
    mesh = Mesh(closed.vertices, closed.faces, name="sphere")
    with pytest.raises(LipmotionError, match="mouth_corner") as info:
        find_landmarks(mesh)
    assert "give a landmark file (JSON" in str(info.value) and info.value.parameter == "landmarks"
    # a face mask without a nose in front of the lips
    grid = face_grid(1500)
    v = grid.vertices.copy()
    v[v[:, 1] > 1.5, 2] = -5.0
    with pytest.raises(LipmotionError, match="nose_tip"):
        find_landmarks(Mesh(v, grid.faces, name="no nose"))


def test_the_cli_names_its_landmarks_flag_where_the_library_asks_for_a_landmark_file(tmp_path):
    closed = trimesh.creation.icosphere(subdivisions=2)
    path = tmp_path / "sphere.obj"
    trimesh.Trimesh(closed.vertices, closed.faces).export(path)
    proc = subprocess.run([sys.executable, "-m", "lipmotion", "rig", str(path), "-o",
                           str(tmp_path / "r.json")], capture_output=True, text=True)
    assert proc.returncode == 1 and "Traceback" not in proc.stderr
    assert proc.stderr.count("\n") == 1 and proc.stderr.rstrip().endswith("docs) (--landmarks)")


def test_landmark_file_errors(tmp_path):
    mesh = face_grid(500)
    good = find_landmarks(mesh).to_json_dict()
    bad_index = json.loads(json.dumps(good))
    bad_index["landmarks"]["chin"] = mesh.n_vertices + 5
    missing = json.loads(json.dumps(good))
    del missing["landmarks"]["nose_tip"]
    for data, message in ((bad_index, "out of range|has .* vertices"), (missing, "nose_tip")):
        path = tmp_path / "lm.json"
        path.write_text(json.dumps(data))
        with pytest.raises(LipmotionError, match=message):
            load_landmarks(path, mesh)


def test_face_frame_is_orthonormal_and_keeps_mirroring():
    f = face_frame([0, 1, 0.1], [0, 0, 1], [1, 0, 0])
    np.testing.assert_allclose(f @ f.T, np.eye(3), atol=1e-12)
    np.testing.assert_allclose(f[2], [0, 0, 1])
    mirrored = face_frame([0, 1, 0], [0, 0, 1], [-1, 0, 0])
    np.testing.assert_allclose(mirrored[0], [-1, 0, 0])
    with pytest.raises(LipmotionError, match="parallel"):
        face_frame([0, 0, 1], [0, 0, 2])


def test_vertex_normals_match_a_direct_sum_and_a_sphere():
    sphere = trimesh.creation.icosphere(subdivisions=3)
    v = np.asarray(sphere.vertices, np.float64)
    f = np.asarray(sphere.faces)
    n = VertexNormals(f, len(v))(v)
    radial = v / np.linalg.norm(v, axis=1, keepdims=True)
    assert np.min(np.sum(n * radial, axis=1)) > 0.999
    # against an independent np.add.at accumulation of area-weighted face normals
    rng = np.random.default_rng(1)
    w = v + 0.05 * rng.standard_normal(v.shape)
    fn = np.cross(w[f[:, 1]] - w[f[:, 0]], w[f[:, 2]] - w[f[:, 0]])
    ref = np.zeros_like(w)
    for k in range(3):
        np.add.at(ref, f[:, k], fn)
    ref /= np.linalg.norm(ref, axis=1, keepdims=True)
    got = VertexNormals(f, len(w))(np.stack([v, w]))  # a batch of two frames
    assert got.shape == (2, len(v), 3) and got.dtype == np.float32
    np.testing.assert_allclose(got[1], ref, atol=1e-5)
