"""The default face (the bundled ICT head): parts, materials, framing, views, life in the outputs.

Named to run after test_live_window: a process that made an EGL context before opening a GLX
window is ended by Mesa (exit 1, no report), so the window tests run before any renderer.
"""

from __future__ import annotations

import json
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from lipmotion.controls import N_MUSCLES, ControlTrack, ControlVector
from lipmotion.face.life import LifeApplier, LifeTrack, life_track
from lipmotion.face.normals import VertexNormals
from lipmotion.face.rig import builtin_face, load_face
from lipmotion.render import materials
from lipmotion.render.gl import Renderer
from lipmotion.render.options import RenderOptions

SIZE = (160, 120)
ICT = Path(__file__).resolve().parents[2] / "shared" / "meshes" / "ict"


def test_the_default_face_is_the_ict_head_with_its_parts():
    face = load_face()
    assert face.mesh.name == "ICT FaceKit head"
    names = set(face.mesh.part_names)
    assert {"skin", "teeth_upper", "teeth_lower", "gums_lower", "eyes", "eyelashes",
            "mouth_socket"} <= names
    # the see-through shells are not in the bundle; 32 teeth are, 16 shells in each row
    from lipmotion.face.mesh import vertex_components

    components = vertex_components(face.mesh.faces, face.mesh.n_vertices)
    for row in ("teeth_upper", "teeth_lower"):
        assert np.unique(components[face.mesh.part(row)]).size == 16
    # painted: lips redder than the skin beside them, eyes with a dark pupil, gloss on the eyes
    lm = face.landmarks.indices
    skin = face.mesh.vertex_colors[face.mesh.part("skin")].mean(axis=0)
    mid = 0.5 * (face.mesh.vertices[lm["upper_lip_outer"]] + face.mesh.vertices[lm["upper_lip_inner"]])
    lip = face.mesh.vertex_colors[np.argmin(np.linalg.norm(face.mesh.vertices - mid, axis=1))]
    assert lip[0] / lip[1] > 1.5 * skin[0] / skin[1]
    eyes = face.mesh.vertex_colors[face.mesh.part("eyes")]
    assert eyes.sum(axis=1).min() < 0.05 and eyes.sum(axis=1).max() > 1.5
    assert face.mesh.vertex_gloss[face.mesh.part("eyes")].min() == 1.0
    assert "procedural" in str(builtin_face("procedural").mesh.name) or builtin_face(
        "procedural").mesh.n_vertices != face.mesh.n_vertices


def test_the_default_head_has_eyebrows_above_its_eyes():
    """Painted along Multi-PIE points 17-26: dark and matte just below each brow point, skin
    1.5 cm above it and between the brows, on both sides alike."""
    from lipmotion.face.ict import _bundle

    face = load_face()
    v, colors, gloss = face.mesh.vertices, face.mesh.vertex_colors, face.mesh.vertex_gloss
    skin = colors[face.mesh.part("skin")].mean(axis=0)

    def at(p):
        return int(np.argmin(np.linalg.norm(v - p, axis=1)))

    brows = v[_bundle()["brows"]]
    for points in (brows[:5], brows[5:]):
        mid = at(points[2] - [0.0, 0.26, 0.0])
        assert colors[mid].sum() < 0.3 * skin.sum() and gloss[mid] < 0.05
        assert colors[at(points[2] + [0.0, 1.5, 0.0])].sum() > 0.8 * skin.sum()
    assert colors[at(0.5 * (brows[4] + brows[5]))].sum() > 0.8 * skin.sum()  # the glabella


def test_lower_teeth_gums_and_tongue_ride_the_jaw_upper_teeth_stay():
    face = load_face()
    v = face.rig.deform_frame(ControlVector(np.zeros(N_MUSCLES), 15.0))
    moved = np.linalg.norm(v - face.mesh.vertices, axis=1)
    for name in ("teeth_lower", "gums_lower"):
        assert moved[face.mesh.part(name)].min() > 0.1, name
    for name in ("teeth_upper", "gums_upper", "eyes"):
        assert moved[face.mesh.part(name)].max() == 0.0, name
    # rigidly: distances within the lower teeth are kept
    lower = face.mesh.part("teeth_lower")
    a, b = lower[0], lower[-1]
    assert np.linalg.norm(v[a] - v[b]) == pytest.approx(
        np.linalg.norm(face.mesh.vertices[a] - face.mesh.vertices[b]), rel=1e-9)


def test_rounding_pushes_the_lips_forward_4_mm_with_the_jaw_open():
    face = load_face()
    lm = face.landmarks
    idx = [lm.indices["upper_lip_outer"], lm.indices["lower_lip_outer"]]
    c = np.zeros(N_MUSCLES)
    c[0] = 1.0
    v = face.rig.deform_frame(ControlVector(c, 8.0))
    ahead = (v[idx] - face.mesh.vertices[idx]) @ lm.forward
    assert ahead.mean() * 10.0 >= 4.0  # cm -> mm


@pytest.mark.parametrize("size", [(160, 120), (192, 108)])
@pytest.mark.parametrize("view", ["front", "three-quarter", "profile"])
def test_the_whole_head_is_in_view(size, view):
    face = load_face()
    with Renderer(face.mesh, face.landmarks, size,
                  RenderOptions(view=view, antialias="none", occlusion=False)) as r:
        img = r.render()
        bg = np.round(np.asarray(r.background) * 255).astype(int)
        face_px = np.any(np.abs(img.astype(int) - bg) > 2, axis=2)
        # the crown and the sides of the head leave background above and beside them
        assert not face_px[0].any() and not face_px[:, 0].any() and not face_px[:, -1].any()
        top = face.mesh.vertices[np.argmax(face.mesh.vertices[:, 1])]
        y = r.project(top[None])[0, 1]
        assert 0 < y < 0.2 * size[1]


def test_partial_normals_equal_the_full_ones():
    face = load_face()
    n = VertexNormals(face.mesh.faces, face.mesh.n_vertices)
    t = np.arange(5) / 30.0
    c = np.linspace(0, 0.6, 5)[:, None] * np.ones((5, N_MUSCLES))
    v = face.rig.deform(ControlTrack(t, c, np.linspace(0, 12, 5), 0.2))
    np.testing.assert_array_equal(n.partial(v, face.mesh.vertices), n(v))  # to the bit
    np.testing.assert_array_equal(n.partial(v[2:3], face.mesh.vertices)[0], n(v[2]))
    np.testing.assert_array_equal(n.partial(v[2:3], face.mesh.vertices)[0], n(v[2]))  # cached subset


def test_the_eyes_have_a_cornea_and_a_catchlight():
    """The iris is shaded as a cornea's dome (normals away from a centre that turns with the
    eyeball), so the key light leaves a small bright catchlight on each iris; without the
    dome, the flat painted iris has none."""
    from lipmotion.face.ict import IRIS_DEG

    face = load_face()
    v = face.mesh.vertices
    assert len(face.mesh.corneas) == 2
    normals = VertexNormals(face.mesh.faces, face.mesh.n_vertices, face.mesh.corneas)
    plain = VertexNormals(face.mesh.faces, face.mesh.n_vertices)
    for c in face.mesh.corneas:
        assert set(c.vertices) <= set(face.mesh.part("eyes")) and len(c.vertices) > 200
        n = normals(v)[c.vertices]
        # a dome: the normals fan out from the axis up to about the limbus' tilt and beyond
        tilt = np.degrees(np.arccos(np.clip(n[:, 2], -1, 1)))
        assert tilt.min() < 10 and IRIS_DEG < tilt.max() < 70
        assert np.abs(n - plain(v)[c.vertices]).max() > 0.3
    # the dome turns with the eyeball: the gaze's rotation rotates its normals with it
    applier = LifeApplier(face)
    look = LifeTrack(np.zeros(1), np.zeros(1), np.zeros(1), np.zeros(1), np.zeros(1),
                     np.zeros(1), np.full(1, 4.0), np.zeros(1))
    turned = applier.apply(v.astype(np.float32)[None].copy(), look)[0]
    c = face.mesh.corneas[0]
    t = np.radians(4.0)
    rot = np.array([[np.cos(t), 0, np.sin(t)], [0, 1, 0], [-np.sin(t), 0, np.cos(t)]])
    assert np.allclose(normals(turned)[c.vertices], normals(v)[c.vertices] @ rot.T, atol=2e-3)
    assert np.array_equal(normals.partial(turned[None], v)[0], normals(turned))

    def iris_peak(mesh) -> float:
        """The brightest pixel within the subject's right iris (13 px across), in a close-up
        centred on it."""
        with Renderer(mesh, face.landmarks, (160, 120), RenderOptions(zoom=6.0)) as r:
            eye = v[face.mesh.corneas[1].vertices].mean(axis=0)
            cam = r.camera
            r.camera = replace(cam, eye=cam.eye + eye - cam.target, target=eye)
            img = r.render(v).astype(float).sum(axis=2)
        yy, xx = np.mgrid[:120, :160]
        return float(img[(yy - 60) ** 2 + (xx - 80) ** 2 <= 81].max())

    with_dome, without = iris_peak(face.mesh), iris_peak(replace(face.mesh, corneas=()))
    assert with_dome > 650 and without < 470, (with_dome, without)  # of 765: near white


def test_the_pupil_is_black_from_the_side_too():
    """Through the hole at the centre of ICT's inner eyeball, a three-quarter view sees the
    ball's inner layer: it is painted as the inside of the eye, not lit sclera (a dark red
    spot in the pupil before)."""
    from lipmotion.face.ict import _eye_axis, _sphere_centre

    face = load_face()
    v = face.mesh.vertices
    eyes = face.mesh.part("eyes")
    right = eyes[v[eyes, 0] < 0]
    centre = _sphere_centre(v[right])
    with Renderer(face.mesh, face.landmarks, (240, 180),
                  RenderOptions(view="three-quarter", zoom=9.0)) as r:
        cam = r.camera
        r.camera = replace(cam, eye=cam.eye + centre - cam.target, target=centre)
        img = r.render(v).astype(float)
        pupil = centre + 1.4 * _eye_axis(v[right])
        clip = r.camera.projection_matrix(240 / 180) @ r.camera.view_matrix() @ np.append(pupil, 1)
        x, y = ((clip[:2] / clip[3]) * [0.5, -0.5] + 0.5) * [240, 180]
    patch = img[int(y) - 3: int(y) + 4, int(x) - 3: int(x) + 4]
    assert patch.max() < 40, patch.max(axis=(0, 1))  # black, not (58, 7, 8)


def test_a_rigid_head_motion_redraws_as_a_full_render():
    face = load_face()
    life = LifeTrack(np.zeros(2), np.zeros(2), np.zeros(2), np.array([0.0, 3.0]), np.array([0.0, 1.0]),
                     np.zeros(2))
    models = LifeApplier(face).model_matrices(life)
    v = face.mesh.vertices
    opts = RenderOptions(antialias="fxaa", occlusion=False)
    with Renderer(face.mesh, face.landmarks, SIZE, opts) as fast:
        a = list(fast.render_many([np.stack([v, v, v])], np.stack([models[0], models[1], models[0]])))
    with Renderer(face.mesh, face.landmarks, SIZE, replace(opts, incremental=False)) as full:
        b = list(full.render_many([np.stack([v, v, v])], np.stack([models[0], models[1], models[0]])))
    for k in range(3):
        assert np.array_equal(a[k], b[k]), k
    assert not np.array_equal(a[0], a[1]) and np.array_equal(a[0], a[2])  # it turned and came back


def test_back_faces_are_culled_part_by_part():
    """The eyelash cards show their back faces, so they keep them; every other part is drawn
    culled, and the picture differs from drawing every back face only where a back face was
    the nearest surface (a few silhouette pixels, within the tolerance)."""
    from lipmotion.render.gl import CULL_TOLERANCE

    face = load_face()
    mesh = face.mesh
    jaw = ControlTrack(np.zeros(1), np.zeros((1, N_MUSCLES)), np.array([14.0]), 0.0)
    poses = [mesh.vertices, face.rig.deform(jaw)[0]]
    size = (320, 240)
    images = {}
    for cull in (None, False, True):  # one renderer at a time: each has its own GL context
        opts = RenderOptions(antialias="none", occlusion=False, cull_back_faces=cull)
        with Renderer(mesh, face.landmarks, size, opts, probe_vertices=poses[1:]) as r:
            images[cull] = [r.render(v) for v in poses]
            if cull is None:
                lashes = mesh.part_labels[r._faces[:, 0]] == mesh.part_names.index("eyelashes")
                assert 0 < r.n_culled_faces < mesh.n_faces and not r.cull_back_faces
                assert not lashes[:r.n_culled_faces].any() and lashes[r.n_culled_faces:].all()
    pixels = size[0] * size[1]
    for k in range(len(poses)):
        changed = np.count_nonzero(np.any(images[None][k] != images[False][k], axis=2))
        assert changed <= CULL_TOLERANCE * pixels * len(mesh.part_names), k
        lost = np.count_nonzero(np.any(images[True][k] != images[False][k], axis=2))
        assert lost > 0.0005 * pixels, k  # culling the (short) lash cards too would show


def test_arkit_csv_carries_blinks_gaze_and_head_rotation(tmp_path):
    from lipmotion.export import export
    from lipmotion.result import LipSyncResult

    t = np.arange(1001) / 100.0
    jaw = 6.0 * (1 + np.sin(2 * np.pi * 4.0 * t))
    track = ControlTrack(t, np.zeros((t.size, N_MUSCLES)), jaw, 10.0)
    result = LipSyncResult(track, life=life_track(track, seed=0))
    out = export(result, tmp_path / "face.arkit.csv")
    rows = [line.split(",") for line in out.read_text().splitlines()]
    header = rows[0]
    values = np.array([[float(x) for x in r[2:]] for r in rows[1:]])
    col = {n: i - 2 for i, n in enumerate(header)}
    assert values[:, col["EyeBlinkLeft"]].max() > 0.9 and values[:, col["EyeBlinkRight"]].max() > 0.9
    assert 0.005 < np.abs(values[:, col["HeadPitch"]]).max() < np.radians(3.01)
    assert np.abs(values[:, col["HeadYaw"]]).max() > 0.001
    # the gaze: both eyes' yaw and pitch, and ARKit's eye shapes from them (1 = 30 degrees)
    life = result.life.at(np.arange(values.shape[0]) / 60.0)
    for eye in ("LeftEye", "RightEye"):
        np.testing.assert_allclose(values[:, col[eye + "Yaw"]], np.radians(life.gaze_yaw), atol=2e-3)
        np.testing.assert_allclose(values[:, col[eye + "Pitch"]], np.radians(life.gaze_pitch), atol=2e-3)
        assert np.all(values[:, col[eye + "Roll"]] == 0)
    assert np.abs(values[:, col["LeftEyeYaw"]]).max() > np.radians(1.0)
    np.testing.assert_allclose(values[:, col["EyeLookOutLeft"]], np.clip(life.gaze_yaw / 30, 0, 1), atol=2e-3)
    np.testing.assert_allclose(values[:, col["EyeLookInLeft"]], np.clip(-life.gaze_yaw / 30, 0, 1), atol=2e-3)
    np.testing.assert_allclose(values[:, col["EyeLookDownRight"]], np.clip(life.gaze_pitch / 30, 0, 1), atol=2e-3)
    still = export(LipSyncResult(track), tmp_path / "still.arkit.csv").read_text().splitlines()
    assert all(float(x) == 0.0 for x in still[5].split(",")[2:][-9:])


def test_gltf_has_blink_and_gaze_targets_and_a_head_rotation(tmp_path):
    from lipmotion.export.gltf import export_gltf

    from .test_export_gltf import parse_glb

    face = load_face()
    t = np.arange(301) / 30.0
    track = ControlTrack(t, np.zeros((t.size, N_MUSCLES)), 6.0 * (1 + np.sin(8 * t)), 10.0)
    out = tmp_path / "a.glb"
    export_gltf(face.rig, track, out, face, life_track(track, seed=0))
    doc, blob = parse_glb(out.read_bytes())
    names = doc["meshes"][0]["extras"]["targetNames"]
    assert names[-6:] == ["eyeBlink_L", "eyeBlink_R", "eyesLookLeft", "eyesLookRight",
                          "eyesLookUp", "eyesLookDown"]
    weights_acc = doc["accessors"][doc["animations"][0]["samplers"][0]["output"]]
    view = doc["bufferViews"][weights_acc["bufferView"]]
    w = np.frombuffer(blob, np.float32, weights_acc["count"], view["byteOffset"]).reshape(t.size, -1)
    gaze = w[:, -4:]
    assert gaze.min() >= 0.0 and 0.05 < gaze.max() <= 0.4  # within 4 degrees of a 10-degree shape
    assert np.all(gaze[:, 0] * gaze[:, 1] == 0) and np.all(gaze[:, 2] * gaze[:, 3] == 0)
    channels = doc["animations"][0]["channels"]
    assert {c["target"]["path"] for c in channels} == {"weights", "rotation"}
    acc = doc["accessors"][doc["animations"][0]["samplers"][1]["output"]]
    assert acc["type"] == "VEC4" and acc["count"] == t.size
    view = doc["bufferViews"][acc["bufferView"]]
    rot = np.frombuffer(blob, np.float32, acc["count"] * 4, view["byteOffset"]).reshape(-1, 4)
    assert np.allclose(np.linalg.norm(rot, axis=1), 1.0, atol=1e-5)
    assert rot[:, 3].min() < 0.99999  # it turns


def test_stl_round_trip_keeps_the_landmarks_and_the_lips(tmp_path):
    out = tmp_path / "head.stl"
    proc = subprocess.run([sys.executable, "-m", "lipmotion", "head", "-o", str(out),
                           "--resolution", "2000"], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    lm = json.loads(out.with_name("head.landmarks.json").read_text())["landmarks"]
    assert all(isinstance(v, list) and len(v) == 3 for v in lm.values())
    face = load_face(out)
    assert np.linalg.norm(face.landmarks.points["chin"] - np.asarray(lm["chin"])) < 0.05
    m = face.rig.mouth_track(ControlTrack(np.zeros(1), np.zeros((1, N_MUSCLES)), np.full(1, 12.0), 0.0))
    assert m.lip_gap_norm[0] > 0.1  # the jaw opens the mouth


def test_deformation_chunks_fit_a_memory_budget():
    from lipmotion.render.video import chunk_frames

    assert chunk_frames(25_000) == 16
    assert chunk_frames(200_000) == 2
    assert chunk_frames(5_000_000) == chunk_frames(50_000_000) == 1


def test_procedural_head_still_drives(tmp_path):
    out = tmp_path / "p.png"
    proc = subprocess.run([sys.executable, "-m", "lipmotion", "pose", "--mesh", "procedural",
                           "--set", "jaw_angle=10", "--size", "160x120", "-o", str(out)],
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    assert out.stat().st_size > 1000


def test_the_default_head_has_a_short_haircut_painted_on():
    """The scan has no hair: a short cut is painted on the scalp, dark and matte on the crown
    and the back of the head, skin on the forehead, the ears and the neck."""
    face = load_face()
    v, colors, gloss = face.mesh.vertices, face.mesh.vertex_colors, face.mesh.vertex_gloss
    skin = face.mesh.part("skin")
    tone = colors[skin].mean(axis=0).sum()

    def at(p):
        return skin[np.argmin(np.linalg.norm(v[skin] - np.asarray(p), axis=1))]

    top = int(skin[np.argmax(v[skin, 1])])
    back = at([0.0, 8.0, -9.0])
    forehead = at([0.0, 9.0, 12.0])
    ear = skin[np.argmax(np.abs(v[skin, 0]) * (np.abs(v[skin, 1] - 2.0) < 1.0))]
    neck = at([0.0, -12.0, 5.0])
    for k in (top, back):
        assert colors[k].sum() < 0.4 * tone and gloss[k] < 0.06, v[k]
    for k in (forehead, ear, neck):
        assert colors[k].sum() > 0.8 * tone, v[k]


def test_the_default_heads_quads_are_split_along_their_flatter_diagonal():
    """Every quad of ICT's OBJ (but the re-meshed teeth and gums') is two triangles of the
    bundle, split along the diagonal whose triangles are nearer coplanar; a fixed split drew the
    crease below the lower lip as a zigzag (about half of the quads take the other diagonal)."""
    obj = ICT / "ict_neutral.obj"
    if not obj.is_file():
        pytest.skip(f"{obj} is not there")
    face = load_face()
    src_v, quads = [], []
    for line in obj.read_text().splitlines():
        if line.startswith("v "):
            src_v.append([float(x) for x in line.split()[1:4]])
        elif line.startswith("f ") and len(line.split()) == 5:
            quads.append([int(t.split("/")[0]) - 1 for t in line.split()[1:]])
    src_v, quads = np.asarray(src_v), np.asarray(quads)
    # the bundle keeps whole parts of the source, its vertices in order, the re-meshed ones after
    from make_ict_head import PART_NAMES, REMESHED_PARTS, _read_obj, source_labels

    labels = source_labels(obj.parent, *_read_obj(obj))
    remeshed = [PART_NAMES.index(n) for group in REMESHED_PARTS for n in group]
    keep = (labels >= 0) & ~np.isin(labels, remeshed)
    assert np.array_equal(face.mesh.part_labels[: keep.sum()], labels[keep])
    assert not np.isin(face.mesh.part_labels[keep.sum():], remeshed, invert=True).any()
    to_bundle = np.where(keep, np.cumsum(keep) - 1, -1)
    kept = quads[np.all(to_bundle[quads] >= 0, axis=1)]
    lashes = face.mesh.part_labels == face.mesh.part_names.index("eyelashes")
    kept = kept[~np.all(lashes[to_bundle[kept]], axis=1)]  # their tails are left out
    assert len(kept) > 15000  # 15,630 of them
    triangles = {tuple(sorted(t)) for t in face.mesh.faces.tolist()}

    def unit_normal(i, j, k):
        n = np.cross(src_v[j] - src_v[i], src_v[k] - src_v[i])
        return n / np.linalg.norm(n, axis=1, keepdims=True)

    a, b, c, d = kept.T
    flat_ac = np.sum(unit_normal(a, b, c) * unit_normal(a, c, d), axis=1)
    flat_bd = np.sum(unit_normal(a, b, d) * unit_normal(b, c, d), axis=1)
    m = to_bundle
    has_ac = np.array([tuple(sorted((m[q[0]], m[q[1]], m[q[2]]))) in triangles
                       and tuple(sorted((m[q[0]], m[q[2]], m[q[3]]))) in triangles for q in kept])
    has_bd = np.array([tuple(sorted((m[q[0]], m[q[1]], m[q[3]]))) in triangles
                       and tuple(sorted((m[q[1]], m[q[2]], m[q[3]]))) in triangles for q in kept])
    assert np.all(has_ac | has_bd)
    decided = np.abs(flat_ac - flat_bd) > 1e-9  # a flat quad may be split either way
    assert np.all(np.where(has_ac, flat_ac >= flat_bd, flat_bd >= flat_ac)[decided])
    assert 0.3 < has_bd.mean() < 0.7


def test_the_default_heads_teeth_and_gums_are_remeshed_close_to_icts():
    """The teeth and the gums and tongue are bundled with half their triangles (they are a few
    pixels a triangle in a close-up): the re-meshed teeth stay within 0.35 mm of ICT's, the
    gums within 0.5 mm but for the throat end of the tongue, 6 cm behind the incisors (by
    surface samples, which add up to 0.1 mm)."""
    import trimesh
    from make_ict_head import PART_NAMES, REMESHED_PARTS, REMESHED_SHARE, _read_obj, source_labels
    from scipy.spatial import cKDTree

    obj = ICT / "ict_neutral.obj"
    if not obj.is_file():
        pytest.skip(f"{obj} is not there")
    mesh = load_face().mesh
    src_v, src_f = _read_obj(obj)
    labels = source_labels(obj.parent, src_v, src_f)
    incisors = mesh.vertices[mesh.part("teeth_upper"), 2].max()
    for group in REMESHED_PARTS:
        src_in = np.isin(labels, [PART_NAMES.index(n) for n in group])
        ours = np.concatenate([mesh.part(n) for n in group])
        inside = np.zeros(mesh.n_vertices, bool)
        inside[ours] = True
        faces = mesh.faces[np.all(inside[mesh.faces], axis=1)]
        n_src = np.count_nonzero(np.all(src_in[src_f], axis=1))
        assert abs(len(faces) / n_src - REMESHED_SHARE) < 0.01
        theirs = trimesh.Trimesh(src_v, src_f[np.all(src_in[src_f], axis=1)], process=False)
        new = trimesh.Trimesh(mesh.vertices, faces, process=False)
        # distances to a surface, by its dense samples (about 0.1 mm apart)
        to_theirs = cKDTree(trimesh.sample.sample_surface_even(theirs, 200_000, seed=0)[0])
        to_new = cKDTree(trimesh.sample.sample_surface_even(new, 200_000, seed=0)[0])
        limit = 0.045 if group[0].startswith("teeth") else 0.06
        assert to_theirs.query(mesh.vertices[ours])[0].max() < limit
        front = src_v[src_in & (src_v[:, 2] > incisors - 6.0)]
        assert to_new.query(front)[0].max() < limit, group


def test_the_default_heads_eyelashes_are_a_lash_line():
    """The cards (alpha-textured in the source, up to 1.3 cm tall) are kept to a third of their
    length, so drawn opaque they line the lids instead of banding above the eyes; they are dark
    at the lid, their tails below the eye are not drawn, and a blink still carries them down
    with the lid."""
    from lipmotion.face.ict import _sphere_centre, _strips, lash_roots, load_ict_head

    mesh = load_ict_head().mesh
    v = mesh.vertices
    lashes, eyes = mesh.part("eyelashes"), mesh.part("eyes")
    drawn = lashes[np.isin(lashes, mesh.faces)]  # the tails below the eye are left undrawn
    assert 0.6 * lashes.size < drawn.size < lashes.size  # 512 of 684
    strips = _strips(drawn, mesh.faces)
    assert len(strips) == 6  # three above each eye; the lower strips are not bundled
    for strip in strips:
        centre = _sphere_centre(v[eyes[np.sign(v[eyes, 0]) == np.sign(v[strip, 0].mean())]])
        assert v[strip, 1].mean() > centre[1]
        length = np.linalg.norm(v[strip] - v[lash_roots(v, strip, centre)], axis=1)
        assert 0.1 < length.max() < 0.6  # 0.8-1.4 cm as the source has them
        assert np.median(mesh.vertex_colors[strip].sum(axis=1)) < 0.2  # dark over most of it


def test_the_shipped_derivations_of_the_default_head_are_what_the_code_computes():
    """face/data/ict_head_derived.npz is fresh: rerun `tools/make_ict_head.py --derived-only`
    if this fails after a change to how the head is painted or rigged."""
    from lipmotion.face import derived, ict, rig

    shipped = builtin_face()
    ict.load_ict_head.cache_clear()
    try:
        with derived.computed():
            fresh = ict.load_ict_head()
            fresh_rig = rig.Rig.fit(fresh.mesh, fresh.landmarks)
            labels = rig._components(fresh.mesh)
    finally:
        ict.load_ict_head.cache_clear()
    assert np.array_equal(fresh.mesh.vertex_colors, shipped.mesh.vertex_colors)
    assert np.array_equal(fresh.mesh.vertex_gloss, shipped.mesh.vertex_gloss)
    assert np.array_equal(fresh_rig.side, shipped.rig.side)
    assert np.array_equal(labels, rig._components(shipped.mesh))
    assert np.array_equal(fresh_rig._basis32, shipped.rig._basis32)
    # the renderer's rest occlusion: the same baking (rasterised, so another Mesa may move a
    # few vertices' depth tests by a texel)
    with Renderer(shipped.mesh, shipped.landmarks, size=(64, 48)) as r:
        shipped_occlusion = r.occlusion
        with derived.computed():
            baked = materials.rest_occlusion(r.ctx, shipped.mesh.vertices,
                                             r._oriented_faces(shipped.mesh),
                                             r.normals(shipped.mesh.vertices))
    assert baked is not shipped_occlusion and baked.shape == shipped_occlusion.shape
    off = np.abs(baked - shipped_occlusion)
    assert off.max() <= 0.05 and np.mean(off > 1e-6) < 0.01, (off.max(), np.mean(off > 1e-6))


def test_the_default_head_loads_without_scipy_or_matplotlib_and_other_meshes_compute():
    code = ("import sys; from lipmotion.face.rig import builtin_face; builtin_face(); "
            "print('scipy.sparse' in sys.modules, 'matplotlib' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0 and out.stdout.split() == ["False", "False"], out.stderr
    # another mesh (the head 5 % larger) misses the shipped results and is computed
    from lipmotion.face.jaw import _slit_side, slit_side

    face = builtin_face()
    mesh, lm = face.mesh, face.landmarks.indices
    args = (mesh.vertices * 1.05, mesh.faces, lm["upper_lip_inner"], lm["lower_lip_inner"],
            0.3 * face.rig.face_size, 3.0 * face.rig.face_size)
    side = slit_side(*args)
    assert np.array_equal(side, _slit_side(*args)) and not np.array_equal(side, face.rig.side)
