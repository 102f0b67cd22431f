"""The muscle and jaw formulas against values worked out by hand from PAPER.md."""

from __future__ import annotations

import math

import numpy as np
import pytest

from lipmotion.face.jaw import Jaw, LipSplit, lip_travel, slit_side, tangent_travel
from lipmotion.face.mesh import face_grid
from lipmotion.face.muscles import LinearMuscle, Sphincter, smoothstep

# A linear muscle along +x: v1 = origin, v2 = (1, 0, 0), Omega = 45 deg, R_s = 1, R_f = 2, k = 1.
MUSCLE = LinearMuscle(
    name="risorius_left", attachment=[0, 0, 0], insertion=[1, 0, 0], zone_angle=45.0,
    start_radius=1.0, end_radius=2.0, strength=1.0,
)

# An ellipse in the x-y plane: c = origin, l_x = 2, l_y = 1, k = 1, protrusion 0.5.
SPHINCTER = Sphincter(
    centre=[0, 0, 0], axis_x=[1, 0, 0], axis_y=[0, 1, 0], forward=[0, 0, 1],
    semi_x=2.0, semi_y=1.0, strength=1.0, protrusion=0.5,
)


def test_linear_muscle_on_the_axis_inside_start_radius():
    # p = (0.5, 0, 0): D = 0.5, theta = 0 -> A = cos(0) = 1,
    # R = cos((1 - 0.5/1) pi/2) = cos(pi/4) = 0.70711, p' - p = 0.70711 * (v1 - p)/D = (-0.70711, 0, 0)
    d = MUSCLE.displacement(np.array([[0.5, 0.0, 0.0]]))
    np.testing.assert_allclose(d, [[-0.7071068, 0.0, 0.0]], atol=1e-6)


def test_linear_muscle_off_axis_inside_start_radius():
    # p = (0.6, 0.3, 0): D = 0.670820, theta = atan(1/2) = 26.565 deg,
    # A = cos(26.565/45 * 90 deg) = cos(53.130 deg) = 0.6,
    # R = cos((1 - 0.670820) * 90 deg) = cos(29.626 deg) = 0.869269,
    # p' - p = 0.6 * 0.869269 * (-0.6, -0.3, 0) / 0.670820 = (-0.466499, -0.233249, 0)
    d = MUSCLE.displacement(np.array([[0.6, 0.3, 0.0]]))
    np.testing.assert_allclose(d, [[-0.466499, -0.233249, 0.0]], atol=1e-6)


def test_linear_muscle_between_start_and_end_radius():
    # p = (1.5, 0.5, 0): D = sqrt(2.5) = 1.581139, theta = atan(1/3) = 18.435 deg,
    # A = cos(18.435/45 * 90 deg) = cos(36.870 deg) = 0.8,
    # R = cos((1.581139 - 1)/(2 - 1) * 90 deg) = cos(52.302 deg) = 0.611493,
    # p' - p = 0.8 * 0.611493 * (-1.5, -0.5, 0) / 1.581139 = (-0.464090, -0.154697, 0)
    d = MUSCLE.displacement(np.array([[1.5, 0.5, 0.0]]))
    np.testing.assert_allclose(d, [[-0.464090, -0.154697, 0.0]], atol=1e-6)


def test_linear_muscle_peak_at_start_radius_and_zero_outside():
    pts = np.array([
        [1.0, 0.0, 0.0],  # D = R_s on the axis: A = R = 1, moves by k toward v1
        [0.5, 1.0, 0.0],  # theta = 63.4 deg > Omega
        [2.5, 0.0, 0.0],  # D > R_f
        [2.0, 0.0, 0.0],  # D = R_f: cos(pi/2) = 0
        [0.0, 0.0, 0.0],  # v1 itself
        [-1.0, 0.0, 0.0],  # behind the attachment
    ])
    d = MUSCLE.displacement(pts)
    np.testing.assert_allclose(d[0], [-1.0, 0.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(d[1:], 0.0, atol=1e-12)


def test_linear_muscle_is_linear_in_contraction_and_strength():
    rng = np.random.default_rng(1)
    pts = rng.uniform(-0.5, 2.5, (200, 3))
    d1 = MUSCLE.displacement(pts, 1.0)
    np.testing.assert_allclose(MUSCLE.displacement(pts, 0.3), 0.3 * d1, atol=1e-12)
    np.testing.assert_allclose(MUSCLE.displacement(pts, 0.0), 0.0)
    strong = LinearMuscle(**{**MUSCLE.__dict__, "strength": 2.5})
    np.testing.assert_allclose(strong.displacement(pts), 2.5 * d1, atol=1e-12)


def _max_step(values: np.ndarray) -> float:
    return float(np.max(np.linalg.norm(np.diff(values, axis=0), axis=1)))


def test_linear_muscle_is_continuous_at_the_zone_edges():
    # along a circle of radius 1.2 through the angular edge (+-45 deg) and along the axis
    # through R_s and R_f: steps of the displacement shrink with the sampling step
    for n in (2000, 4000):
        ang = np.linspace(-np.pi / 2, np.pi / 2, n)
        arc = np.column_stack([1.2 * np.cos(ang), 1.2 * np.sin(ang), np.zeros(n)])
        line = np.column_stack([np.linspace(0.0, 3.0, n), np.full(n, 0.2), np.zeros(n)])
        for pts, length in ((arc, 1.2 * np.pi), (line, 3.0)):
            step = length / (n - 1)
            assert _max_step(MUSCLE.displacement(pts)) < 5.0 * step
    # the edges themselves give zero
    edge = 1.2 * np.array([[np.cos(np.pi / 4), np.sin(np.pi / 4), 0.0]])
    np.testing.assert_allclose(MUSCLE.displacement(edge * (1 - 1e-9)), 0.0, atol=1e-8)


def test_linear_muscle_depth_limit():
    limited = LinearMuscle(**{**MUSCLE.__dict__, "outward": np.array([0.0, 0.0, 1.0]),
                              "depth_start": 0.1, "depth_end": 0.3})
    front = np.array([[1.2, 0.0, 0.2], [1.2, 0.1, 0.05]])
    back = np.array([[1.2, 0.0, -0.31], [1.2, 0.1, -0.5]])
    np.testing.assert_allclose(limited.displacement(front), MUSCLE.displacement(front))
    np.testing.assert_allclose(limited.displacement(back), 0.0)
    # half-way: 1 - smoothstep(0.5) = 0.5
    mid = np.array([[1.2, 0.0, -0.2]])
    np.testing.assert_allclose(limited.displacement(mid), 0.5 * MUSCLE.displacement(mid), atol=1e-12)


def test_linear_muscle_never_pulls_past_its_attachment():
    m = LinearMuscle(**{**MUSCLE.__dict__, "strength": 0.5})  # strength <= 0.5 R_s (the rig's rule)
    pts = np.random.default_rng(2).uniform(-0.2, 2.2, (5000, 3))
    d = m.displacement(pts)
    dist = np.linalg.norm(pts - m.attachment, axis=1)
    assert np.all(np.linalg.norm(d, axis=1) < dist + 1e-12)


def test_linear_muscle_side_weights():
    upper = LinearMuscle(**{**MUSCLE.__dict__, "side": "upper"})
    lower = LinearMuscle(**{**MUSCLE.__dict__, "side": "lower"})
    pts = np.array([[1.0, 0.0, 0.0], [1.0, 0.1, 0.0]])
    w = np.array([0.25, 1.0])
    base = MUSCLE.displacement(pts)
    np.testing.assert_allclose(upper.displacement(pts, 1.0, w), base * (1 - w)[:, None])
    np.testing.assert_allclose(lower.displacement(pts, 1.0, w), base * w[:, None])
    np.testing.assert_allclose(MUSCLE.displacement(pts, 1.0, w), base)


def test_sphincter_hand_values():
    pts = np.array([
        [1.0, 0.0, 0.0],  # R = 1 - sqrt(1*1)/(2*1) = 0.5: pull 0.5*(-1,0)/1, push 0.5*0.5
        [0.0, 0.5, 0.0],  # R = 1 - sqrt(4*0.25)/2 = 0.5: pull (0,-0.5), push 0.25
        [1.0, 0.5, 0.0],  # R = 1 - sqrt(1 + 4*0.25)/2 = 0.292893, D = 1.118034
        [2.0, 0.0, 0.0],  # on the ellipse: R = 0
        [0.0, 1.5, 0.0],  # outside
        [1.9, 0.9, 0.0],  # outside
    ])
    d = SPHINCTER.displacement(pts)
    np.testing.assert_allclose(d[0], [-0.5, 0.0, 0.25], atol=1e-12)
    np.testing.assert_allclose(d[1], [0.0, -0.5, 0.25], atol=1e-12)
    # 0.292893 * (-1, -0.5)/1.118034 = (-0.261972, -0.130986); push 0.5 * 0.292893
    np.testing.assert_allclose(d[2], [-0.261972, -0.130986, 0.146447], atol=1e-6)
    np.testing.assert_allclose(d[3:], 0.0, atol=1e-12)


def test_sphincter_centre_does_not_move_in_the_face_plane():
    core = Sphincter(**{**SPHINCTER.__dict__, "core_radius": 0.5})
    # no pull at the centre, and it vanishes smoothly toward it
    d0 = core.displacement(np.zeros((1, 3)))
    np.testing.assert_allclose(d0[0, :2], 0.0)
    r = np.array([1e-4, 1e-3, 1e-2])
    d = core.displacement(np.column_stack([r, np.zeros(3), np.zeros(3)]))
    assert np.all(np.abs(d[:, 0]) < r)  # never pulled across the centre
    assert np.abs(d[0, 0]) < 1e-6
    # beyond the core radius the paper's formula holds unchanged
    p = np.array([[1.0, 0.0, 0.0]])
    np.testing.assert_allclose(core.displacement(p), SPHINCTER.displacement(p))
    # the protrusion is proportional to k * R: 0.5 * 1 at the centre
    np.testing.assert_allclose(d0[0, 2], 0.5)


def test_sphincter_no_vertex_crosses_the_centre_and_is_continuous():
    core = Sphincter(**{**SPHINCTER.__dict__, "core_radius": 1.0})
    rng = np.random.default_rng(3)
    pts = np.column_stack([rng.uniform(-2, 2, 4000), rng.uniform(-1, 1, 4000), np.zeros(4000)])
    d = core.displacement(pts)
    moved = pts + d
    # in-plane: each point moves toward the centre but stays on its own side
    assert np.all(np.sum(moved[:, :2] * pts[:, :2], axis=1) >= -1e-12)
    for n in (2000, 4000):
        line = np.column_stack([np.linspace(-2.5, 2.5, n), np.full(n, 0.3), np.zeros(n)])
        assert _max_step(core.displacement(line)) < 5.0 * (5.0 / (n - 1))


def test_sphincter_linear_in_contraction_and_depth_limited():
    rng = np.random.default_rng(4)
    pts = rng.uniform(-2, 2, (300, 3))
    np.testing.assert_allclose(SPHINCTER.displacement(pts, 0.4), 0.4 * SPHINCTER.displacement(pts))
    limited = Sphincter(**{**SPHINCTER.__dict__, "curvature": 0.25, "depth_start": 0.1,
                           "depth_end": 0.2})
    # the reference surface is z = -0.25 x^2: at x = 1 it is at z = -0.25
    on = np.array([[1.0, 0.0, -0.25]])
    behind = np.array([[1.0, 0.0, -0.5]])
    np.testing.assert_allclose(limited.displacement(on), SPHINCTER.displacement(on))
    np.testing.assert_allclose(limited.displacement(behind), 0.0)


def test_smoothstep():
    np.testing.assert_allclose(smoothstep(np.array([-1.0, 0.0, 0.5, 1.0, 2.0])),
                               [0.0, 0.0, 0.5, 1.0, 1.0])


JAW = Jaw(pivot=[0.0, 3.8, -9.0], axis=[1.0, 0.0, 0.0], origin=[0.0, 0.0, 0.0],
          forward=[0.0, 0.0, 1.0], back_start=7.0, back_end=11.0, reach_start=12.0,
          reach_end=16.0)


def test_jaw_rotation_opens_and_matches_rodrigues():
    r = JAW.rotation(12.0)
    np.testing.assert_allclose(r @ r.T, np.eye(3), atol=1e-12)
    assert np.isclose(np.linalg.det(r), 1.0)
    c = np.array([[0.0, -0.1, 0.5]])  # a lower-lip point
    moved = c + JAW.displacement(c, np.ones(1), 12.0)
    np.testing.assert_allclose(moved[0], JAW.pivot + r @ (c[0] - JAW.pivot), atol=1e-12)
    assert moved[0, 1] < c[0, 1]  # positive angle: the lip goes down


@pytest.mark.parametrize("angle", [2.0, 5.0, 10.0, 15.0, 25.0])
def test_jaw_tau_is_dis_times_tan(angle):
    c = np.array([[0.0, -0.4, 0.6]])
    moved = c + JAW.displacement(c, np.ones(1), angle)
    dis = math.hypot(c[0, 1] - JAW.pivot[1], c[0, 2] - JAW.pivot[2])  # Dis(P, C) by hand
    assert lip_travel(JAW, c[0], angle) == pytest.approx(dis * math.tan(math.radians(angle)))
    assert tangent_travel(JAW, c[0], moved[0]) == pytest.approx(
        dis * math.tan(math.radians(angle)), rel=1e-9)
    if angle <= 8.0:  # the plain displacement agrees within 1 % at speech angles
        assert np.linalg.norm(moved - c) == pytest.approx(lip_travel(JAW, c[0], angle), rel=0.01)


def test_jaw_weights_fade_behind_and_below():
    pts = np.array([[0.0, -1.0, 0.0], [0.0, -1.0, -12.0], [0.0, -14.0, -2.0], [0.0, 2.0, 0.0]])
    lower = np.array([1.0, 1.0, 1.0, 0.0])
    w = JAW.weights(pts, lower)
    np.testing.assert_allclose(w, [1.0, 0.0, 0.0, 0.0])
    blend = JAW.weights(np.array([[0.0, -1.0, -9.0]]), np.ones(1))
    assert 0.0 < blend[0] < 1.0


def test_lip_split_height_and_slit_side():
    split = LipSplit(origin=[0, 0, 0], left=[1, 0, 0], up=[0, 1, 0], band=0.6, slit_offset=0.7,
                     slit_half_width=0.0, slit_fade=2.5, slit_height=1.0, slit_scale=1.5)
    pts = np.array([[0.0, -2.0, 0.0], [0.0, 2.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.05, 0.0],
                    [0.0, -0.05, 0.0]])
    no_side = split.lower_weight(pts)
    np.testing.assert_allclose(no_side[:3], [1.0, 0.0, 0.5])
    side = np.array([0.0, 0.0, 0.0, 1.0, -1.0])
    with_side = split.lower_weight(pts, side)
    assert with_side[3] == 0.0 and with_side[4] == 1.0  # touching lips told apart


def test_slit_side_tells_the_lips_apart_on_a_slit_mesh():
    mesh = face_grid(2000, lip_gap=0.0)  # the lips touch
    v = mesh.vertices
    mid_rows = np.flatnonzero((np.abs(v[:, 0]) < 1e-9) & (np.abs(v[:, 1]) < 1e-9))
    assert mid_rows.size == 2  # upper and lower lip edge at the same place
    upper, lower = sorted(mid_rows)  # the copy (lower lip) comes last
    side = slit_side(v, mesh.faces, int(upper), int(lower), scale=1.5, reach=15.0)
    assert side[upper] == 1.0 and side[lower] == -1.0
    corner = np.argmin(np.abs(v[:, 0] - 2.8) + np.abs(v[:, 1]))
    assert abs(side[corner]) < 0.5
