"""Keep-out box and cylinder, keep-in box: continuous fields around every edge and corner, for points and capsules.

The paths go round each edge (a quarter turn from over one face to over the
other) and each corner at a fixed distance, so the exact signed distance is
known all along them; a continuous field changes by little per 50 um step.
"""

import numpy as np
import pytest

from drake_energy_ctrl.constraints import WallSet
from drake_energy_ctrl.constraints.box import Box, BoxWall
from drake_energy_ctrl.constraints.cylinder import Cylinder
from drake_energy_ctrl.constraints.keep_in_box import KeepInBox
from drake_energy_ctrl.constraints.potential import wall_field, wall_potential
from drake_energy_ctrl.studies.run import run_scenario
from drake_energy_ctrl.config import ScenarioError, loads_scenario

from field_formulas import WallFieldParameters

from conftest import torque_steps_without_people

FIELD = WallFieldParameters()  # Table I: l = 10 N/m, x = 5 cm, gamma = 2, d_min = 1 mm
STEP = 5e-5

BOX = Box(center=[0.5, 0.1, 0.6], size=[0.2, 0.3, 0.25], rpy=[0.3, -0.2, 0.5]).build("block")
CYL = Cylinder(center=[0.4, -0.1, 0.7], axis=[1.0, 2.0, 0.5], radius=0.1, length=0.3).build("post")
CELL = KeepInBox(center=[0.3, 0.0, 0.6], size=[0.8, 1.0, 0.9], rpy=[0.1, 0.2, 0.3]).build("cell")


def _line(a, b):
    n = max(2, int(np.ceil(np.linalg.norm(np.subtract(b, a)) / STEP)) + 1)
    return a + np.linspace(0.0, 1.0, n)[:, None] * (np.subtract(b, a))


def _arc(center, radius, u0, u1):
    """Great-circle arc at ``radius`` around ``center`` from unit u0 to unit u1."""
    angle = np.arccos(np.clip(u0 @ u1, -1, 1))
    w = u1 - (u0 @ u1) * u0
    w /= np.linalg.norm(w)
    phi = np.linspace(0.0, angle, int(np.ceil(angle * radius / STEP)) + 1)[:, None]
    return center + radius * (np.cos(phi) * u0 + np.sin(phi) * w)


def _round_feature(E, normals, rho, approach=0.05):
    """Over face 1 towards the feature E, round it through the mean normal, away over the last face."""
    n = [np.asarray(v, float) for v in normals]
    mid = sum(n) / np.linalg.norm(sum(n))
    into_1 = -(sum(n[1:]) / np.linalg.norm(sum(n[1:])))  # along face 1, away from the feature
    into_2 = -(sum(n[:-1]) / np.linalg.norm(sum(n[:-1])))
    path = [_line(E + rho * n[0] + approach * into_1, E + rho * n[0]), _arc(E, rho, n[0], mid),
            _arc(E, rho, mid, n[-1]), _line(E + rho * n[-1], E + rho * n[-1] + approach * into_2)]
    path = np.concatenate(path)
    return np.concatenate([path, path[::-1]]), mid


def _box_features(center, R, h):
    """(E, outward normals) of every edge middle (12) and corner (8) of a box."""
    out = []
    for i, j in ((0, 1), (1, 2), (0, 2)):
        for si in (1, -1):
            for sj in (1, -1):
                out.append((center + R @ (si * h[i] * np.eye(3)[i] + sj * h[j] * np.eye(3)[j]),
                            [si * R[:, i], sj * R[:, j]]))
    for signs in np.array(np.meshgrid([1, -1], [1, -1], [1, -1])).T.reshape(-1, 3):
        out.append((center + R @ (signs * h), [signs[k] * R[:, k] for k in range(3)]))
    return out


def _cylinder_features():
    a = CYL.axis
    out = []
    for theta in np.linspace(0, 2 * np.pi, 6, endpoint=False):
        e = np.cos(theta) * CYL.R_WC[:, 0] + np.sin(theta) * CYL.R_WC[:, 1]
        for s in (1, -1):
            out.append((CYL.p_WC + s * 0.5 * CYL.length * a + CYL.radius * e, [s * a, e]))
    return out


def _jumps(walls, p, d, u):
    f = FIELD.force(d, u)
    dp = np.linalg.norm(np.diff(p, axis=0), axis=1)
    return np.max(np.abs(np.diff(d)) - dp), np.max(np.linalg.norm(np.diff(f, axis=0), axis=1))


def _keep_out_cases():
    cases = [(BOX, E, n) for E, n in _box_features(BOX.p_WC, BOX.R_WC, 0.5 * BOX.size)]
    return cases + [(CYL, E, n) for E, n in _cylinder_features()]


@pytest.mark.parametrize("shape", ["box", "cylinder"])
def test_a_point_round_every_edge_and_corner_of_a_solid_sees_no_jump(shape):
    rho = 0.02
    cases = [c for c in _keep_out_cases() if (c[0] is BOX) == (shape == "box")]
    assert len(cases) == (20 if shape == "box" else 12)
    for k, (wall, E, normals) in enumerate(cases):
        path, _ = _round_feature(E, normals, rho)
        d, u = wall.distance_and_direction(path)
        np.testing.assert_allclose(d, rho, atol=1e-12, err_msg=f"feature {k}: the path is 2 cm from the solid")
        excess, jump = _jumps(None, path, d, u)
        assert excess <= 1e-12 and jump < 1.0, f"feature {k}: d steps by {excess} over the path, force by {jump} N"
        np.testing.assert_allclose(wall.nearest_point(path), path - rho * u, atol=1e-12)
        assert np.all(np.linalg.norm(wall.nearest_point(path) - E, axis=1) < 0.05 + 1e-9)


@pytest.mark.parametrize("shape", ["box", "cylinder"])
def test_a_capsule_round_every_edge_and_corner_of_a_solid_sees_no_jump(shape, rng):
    rho, r = 0.03, 0.01
    cases = [c for c in _keep_out_cases() if (c[0] is BOX) == (shape == "box")]
    for k, (wall, E, normals) in enumerate(cases):
        path, mid = _round_feature(E, normals, rho)
        # Pointing away from the feature: its near end is the closest point, at rho - r.
        d, p_W, u = wall.capsule_distance(path, path + 0.06 * mid, np.full(len(path), r))
        np.testing.assert_allclose(d, rho - r, atol=1e-9, err_msg=f"feature {k}")
        np.testing.assert_allclose(p_W, path - r * u, atol=1e-9)
        excess, jump = _jumps(None, path, d, u)
        assert excess <= 1e-9 and jump < 1.0, f"feature {k}: d steps by {excess}, force by {jump} N"
        # Any other fixed orientation, half outside the path: continuous too.
        axis = rng.normal(size=3)
        axis *= 0.08 / np.linalg.norm(axis)
        d, _, u = wall.capsule_distance(path, path + axis, np.full(len(path), r))
        dp = np.linalg.norm(np.diff(path, axis=0), axis=1)
        assert np.max(np.abs(np.diff(d)) - dp) <= 1e-9, f"feature {k}: capsule d is not 1-Lipschitz"
        inside_zone = (d[1:] > 0.01) & (d[:-1] > 0.01)
        f = FIELD.force(d, u)
        assert np.max(np.linalg.norm(np.diff(f, axis=0), axis=1)[inside_zone], initial=0.0) < 2.0


def _keep_in_cases(wall):
    return _box_features(wall.p_WC, wall.R_WC, 0.5 * wall.size)


def _inside_path(E, normals, depth, approach=0.15):
    """Inside the box at ``depth`` from face 1, towards the edge/corner until ``depth`` from the others, then along."""
    n = [np.asarray(v, float) for v in normals]
    corner = E - depth * sum(n)
    into_1 = sum(n[1:])  # towards the other faces, along face 1
    into_2 = sum(n[:-1])
    path = np.concatenate([_line(corner - approach * into_1, corner), _line(corner, corner - approach * into_2)])
    return np.concatenate([path, path[::-1]])


def test_a_point_inside_the_keep_in_box_near_every_edge_and_corner_sees_no_jump():
    for k, (E, normals) in enumerate(_keep_in_cases(CELL)):
        path = _inside_path(E, normals, 0.03)
        d, u = CELL.distance_and_direction(path)
        excess, jump = _jumps(None, path, d, u)
        assert d.min() > 0.0 and np.isclose(d.max(), 0.03, atol=1e-12)
        assert excess <= 1e-12 and jump < 1.0, f"feature {k}: d steps by {excess}, force by {jump} N"
        np.testing.assert_allclose(CELL.nearest_point(path), path - d[:, None] * u, atol=1e-12)


def test_a_sharp_keep_in_box_fails_the_same_check():
    """Without the rounding the nearest face changes at once on the bisecting plane: the force jumps."""
    sharp = KeepInBox(center=[0.3, 0.0, 0.6], size=[0.8, 1.0, 0.9], rpy=[0.1, 0.2, 0.3], edge_radius=1e-4).build("s")
    E, normals = _keep_in_cases(sharp)[0]
    path = _inside_path(E, normals, 0.03)
    d, u = sharp.distance_and_direction(path)
    _, jump = _jumps(None, path, d, u)
    assert jump > 20.0


def test_a_capsule_inside_the_keep_in_box_near_every_edge_and_corner_sees_no_jump():
    r = 0.01
    for k, (E, normals) in enumerate(_keep_in_cases(CELL)):
        path = _inside_path(E, normals, 0.04)
        inward = -sum(normals) / np.linalg.norm(sum(normals))
        d, p_W, u = CELL.capsule_distance(path, path + 0.1 * inward, np.full(len(path), r))
        d_point, u_point = CELL.distance_and_direction(path)
        np.testing.assert_allclose(d, d_point - r, atol=1e-12)  # the end nearest the boundary decides
        np.testing.assert_allclose(u, u_point, atol=1e-12)
        excess, jump = _jumps(None, path, d, u)
        assert excess <= 1e-12 and jump < 1.0, f"feature {k}: d steps by {excess}, force by {jump} N"


def test_solid_distances_against_dense_samples(rng):
    for wall in (BOX, CYL, CELL):
        a = wall.p_WC + rng.normal(size=(40, 3)) * 0.25
        b = a + rng.normal(size=(40, 3)) * 0.15
        r = rng.uniform(0.02, 0.08, 40)
        d, p_W, u = wall.capsule_distance(a, b, r)
        s = np.linspace(0.0, 1.0, 4001)
        dense = wall.distance_and_direction(a[:, None] + s[None, :, None] * (b - a)[:, None])[0].min(axis=1) - r
        # The minimiser is at least as good as every grid point, and (d being 1-Lipschitz)
        # no worse than the nearest one by more than half a grid step along the segment.
        assert np.all(d <= dense + 1e-12)
        assert np.all(dense - d <= 0.5 * np.linalg.norm(b - a, axis=1) / 4000 + 1e-12)
        np.testing.assert_allclose(np.linalg.norm(u, axis=1), 1.0)
        np.testing.assert_allclose(wall.distance_and_direction(p_W + r[:, None] * u)[0], d + r, atol=1e-9)
    # A box by hand: a point 3 cm beyond a corner along the diagonal, and one 2 cm deep under a face.
    box = BoxWall([0, 0, 0], [0.2, 0.4, 0.6], np.eye(3), "b")
    d, u = box.distance_and_direction([[0.1 + 0.03, 0.2 + 0.04, 0.3], [0.0, 0.0, 0.28]])
    np.testing.assert_allclose(d, [0.05, -0.02], atol=1e-15)
    np.testing.assert_allclose(u, [[0.6, 0.8, 0.0], [0, 0, 1]], atol=1e-15)


def _near(wall, rng, n=30):
    """Points whose distance lies in (d_min, x): the field's zone."""
    p = wall.p_WC + rng.normal(size=(4000, 3)) * 0.3
    d = wall.distance_and_direction(p)[0]
    return p[(d > 2e-3) & (d < 0.045)][:n]


@pytest.mark.parametrize("wall", [BOX, CYL, CELL], ids=["box", "cylinder", "keep_in_box"])
def test_the_force_is_minus_the_gradient_of_the_potential(wall, rng):
    """-dV/dp by central differences, V = wall_potential(d(p)), for points and for translated capsules."""

    def V(d):
        return np.array([wall_potential(di, FIELD.x, FIELD.l, FIELD.gamma, FIELD.d_min) for di in np.atleast_1d(d)])

    p = _near(wall, rng)
    assert len(p) >= 10
    d, u = wall.distance_and_direction(p)
    force = wall_field(d, FIELD.x, 1 / FIELD.x, FIELD.l, FIELD.gamma, FIELD.d_min)[1][:, None] * u
    np.testing.assert_allclose(force, FIELD.force(d, u), rtol=1e-12)
    h = 1e-6
    axis = rng.normal(size=(len(p), 3)) * 0.05
    r = np.full(len(p), 0.01)
    for k in range(3):
        e = np.zeros(3)
        e[k] = h
        grad = (V(wall.distance_and_direction(p + e)[0]) - V(wall.distance_and_direction(p - e)[0])) / (2 * h)
        np.testing.assert_allclose(-grad, force[:, k], rtol=2e-3, atol=2e-3)
        dc, _, uc = wall.capsule_distance(p - axis, p + axis, r)
        ok = (dc > 2e-3) & (dc < 0.045)
        fc = FIELD.force(dc, uc)
        grad_c = (V(wall.capsule_distance(p - axis + e, p + axis + e, r)[0])
                  - V(wall.capsule_distance(p - axis - e, p + axis - e, r)[0])) / (2 * h)
        np.testing.assert_allclose(-grad_c[ok], fc[ok, k], rtol=2e-3, atol=2e-3)


def test_a_wall_set_mixes_the_solids_with_the_other_shapes(rng):
    from drake_energy_ctrl.constraints import PlaneWall

    walls = WallSet([BOX, CYL, CELL, PlaneWall([0, 0, 0.1], [0, 0, 1], "floor")])
    p = rng.uniform(-0.5, 1.0, size=(100, 3))
    d, u = walls.distances_and_directions(p)
    d_C, u_C, _ = walls.planar_distances_and_directions(p)
    for j, wall in enumerate(walls):
        dj, uj = wall.distance_and_direction(p)
        np.testing.assert_allclose(d[:, j], dj, atol=1e-14)
        np.testing.assert_allclose(u[:, j], uj, atol=1e-14)
    np.testing.assert_allclose(d_C.T, d, atol=1e-14)
    np.testing.assert_allclose(walls.sum_over_walls_in_world(u_C), u.sum(axis=1), atol=1e-13)


BASE = """
name: solids
duration: 1.0
q0: [0.0, -0.15, 0.0, -1.7, 0.0, 0.35, 0.0]
walls:
  - name: w
    shape: {shape}
trajectory:
  waypoints:
    - {{time: 0.0, position: [0.416, 0.0, 0.718]}}
"""

GOOD = {
    "box": "!Box {center: [0.7, 0.0, 0.7], size: [0.1, 0.2, 0.3], rpy: [0.0, 0.0, 0.3]}",
    "cylinder_axis": "!Cylinder {center: [0.7, 0.0, 0.7], axis: [0, 1, 1], radius: 0.05, length: 0.2}",
    "cylinder_rpy": "!Cylinder {center: [0.7, 0.0, 0.7], rpy: [1.57, 0, 0], radius: 0.05, length: 0.2}",
    "keep_in_box": "!KeepInBox {center: [0.2, 0.0, 0.5], size: [1.2, 1.4, 1.4], edge_radius: 0.06}",
}

BAD = [
    ("!Box {center: [0.7, 0.0], size: [0.1, 0.2, 0.3]}", "center", "centre must be 3 finite numbers"),
    ("!Box {center: [0.7, 0.0, 0.7], size: [0.1, 0.0, 0.3]}", "size", "size must be 3 finite lengths > 0"),
    ("!Box {center: [0.7, 0.0, 0.7], size: [0.1, 0.1, 0.3], rpy: [0, 1]}", "rpy", "rpy must be 3 finite angles"),
    ("!Cylinder {center: [0.7, 0.0, 0.7], radius: -0.05, length: 0.2}", "radius", "radius must be a finite"),
    ("!Cylinder {center: [0.7, 0.0, 0.7], radius: 0.05, length: .nan}", "length", "length must be a finite"),
    ("!Cylinder {center: [0.7, 0.0, 0.7], axis: [0, 0, 0], radius: 0.05, length: 0.2}", "axis", "not all zero"),
    ("!Cylinder {center: [0.7, 0, 0.7], axis: [0, 0, 1], rpy: [0, 0, 0], radius: 0.05, length: 0.2}", "axis",
     "the axis or rpy, not both"),
    ("!KeepInBox {center: [0.2, 0.0, 0.5], size: [1.2, 1.4, 1.4], edge_radius: 0.7}", "edge_radius",
     "below half the smallest size"),
    ("!KeepInBox {center: [0.2, 0.0, 0.5], size: [1.2, -1, 1.4]}", "size", "size must be"),
    ("!KeepInBox {center: [0.2, 0.0, 0.5], size: [1.2, 1.4, 1.4], edge_radius: 0.03}", "edge_radius",
     "below the wall's activation distance 0.05 m"),
]


@pytest.mark.parametrize("tag", sorted(GOOD))
def test_the_scenario_loader_reads_each_solid(tag):
    scenario = loads_scenario(BASE.format(shape=GOOD[tag]))
    wall = scenario.walls[0].shape.build("w")
    assert type(wall).__name__ == {"box": "BoxWall", "keep_in_box": "KeepInBoxWall"}.get(tag, "CylinderWall")
    if tag == "cylinder_axis":
        np.testing.assert_allclose(wall.axis, np.array([0, 1, 1]) / np.sqrt(2), atol=1e-15)
    if tag == "cylinder_rpy":  # a roll of 90 degrees turns z into -y
        np.testing.assert_allclose(wall.axis, [0, -1, 0], atol=1e-3)


@pytest.mark.parametrize("shape, field, message", BAD)
def test_a_bad_solid_is_refused_with_one_line_naming_the_field(shape, field, message):
    with pytest.raises(ScenarioError) as info:
        loads_scenario(BASE.format(shape=shape))
    text = str(info.value)
    assert "\n" not in text
    assert f"walls[0].shape.{field}: " in text and message in text, text


LOOP = """
name: box_and_keep_in
duration: 9.0
q0: [0.0, -0.15, 0.0, -1.7, 0.0, 0.35, 0.0]
wall_field: {contact: origins}   # link 7's origin is led round the block's edge (its body would not fit)
walls:
  - name: block
    shape: !Box {center: [0.56, 0.10, 0.80], size: [0.12, 0.12, 0.12]}
  - name: cell
    shape: !KeepInBox {center: [0.15, 0.0, 0.5], size: [0.95, 1.2, 1.4]}
trajectory:
  waypoints:
    - {time: 0.0, position: [0.416, 0.0, 0.718]}
    - {time: 1.0, position: [0.416, 0.0, 0.718]}
    - {time: 2.5, position: [0.48, 0.10, 0.80]}     # 2 cm in front of the block's -x face
    - {time: 4.0, position: [0.48, 0.02, 0.80]}     # round its vertical edge (x = 0.50, y = 0.04)
    - {time: 5.5, position: [0.56, 0.02, 0.80]}     # 2 cm in front of its -y face
    - {time: 7.5, position: [0.70, -0.15, 0.60]}    # 7.5 cm beyond the cell's +x face
claims:
  - !MinWallDistance {}
  - !EnergyBound {slack: 1.0e-9}    # E_total <= E_max up to rounding
"""


def test_closed_loop_link_7_held_at_the_block_corner_and_inside_the_cell():
    log, claims, _ = run_scenario(loads_scenario(LOOP), None, progress=False, plots=False)
    by_name = {c.name: c for c in claims}
    assert by_name["min_wall_distance"].passed, by_name["min_wall_distance"].detail
    assert by_name["energy_bound"].passed, by_name["energy_bound"].detail
    assert np.max(log["E_total"]) <= log.model.E_max * (1 + 1e-9)
    assert torque_steps_without_people(log) <= 5.0
    ee = list(log["link_names"]).index("iiwa_link_7")
    d = log["wall_distance"][:, ee]
    assert d[:, 0].min() < 0.03 and d[:, 1].min() < 0.03  # link 7 really came close to both
    # In the block's zone link 7 went from over its -x face round the edge to over its -y face.
    model = log.model
    block = model.wall("block").shape
    zone = d[:, 0] < FIELD.x
    local = (block.nearest_point(log["link_positions"][zone, ee]) - block.p_WC) @ block.R_WC
    faces = {tuple(f) for f in (np.isclose(local, 0.06, atol=1e-9) * 1 - np.isclose(local, -0.06, atol=1e-9) * 1)}
    assert {(-1, 0, 0), (-1, -1, 0), (0, -1, 0)} <= faces, faces
    # The target left the cell: the field, not the trajectory, kept link 7 inside.
    target_out = model.wall("cell").shape.distance_and_direction(log["ee_desired_position"])[0]
    assert target_out.min() < -0.05


def test_the_closed_form_candidates_find_what_bisection_finds(rng):
    """Box and cylinder capsules from their candidates (and Newton beyond a rim) equal plain bisection's."""
    from drake_energy_ctrl.constraints.cylinder import CylinderWall

    class BisectedBox(BoxWall):
        def _segment_candidates(self, a, v):
            return np.zeros((len(a), 0))

    class BisectedCylinder(CylinderWall):
        def _segment_candidates(self, a, v):
            return np.zeros((len(a), 0))

    pairs = [(BOX, BisectedBox(BOX.p_WC, BOX.size, BOX.R_WC, "b")),
             (CYL, BisectedCylinder(CYL.p_WC, CYL.R_WC, CYL.radius, CYL.length, "c"))]
    for fast, slow in pairs:
        a = fast.p_WC + rng.normal(size=(3000, 3)) * 0.3
        b = a + rng.normal(size=(3000, 3)) * 0.2
        b[:500] = a[:500] + (b[:500] - a[:500]) * 1e-9  # nearly points
        r = rng.uniform(0.0, 0.08, 3000)
        d_fast, p_fast, u_fast = fast.capsule_distance(a, b, r)
        d_slow, _, _ = slow.capsule_distance(a, b, r)
        assert (d_fast < 0).any() and (d_fast > 0).any()
        np.testing.assert_allclose(d_fast, d_slow, atol=1e-12)


@pytest.mark.parametrize("wall", [BOX, CYL, CELL], ids=["box", "cylinder", "keep_in_box"])
def test_a_capsule_of_zero_length_is_a_ball_and_no_capsules_is_no_answer(wall, rng):
    p = wall.p_WC + rng.normal(size=(50, 3)) * 0.3
    r = rng.uniform(0.0, 0.05, 50)
    d, p_W, u = wall.capsule_distance(p, p, r)
    d_point, u_point = wall.distance_and_direction(p)
    np.testing.assert_allclose(d, d_point - r, atol=1e-15)
    np.testing.assert_allclose(u, u_point, atol=1e-15)
    np.testing.assert_allclose(p_W, p - r[:, None] * u_point, atol=1e-15)
    d, p_W, u = wall.capsule_distance(np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0))
    assert d.shape == (0,) and p_W.shape == u.shape == (0, 3)


def test_meshcat_draws_the_real_solids_as_themselves(caplog):
    """The viz drawers read the solids' own attributes (a Meshcat server on localhost, no browser)."""
    import logging

    from drake_energy_ctrl.wiring.run_model import WallInfo
    from drake_energy_ctrl.viz import make_meshcat
    from drake_energy_ctrl.viz.walls import draw_wall

    meshcat = make_meshcat()
    with caplog.at_level(logging.WARNING):
        drawn = [draw_wall(meshcat, WallInfo(w.name, w, ("iiwa_link_7",), 10.0, 0.05)) for w in (BOX, CYL, CELL)]
    assert [d.how for d in drawn] == ["box", "cylinder", "keep_in_box"], caplog.text
    assert "drawn as surface points" not in caplog.text
    np.testing.assert_allclose(BOX.half_extents, 0.5 * BOX.size)
