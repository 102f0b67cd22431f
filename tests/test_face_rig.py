"""The rig on real meshes: Table 1 per control, V = 0, mirror symmetry, jaw tau, bounds, JSON."""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path

import numpy as np
import pytest
import trimesh

from lipmotion.cli import main as cli_main
from lipmotion.controls import MUSCLE_NAMES, N_MUSCLES, ControlTrack, ControlVector
from lipmotion.errors import LipmotionError
from lipmotion.face.jaw import lip_travel, tangent_travel
from lipmotion.face.landmarks import LANDMARK_NAMES, Landmarks, find_landmarks, load_landmarks
from lipmotion.face.mesh import Mesh, face_grid, load_mesh, save_mesh
from lipmotion.face.rig import Face, Rig, landmarks_beside, load_face

SHARED = Path(__file__).resolve().parents[1].parent / "shared"
MESHES = SHARED / "meshes"
SHARED_MESHES = ["ict_face_head", "mediapipe_canonical_face_model_mouth_open"]

FACES = ["grid"] + (SHARED_MESHES if MESHES.is_dir() else []) + ["head"]
_CACHE: dict[str, Face] = {}


def face(name: str) -> Face:
    if name not in _CACHE:
        if name == "grid":
            mesh = face_grid(3000)
            _CACHE[name] = Face(mesh, find_landmarks(mesh), Rig.fit(mesh))
        elif name == "head":
            _CACHE[name] = load_face()
        else:
            _CACHE[name] = load_face(MESHES / f"{name}.obj")
    return _CACHE[name]


def controls(**values) -> tuple[np.ndarray, np.ndarray]:
    v = ControlVector.from_dict(values)
    return v.contractions[None, :], np.array([v.jaw_angle])


def landmark_moves(rig: Rig, **values) -> dict[str, np.ndarray]:
    """Landmark displacement in the face frame (left, up, forward), units of W."""
    c, j = controls(**values)
    pos = rig.landmark_positions(c, j)[0]
    rest = rig.landmark_positions(np.zeros((1, N_MUSCLES)), [0.0])[0]
    d = (pos - rest) @ rig.landmarks.frame.T / rig.face_size
    return dict(zip(LANDMARK_NAMES, d, strict=True))


def measures(rig: Rig, **values):
    c, j = controls(**values)
    return rig.mouth_track(ControlTrack(np.zeros(1), c, j, 0.0))


# ------------------------------------------------------------------------ rest and linearity


@pytest.mark.parametrize("name", FACES)
def test_rest_controls_give_the_rest_mesh_exactly(name):
    rig = face(name).rig
    rest = rig.rest_vertices
    np.testing.assert_array_equal(rig.deform_frame(ControlVector.rest()), rest)
    track = ControlTrack.rest(np.arange(3) / 30.0)
    out = rig.deform(track)
    assert out.dtype == np.float32 and out.shape == (3, rig.n_vertices, 3)
    np.testing.assert_array_equal(out, np.broadcast_to(rest.astype(np.float32), out.shape))
    m = rig.mouth_track(track)
    np.testing.assert_allclose(m.lip_gap, m.rest_lip_gap)
    np.testing.assert_allclose(m.lip_protrusion, 0.0)


@pytest.mark.parametrize("name", FACES)
def test_many_frames_match_single_frames_and_superpose(name):
    rig = face(name).rig
    rng = np.random.default_rng(5)
    c = rng.uniform(0, 1, (4, N_MUSCLES))
    jaw = np.array([0.0, 3.0, 9.0, 20.0])
    many = rig.deform_arrays(c, jaw)
    tol = 1e-5 * rig.face_size * 20
    for t in range(4):
        one = rig.deform_frame(ControlVector(c[t], jaw[t]))
        np.testing.assert_allclose(many[t], one, atol=tol)
    # muscles superpose: the sum of single-muscle displacements
    rest = rig.rest_vertices
    total = rig.deform_frame(ControlVector(c[1], 0.0)) - rest
    parts = sum(c[1, i] * rig.field(n) for i, n in enumerate(MUSCLE_NAMES))
    np.testing.assert_allclose(total, parts, atol=1e-9)


@pytest.mark.parametrize("name", FACES)
def test_mouth_track_from_landmarks_equals_measures_on_the_deformed_mesh(name):
    rig = face(name).rig
    rng = np.random.default_rng(6)
    times = np.arange(5) / 50.0
    track = ControlTrack(times, rng.uniform(0, 1, (5, N_MUSCLES)), rng.uniform(0, 20, 5), 0.1)
    fast = rig.mouth_track(track)
    slow = rig.measure_vertices(rig.deform(track), times)
    tol = 1e-5 * rig.face_size
    for attr in ("lip_gap", "mouth_width", "lip_protrusion"):
        np.testing.assert_allclose(getattr(fast, attr), getattr(slow, attr), atol=tol)
    assert fast.face_size == pytest.approx(rig.face_size)
    np.testing.assert_array_equal(fast.times, times)


# ------------------------------------------------------------------------------ Table 1


@pytest.mark.parametrize("name", FACES)
def test_each_control_does_what_table_1_says(name):
    rig = face(name).rig
    w0 = measures(rig)
    eps = 0.01  # of the mouth width

    # risorius: the mouth widens, the corner moves out to its own side
    for side, sign in (("left", 1.0), ("right", -1.0)):
        m = measures(rig, **{f"risorius_{side}": 1.0})
        assert m.mouth_width_norm[0] > 1.0 + eps
        assert sign * landmark_moves(rig, **{f"risorius_{side}": 1.0})[f"mouth_corner_{side}"][0] > eps
    # levator labii superioris: the upper lip rises, the lower lip does not follow
    for side in ("left", "right"):
        d = landmark_moves(rig, **{f"levator_labii_superioris_{side}": 1.0})
        assert d["upper_lip_outer"][1] > 0.03 and d["upper_lip_inner"][1] > 0.02
        assert abs(d["lower_lip_inner"][1]) < 0.3 * d["upper_lip_inner"][1]
        assert measures(rig, **{f"levator_labii_superioris_{side}": 1.0}).lip_gap[0] > w0.lip_gap[0]
    # depressor labii inferioris: the lower lip drops, the upper lip stays
    for side in ("left", "right"):
        d = landmark_moves(rig, **{f"depressor_labii_inferioris_{side}": 1.0})
        assert d["lower_lip_outer"][1] < -0.03 and d["lower_lip_inner"][1] < -0.02
        assert abs(d["upper_lip_inner"][1]) < 0.3 * abs(d["lower_lip_inner"][1])
    # zygomaticus major: the corners rise; depressor anguli oris: they drop
    for side in ("left", "right"):
        up = landmark_moves(rig, **{f"zygomaticus_major_{side}": 1.0})[f"mouth_corner_{side}"]
        down = landmark_moves(rig, **{f"depressor_anguli_oris_{side}": 1.0})[f"mouth_corner_{side}"]
        assert up[1] > 0.05 and down[1] < -0.02
    # orbicularis oris: the mouth narrows and the lips push forward
    m = measures(rig, orbicularis_oris=1.0)
    assert m.mouth_width_norm[0] < 1.0 - 0.1
    assert m.lip_protrusion_norm[0] > 0.04
    # the jaw opens the mouth, more with a larger angle
    gaps = [measures(rig, jaw_angle=a).lip_gap_norm[0] for a in (0.0, 5.0, 10.0, 20.0)]
    assert np.all(np.diff(gaps) > 0.05)
    d = landmark_moves(rig, jaw_angle=10.0)
    # the upper lip takes a small share of the jaw's motion (the tissue over it stretches)
    assert d["chin"][1] < -0.2 and abs(d["upper_lip_inner"][1]) < 0.06 * abs(d["chin"][1])
    assert np.allclose(d["nose_tip"], 0.0)


@pytest.mark.parametrize("name", FACES)
def test_no_vertex_moves_more_than_a_bound_relative_to_face_size(name):
    rig = face(name).rig
    w = rig.face_size
    for i, muscle in enumerate(MUSCLE_NAMES):
        c = np.zeros(N_MUSCLES)
        c[i] = 1.0
        moved = np.linalg.norm(rig.deform_frame(ControlVector(c, 0.0)) - rig.rest_vertices, axis=1)
        # ICT's artists move the skin up to 0.31 W (a smile); a pucker 0.24 W
        assert moved.max() <= 0.35 * w, muscle
        assert moved.max() == pytest.approx(rig.max_displacement[muscle])
    everything = np.linalg.norm(
        rig.deform_frame(ControlVector(np.ones(N_MUSCLES), 0.0)) - rig.rest_vertices, axis=1)
    assert everything.max() <= 0.5 * w
    # the jaw at its largest angle: no vertex travels more than its chord around the axis,
    # plus its share of the chin's chord where the tissue under the chin stretches down
    jaw = rig.jaw
    moved = np.linalg.norm(rig.deform_frame(ControlVector(np.zeros(N_MUSCLES), 35.0))
                           - rig.rest_vertices, axis=1)
    half_chord = 2 * np.sin(np.radians(35.0) / 2)
    chin = rig.rest_vertices[rig.landmarks.indices["chin"]]
    bound = half_chord * (jaw.distance_to_axis(rig.rest_vertices)
                          + jaw.stretch_weights(rig.rest_vertices) * jaw.distance_to_axis(chin))
    assert np.all(moved <= bound + 1e-9)
    assert moved.max() == pytest.approx(rig.max_displacement["jaw_angle"])


# ------------------------------------------------------------------------------- the jaw


@pytest.mark.parametrize("name", FACES)
@pytest.mark.parametrize("angle", [2.0, 5.0, 10.0, 15.0, 25.0])
def test_lower_lip_moves_by_dis_times_tan_theta(name, angle):
    rig = face(name).rig
    moved = rig.deform_frame(ControlVector(np.zeros(N_MUSCLES), angle))
    for lm in ("lower_lip_inner", "lower_lip_outer"):
        i = rig.landmarks.indices[lm]
        c = rig.rest_vertices[i]
        tau = lip_travel(rig.jaw, c, angle)  # Dis(P, C) tan(theta)
        assert tangent_travel(rig.jaw, c, moved[i]) == pytest.approx(tau, rel=0.01), lm
        if angle <= 8.0:
            assert np.linalg.norm(moved[i] - c) == pytest.approx(tau, rel=0.01), lm
    # the chin's skin follows most of the way, and its stretch takes it further down
    # (docs/face-model.md)
    i = rig.landmarks.indices["chin"]
    c = rig.rest_vertices[i]
    stretch = float(rig.jaw.stretch_weights(c)[0])
    assert 0.7 * lip_travel(rig.jaw, c, angle) < tangent_travel(rig.jaw, c, moved[i]) <= (
        1.01 * (1 + stretch) * lip_travel(rig.jaw, c, angle))
    # the upper lip takes a small share, the nose none
    for lm in ("upper_lip_inner", "upper_lip_outer"):
        i = rig.landmarks.indices[lm]
        assert np.linalg.norm(moved[i] - rig.rest_vertices[i]) < 0.06 * lip_travel(
            rig.jaw, rig.rest_vertices[rig.landmarks.indices["lower_lip_outer"]], angle)
    i = rig.landmarks.indices["nose_tip"]
    np.testing.assert_array_equal(moved[i], rig.rest_vertices[i])


def test_the_lower_lip_goes_further_forward_in_a_pucker():
    """The upper lip takes Sphincter.upper_push of the push (docs/face-model.md): at full
    rounding the lower lip's outer midpoint leads; with a share of 1 both go as far."""
    import dataclasses

    rig = face("head").rig
    assert 0.5 < rig.sphincter.upper_push < 1.0
    even = dataclasses.replace(rig, sphincter=dataclasses.replace(rig.sphincter, upper_push=1.0))
    for r, leads in ((rig, True), (even, False)):
        d = landmark_moves(r, orbicularis_oris=1.0)
        upper, lower = d["upper_lip_outer"][2], d["lower_lip_outer"][2]
        assert upper > 0.03 and lower > 0.03  # both forward, in units of W
        assert (lower > upper + 0.01) == leads, (upper, lower)
    # a rig file from before the share pushes both lips alike
    data = rig.to_json_dict()
    del data["muscles"]["orbicularis_oris"]["upper_push"]
    assert Rig.from_json_dict(data, rig.mesh).sphincter.upper_push == 1.0


def test_the_tissue_under_the_chin_stretches_down_and_the_lips_keep_the_papers_travel(tmp_path):
    """ICT's artists drop the skin under the chin as the jaw opens, where the bone's rotation
    alone swings it back into the throat (docs/face-model.md, "The jaw's soft tissue")."""
    import dataclasses

    rig = face("head").rig
    rotation_only = dataclasses.replace(rig, jaw=dataclasses.replace(rig.jaw, stretch=0.0))
    v = ControlVector(np.zeros(N_MUSCLES), 15.0)
    lm, w = rig.landmarks, rig.face_size
    q = (rig.rest_vertices - lm.points["chin"]) @ lm.frame.T / w  # from the chin: left, up, fwd
    under = ~rig.parts & (np.abs(q[:, 0]) < 0.3) & (q[:, 1] < -0.25) & (q[:, 1] > -0.6) & (q[:, 2] < -0.5)
    assert under.sum() > 20
    for r, drops in ((rig, True), (rotation_only, False)):
        d = (r.deform_frame(v) - r.rest_vertices)[under] @ lm.frame.T / w
        down, back = -d[:, 1].mean(), -d[:, 2].mean()
        assert (down > back) == drops, (down, back)
    # the lips, the teeth and everything above the chin move as before
    moved = rig.deform_frame(v)
    same = (q[:, 1] >= -rig.jaw.stretch_top / w) | rig.parts
    np.testing.assert_allclose(moved[same], rotation_only.deform_frame(v)[same], atol=1e-9)
    for name in ("lower_lip_inner", "lower_lip_outer"):
        i = lm.indices[name]
        np.testing.assert_allclose(moved[i], rotation_only.deform_frame(v)[i], atol=1e-9)
    # the same in a rig file, and a rig file from before the stretch keeps the rotation alone
    data = rig.to_json_dict()
    assert data["jaw"]["stretch"] == pytest.approx(0.75)
    for key in ("chin_below", "chin_behind", "stretch", "stretch_top", "stretch_bottom",
                "throat_start", "throat_end"):
        del data["jaw"][key]
    old = Rig.from_json_dict(data, rig.mesh)
    np.testing.assert_allclose(old.deform_frame(v), rotation_only.deform_frame(v), atol=1e-9)


@pytest.mark.parametrize("name", FACES)
def test_jaw_pivot_follows_face_proportions(name):
    rig = face(name).rig
    w = rig.face_size  # ~50 mm: the pivot is ~90-100 mm behind and ~30-45 mm above the lips
    lm = rig.landmarks
    lips = 0.5 * (lm.points["upper_lip_outer"] + lm.points["lower_lip_outer"])
    behind = (lips - rig.jaw.pivot) @ lm.forward
    above = (rig.jaw.pivot - lips) @ lm.up
    assert 1.7 * w < behind < 2.1 * w
    assert 0.55 * w < above < 0.95 * w
    np.testing.assert_allclose(rig.jaw.axis, np.cross(lm.up, lm.forward), atol=1e-12)
    # the cheeks blend between the lips: the corners follow the jaw part way
    w_corner = rig.jaw_weights[lm.indices["mouth_corner_left"]]
    assert 0.2 < w_corner < 0.9


# ------------------------------------------------------------------------ symmetry, frames


def _mirror_map(vertices: np.ndarray) -> np.ndarray:
    key = {tuple(np.round(v, 9)): i for i, v in enumerate(vertices)}
    mapping = np.empty(len(vertices), dtype=np.int64)
    for i, v in enumerate(vertices):
        mapping[i] = key[tuple(np.round(v * [-1, 1, 1], 9) + 0.0)]
    return mapping


def test_left_and_right_muscles_mirror_each_other():
    mesh = face_grid(2500)
    rig = Rig.fit(mesh)
    mirror = _mirror_map(np.where(np.abs(mesh.vertices) < 1e-12, 0.0, mesh.vertices))
    flip = np.array([-1.0, 1.0, 1.0])
    for name in MUSCLE_NAMES[1:]:
        if not name.endswith("_left"):
            continue
        left = rig.field(name)
        right = rig.field(name.replace("_left", "_right"))
        assert np.abs(left).max() > 0.05 * rig.face_size
        np.testing.assert_allclose(left, right[mirror] * flip, atol=1e-9, err_msg=name)
    oo = rig.field("orbicularis_oris")
    np.testing.assert_allclose(oo, oo[mirror] * flip, atol=1e-9)
    np.testing.assert_allclose(rig.jaw_weights, rig.jaw_weights[mirror], atol=1e-12)


def test_rig_follows_the_declared_face_frame():
    mesh = face_grid(1500)
    rot = trimesh.transformations.rotation_matrix(1.1, [0.2, 0.5, 1.0])[:3, :3]
    turned = Mesh(mesh.vertices @ rot.T * 3.0, mesh.faces, name="turned, scaled")
    lm = find_landmarks(turned, up=rot @ [0, 1, 0], forward=rot @ [0, 0, 1],
                        subject_left=rot @ [1, 0, 0])
    a, b = Rig.fit(mesh), Rig.fit(turned, lm)
    assert b.face_size == pytest.approx(3.0 * a.face_size)
    for ctl in ({"risorius_left": 1.0}, {"orbicularis_oris": 0.7}, {"jaw_angle": 12.0},
                {"levator_labii_superioris_right": 1.0, "depressor_anguli_oris_left": 0.5}):
        da = a.deform_frame(ControlVector.from_dict(ctl)) - mesh.vertices
        db = b.deform_frame(ControlVector.from_dict(ctl)) - turned.vertices
        np.testing.assert_allclose(db, 3.0 * da @ rot.T, atol=1e-7 * b.face_size)


def test_separate_parts_do_not_stretch():
    grid = face_grid(1500)
    tooth = trimesh.creation.box(extents=[2.0, 0.6, 0.5])
    low = tooth.vertices + [0.0, -0.7, -0.8]  # a lower tooth row behind the lips
    high = tooth.vertices + [0.0, 0.7, -0.8]
    n = grid.n_vertices
    mesh = Mesh(np.concatenate([grid.vertices, low, high]),
                np.concatenate([grid.faces, tooth.faces + n, tooth.faces + n + 8]), name="teeth")
    rig = Rig.fit(mesh, find_landmarks(mesh))
    low_i, high_i = np.arange(n, n + 8), np.arange(n + 8, n + 16)
    np.testing.assert_array_equal(rig.jaw_weights[low_i], 1.0)
    np.testing.assert_array_equal(rig.jaw_weights[high_i], 0.0)
    moved = rig.deform_frame(ControlVector(np.ones(N_MUSCLES), 0.0))
    np.testing.assert_array_equal(moved[n:], mesh.vertices[n:])


# ----------------------------------------------------------------------------- rig files


def test_rig_json_round_trip_and_edits(tmp_path):
    mesh = face_grid(1500)
    rig = Rig.fit(mesh)
    path = rig.save(tmp_path / "rig.json")
    back = Rig.load(path, mesh)
    assert back.to_json_dict() == rig.to_json_dict()
    v = ControlVector.from_dict({"risorius_left": 0.7, "orbicularis_oris": 0.3, "jaw_angle": 9})
    np.testing.assert_array_equal(back.deform_frame(v), rig.deform_frame(v))
    # an edited rig is used as edited
    data = json.loads(path.read_text())
    data["muscles"]["zygomaticus_major_left"]["strength"] *= 0.5
    data["jaw"]["pivot"][2] -= 1.0
    path.write_text(json.dumps(data))
    edited = Rig.load(path, mesh)
    np.testing.assert_allclose(edited.field("zygomaticus_major_left"),
                               0.5 * rig.field("zygomaticus_major_left"), atol=1e-12)
    assert edited.jaw.pivot[2] == pytest.approx(rig.jaw.pivot[2] - 1.0)


def _slit_gap(rig: Rig, vertices: np.ndarray) -> float:
    """Largest distance (mesh units) from an upper lip edge vertex to the lower lip edge."""
    from lipmotion.face.closure import lip_edges

    upper, lower = lip_edges(np.asarray(vertices, np.float64), rig.mesh.faces, rig.landmarks)
    return float(max(np.hypot(h - np.interp(x, lower[:, 0], lower[:, 1]),
                              z - np.interp(x, lower[:, 0], lower[:, 2])) for x, h, z in upper))


def test_a_mouth_open_at_rest_closes_on_p_b_m():
    """MediaPipe's canonical face has its lips 0.12 W apart at rest: the rig closes its rest, so
    a closure (jaw shut, every muscle relaxed) brings the lips together along the whole slit,
    and the jaw still opens them as far as before; heads whose lips meet keep their rest."""
    from lipmotion.face.closure import rest_gap
    from lipmotion.mapping.articulation import control_targets

    path = MESHES / "mediapipe_canonical_face_model_mouth_open.obj"
    if not path.exists():
        pytest.skip("../shared/meshes is not present")
    f = load_face(path)
    rig, w = f.rig, f.rig.face_size
    assert rest_gap(f.landmarks) > 0.1 and rig.rest_closure == 1.0
    assert _slit_gap(rig, rig.mesh.vertices) > 0.1 * w  # the mesh itself is open
    art = np.array([[0, 0, 0, 1, 0], [1, 0, 0, 0, 0], [0.5, 0.8, 0, 0.9, 0]], float)  # p/b/m, a, rounded b
    ctl = control_targets(art)
    track = ControlTrack(np.arange(3) / 30.0, ctl[:, :N_MUSCLES], ctl[:, N_MUSCLES], 0.1)
    gap = rig.mouth_track(track).lip_gap / w
    frames = rig.deform(track)
    assert gap[0] < 0.005 and _slit_gap(rig, frames[0].astype(np.float64)) < 0.01 * w
    assert gap[1] > 0.35  # an open vowel still opens (0.43 W; 0.54 W from the open rest before)
    assert gap[2] < 0.05  # a closure wins over opening and rounding
    # the skin away from the mouth stays, the closing is smooth and small
    moved = np.linalg.norm(rig.rest_offset, axis=1)
    assert moved.max() < 0.1 * w
    nose = f.landmarks.indices["nose_tip"]
    assert moved[nose] == 0.0
    # the rig file keeps it; a file without the key is a rig that does not close
    data = rig.to_json_dict()
    assert data["rest_closure"] == 1.0
    back = Rig.from_json_dict(json.loads(json.dumps(data)), f.mesh)
    np.testing.assert_array_equal(back.deform(track), frames)
    del data["rest_closure"]
    plain = Rig.from_json_dict(data, f.mesh)
    assert plain.rest_closure == 0.0
    np.testing.assert_array_equal(plain.deform_frame(ControlVector.rest()), f.mesh.vertices)
    with pytest.raises(LipmotionError, match="rest_closure"):
        Rig.from_json_dict(data | {"rest_closure": 2.0}, f.mesh)



def test_the_default_heads_lips_seal_along_the_slit():
    """ICT's lips are 0.016 W (0.8 mm) apart at rest, and its upper teeth showed through the
    slit on every p, b and m. Its lips run on into the mouth (no boundary loop at the lip
    edge), so the rig finds each lip's edge column by column and closes the rest along the
    whole slit; the jaw still opens it."""
    from lipmotion.face.closure import lip_edges

    ict = load_face()
    rig, w = ict.rig, ict.landmarks.mouth_width
    assert rig.rest_closure == 1.0

    def gaps(vertices):
        up, lo = lip_edges(np.asarray(vertices, np.float64), ict.mesh.faces, rig.landmarks, rig.side)
        # the lip edges column by column (the middle one is the landmarks', at their rest)
        inner = (np.abs(up[:, 0]) < 0.3 * w) & (np.abs(up[:, 0]) > 0.04 * w)
        return up[inner, 1] - np.interp(up[inner, 0], lo[:, 0], lo[:, 1])

    assert gaps(ict.mesh.vertices).max() > 0.008 * w  # the mesh itself: open across the slit
    assert gaps(rig.rest_vertices).max() < 0.002 * w  # the rest, a p/b/m: shut
    moved = np.linalg.norm(rig.rest_offset, axis=1)
    assert moved.max() < 0.03 * w and moved[ict.landmarks.indices["nose_tip"]] == 0.0
    track = ControlTrack(np.arange(2) / 30.0, np.zeros((2, N_MUSCLES)), np.array([0.0, 10.0]), 0.1)
    gap = rig.mouth_track(track).lip_gap / rig.face_size
    assert gap[0] < 0.002 and gap[1] > 0.15


def test_the_procedural_heads_rest_closes_without_folds():
    """The procedural head's lips are 0.015 W apart at rest and close too. Two of its columns
    hold no true lip edge (vertices of the lip's face, 0.03-0.07 W off the slit): those columns
    are dropped, so the closing moves only the lips, by less than 0.01 W (0.07 W before)."""
    f = load_face("procedural")
    rig, w = f.rig, f.landmarks.mouth_width
    assert rig.rest_closure == 1.0
    assert np.linalg.norm(rig.rest_offset, axis=1).max() < 0.01 * w
    rest = ControlTrack(np.zeros(1), np.zeros((1, N_MUSCLES)), np.zeros(1), 0.01)
    assert rig.mouth_track(rest).lip_gap[0] < 0.002 * rig.face_size


def _broken(data: dict, path: list, value=None, delete=False) -> dict:
    d = json.loads(json.dumps(data))
    node = d
    for key in path[:-1]:
        node = node[key]
    if delete:
        del node[path[-1]]
    else:
        node[path[-1]] = value
    return d


@pytest.mark.parametrize(
    "path, value, delete, message",
    [
        (["muscles", "risorius_left"], None, True, "muscles.risorius_left\" is missing"),
        (["jaw", "pivot"], None, True, "jaw.pivot\" is missing"),
        (["muscles", "risorius_left", "start_radius"], "big", False, "start_radius: input should be a valid number"),
        (["muscles", "orbicularis_oris", "semi_x"], -1.0, False, "semi_x: input should be greater than 0"),
        (["muscles", "risorius_left", "insertion"], [1, 2], False, "insertion: list should have at least 3"),
        (["jaw", "axis"], [0, 0, 0], False, "non-zero"),
        (["lip_split", "band"], float("nan"), False, "finite"),
        (["jaw", "reach_end"], float("inf"), False, "finite"),
        (["muscles", "depressor_anguli_oris_right", "end_radius"], 0.01, False, "exceed"),
        (["muscles", "zygomaticus_major_left", "side"], "middle", False, "side"),
        (["mesh", "n_vertices"], 12, False, "12 vertices"),
        (["format"], "something", False, "not a lipmotion rig"),
        (["landmarks", "landmarks", "chin"], 10**7, False, "chin"),
        (["muscles"], [], False, "muscles: must be a JSON object"),
        (["muscles", "risorius_left", "strength"], 1e300, False, "strength 1e\\+300 is more than 10 face"),
        (["muscles", "orbicularis_oris", "protrusion"], -1e6, False, "protrusion: input should be greater"),
        (["landmarks", "landmarks", "chin"], [1e308, 0, 0], False, "'chin' must be a vertex index"),
        (["landmarks", "landmarks", "chin"], 10**400, False, "'chin' must be a vertex index"),
        (["skin_coupling"], -1.0, False, "skin_coupling\" must be in \\[0, 2 face sizes"),
        (["skin_coupling"], 1e9, False, "skin_coupling\" must be in \\[0, 2 face sizes"),
        (["skin_coupling"], "far", False, "skin_coupling\" must be a number"),
    ],
)
def test_broken_rig_files_get_clear_errors(tmp_path, path, value, delete, message):
    mesh = face_grid(800)
    data = Rig.fit(mesh).to_json_dict()
    file = tmp_path / "rig.json"
    file.write_text(json.dumps(_broken(data, path, value, delete)))
    with pytest.raises(LipmotionError, match=message) as info:
        Rig.load(file, mesh)
    assert str(file) in str(info.value) and "\n" not in str(info.value)


def test_rig_file_that_is_not_json_or_missing(tmp_path):
    mesh = face_grid(800)
    bad = tmp_path / "rig.json"
    bad.write_text("{not json")
    with pytest.raises(LipmotionError, match="not valid JSON"):
        Rig.load(bad, mesh)
    with pytest.raises(LipmotionError, match="no such rig file"):
        Rig.load(tmp_path / "none.json", mesh)


def test_bad_controls_are_refused():
    rig = face("grid").rig
    with pytest.raises(LipmotionError, match="nan"):
        rig.deform_arrays(np.full((2, N_MUSCLES), np.nan), np.zeros(2))
    with pytest.raises(LipmotionError, match="contractions"):
        rig.deform_arrays(np.zeros((2, 5)), np.zeros(2))


# ------------------------------------------------------------------------------ faces, CLI


@pytest.mark.skipif(not MESHES.is_dir(), reason="shared meshes not present")
def test_load_face_finds_the_landmarks_beside_the_mesh_and_takes_a_rig(tmp_path):
    mesh_path = MESHES / "mediapipe_canonical_face_model_mouth_open.obj"
    f = load_face(mesh_path)
    assert landmarks_beside(mesh_path).is_file()
    given = load_landmarks(landmarks_beside(mesh_path), f.mesh)
    assert f.landmarks.indices == given.indices
    f.rig.save(tmp_path / "rig.json")
    again = load_face(mesh_path, rig_path=tmp_path / "rig.json")
    assert again.rig.to_json_dict() == f.rig.to_json_dict()
    # a copy of the mesh without its landmark file: landmarks found on the mouth
    copy = save_mesh(f.mesh, tmp_path / "copy.obj")
    found = load_face(copy)
    assert found.landmarks.indices["upper_lip_inner"] == given.indices["upper_lip_inner"]
    # explicit landmarks win, given as points
    lm = tmp_path / "points.json"
    lm.write_text(json.dumps({"landmarks": {n: given.points[n].tolist() for n in LANDMARK_NAMES}}))
    assert load_face(copy, lm).landmarks.indices == given.indices


def test_default_face_is_the_built_in_head_and_cached():
    a, b = load_face(), load_face()
    assert a is b
    assert isinstance(a.landmarks, Landmarks) and a.rig.mesh is a.mesh


def test_rig_command_writes_a_rig_and_reports(tmp_path, capsys):
    mesh = face_grid(1200)
    mesh_path = save_mesh(mesh, tmp_path / "face.obj")
    out = tmp_path / "rig.json"
    assert cli_main(["rig", str(mesh_path), "-o", str(out)]) == 0
    text = capsys.readouterr().out
    assert "mouth width" in text and str(out) in text and len(text.strip().splitlines()) <= 2
    rig = Rig.load(out, load_mesh(mesh_path))
    assert rig.face_size == pytest.approx(Rig.fit(load_mesh(mesh_path)).face_size)
    assert cli_main(["rig", str(tmp_path / "nothere.obj"), "-o", str(out)]) == 1
    assert "no such mesh file" in capsys.readouterr().err


def test_rig_scales_with_the_face():
    small = face_grid(1200, mouth_width=5.0, lip_gap=0.3)
    big = face_grid(1200, mouth_width=50.0, lip_gap=3.0)
    a, b = Rig.fit(small), Rig.fit(big)
    v = ControlVector.from_dict({"zygomaticus_major_left": 1.0, "jaw_angle": 10.0})
    np.testing.assert_allclose(b.deform_frame(v) - big.vertices,
                               10.0 * (a.deform_frame(v) - small.vertices), atol=1e-9)
    assert b.face_size == pytest.approx(10.0 * a.face_size)
    assert math.isclose(b.max_displacement["orbicularis_oris"],
                        10 * a.max_displacement["orbicularis_oris"], rel_tol=1e-9)


def test_skin_sheet_spreads_each_muscle_beyond_its_zone_and_keeps_the_slit():
    """face/skin.py: the relaxed field is linear, reaches skin the plain zone leaves still,
    hardly depends on the tessellation, and does not cross the mouth slit."""
    from lipmotion.face import skin

    mesh = face_grid(3000)
    rig = Rig.fit(mesh)
    plain = dataclasses.replace(rig, skin_coupling=0.0)
    assert rig.skin_coupling == pytest.approx(0.15 * rig.face_size)
    for name in ("zygomaticus_major_left", "depressor_labii_inferioris_left"):
        a, b = plain.field(name), rig.field(name)
        moved_a, moved_b = np.linalg.norm(a, axis=1) > 0, np.linalg.norm(b, axis=1) > 0
        assert moved_b.sum() > 1.3 * moved_a.sum()  # the sheet drags the skin around the zone
        assert 0.5 < np.linalg.norm(b) / np.linalg.norm(a) < 1.0  # spread, not amplified
    # linear: twice the field relaxes to twice the result
    f = np.stack([plain.field("risorius_left")])
    one = skin.couple(f, mesh.vertices, mesh.faces, ~rig.parts, 0.5)
    np.testing.assert_allclose(skin.couple(2 * f, mesh.vertices, mesh.faces, ~rig.parts, 0.5),
                               2 * one, atol=1e-12)
    np.testing.assert_array_equal(skin.couple(f, mesh.vertices, mesh.faces, ~rig.parts, 0.0), f)
    # the same face twice as densely tessellated relaxes to nearly the same field
    fine = face_grid(12000)
    fine_rig = Rig.fit(fine)
    lm = rig.landmarks.indices
    for name in ("zygomaticus_major_left", "risorius_left"):
        coarse_d = rig.field(name)[lm["mouth_corner_left"]]
        fine_d = fine_rig.field(name)[fine_rig.landmarks.indices["mouth_corner_left"]]
        assert np.linalg.norm(coarse_d - fine_d) < 0.1 * np.linalg.norm(coarse_d)
    # a lower-lip muscle leaves the upper lip where it was
    d = rig.field("depressor_labii_inferioris_left")
    assert np.linalg.norm(d[lm["upper_lip_inner"]]) < 0.05 * np.linalg.norm(d[lm["lower_lip_inner"]])


def test_skin_sheet_is_cut_where_lips_modelled_joined_would_join_it():
    """Triangles that bridge the upper and the lower lip between the corners (a mesh modelled
    with its lips joined) are left out of the sheet; the mesh's own triangles all stay."""
    from lipmotion.face.rig import _cut_at_slit

    mesh = face_grid(3000)
    rig = Rig.fit(mesh)
    lm = rig.landmarks
    stomion = 0.5 * (lm.points["upper_lip_inner"] + lm.points["lower_lip_inner"])
    q = (mesh.vertices - stomion) @ lm.frame.T
    half = 0.5 * lm.mouth_width
    edge = np.abs(q[:, 1]) < 0.1 * half
    upper = np.flatnonzero(edge & (rig.lower < 0.5) & (np.abs(q[:, 0]) < 0.8 * half))
    lower = np.flatnonzero(edge & (rig.lower > 0.5) & (np.abs(q[:, 0]) < 0.8 * half))
    # join each upper-lip edge vertex to its nearest lower-lip one and the next
    bridges = []
    for u in upper:
        near = lower[np.argsort(np.abs(q[lower, 0] - q[u, 0]))[:2]]
        bridges.append([u, near[0], near[1]])
    assert len(bridges) >= 4
    faces = np.concatenate([mesh.faces, np.array(bridges)])
    kept = _cut_at_slit(mesh.vertices, faces, rig.lower, rig.split, rig.face_size)
    assert len(kept) == len(mesh.faces) and np.array_equal(kept, mesh.faces)


def test_skin_sheet_moves_the_copies_of_a_seam_together():
    """A mesh split along a seam (duplicated vertices, as UV seams of OBJ files are) relaxes
    as the same sheet: each copy moves as its twin, and as the unsplit mesh does."""
    mesh = face_grid(3000)
    rig = Rig.fit(mesh)
    x = mesh.vertices[:, 0]
    column = np.unique(np.round(x, 9))
    seam_x = column[np.argmin(np.abs(column - 0.3 * rig.face_size))]
    # a seam from above the mouth corner up: the mesh stays one piece below it
    seam = np.flatnonzero(np.isclose(x, seam_x) & (mesh.vertices[:, 1] > 0.1 * rig.face_size))
    copy_of = {int(v): mesh.n_vertices + i for i, v in enumerate(seam)}
    faces = mesh.faces.copy()
    right = mesh.vertices[faces].mean(axis=1)[:, 0] > seam_x
    for f in np.flatnonzero(right):
        faces[f] = [copy_of.get(int(v), int(v)) for v in faces[f]]
    split = Mesh(np.concatenate([mesh.vertices, mesh.vertices[seam]]), faces, name="split grid")
    lm = rig.landmarks
    split_rig = Rig.fit(split, Landmarks.from_values(split, dict(lm.indices), lm.up, lm.forward,
                                                     lm.subject_left))
    twins = np.array(list(copy_of.values()))
    for name in ("zygomaticus_major_left", "risorius_left", "orbicularis_oris"):
        d = split_rig.field(name)
        np.testing.assert_allclose(d[twins], d[seam], atol=1e-9 * rig.face_size)
        np.testing.assert_allclose(d[: mesh.n_vertices], rig.field(name), atol=1e-6 * rig.face_size)


@pytest.mark.skipif(not (MESHES / "ict" / "ict_expressions.npz").is_file(), reason="needs ICT")
def test_fit_face_rig_tool_prints_constants_to_paste(capsys):
    """tools/fit_face_rig.py (how the rig's constants were fitted) runs and prints literals."""
    import fit_face_rig

    assert fit_face_rig.main(["--ict", str(MESHES / "ict"), "--sphincter", "--evaluations", "2"]) == 0
    out = capsys.readouterr().out
    assert "_SPHINCTER = {" in out and "'pull':" in out
    assert fit_face_rig.main(["--ict", str(MESHES / "ict")]) == 2  # nothing asked for
