"""A keep-out sphere: its own file plus one registration line, the same field as every wall, held in closed loop."""

import numpy as np
import pytest

from drake_energy_ctrl.constraints import PlaneWall, RectangleWall, SphereWall, WallSet
from drake_energy_ctrl.robot.model import LINK_NAMES
from drake_energy_ctrl.studies.run import run_scenario
from drake_energy_ctrl.config import loads_scenario
from drake_energy_ctrl.control.terms.wall_fields import ConstrainedPoint, WallFields

from conftest import random_configuration

BALL = SphereWall([0.6, 0.1, 0.7], 0.12, "ball")


def test_distance_and_direction_against_dense_surface_samples(rng):
    p = rng.uniform(-0.5, 1.5, size=(300, 3))
    d, u = BALL.distance_and_direction(p)
    theta = np.arccos(rng.uniform(-1, 1, 20000))
    phi = rng.uniform(0, 2 * np.pi, 20000)
    surface = BALL.center + BALL.radius * np.stack(
        [np.sin(theta) * np.cos(phi), np.sin(theta) * np.sin(phi), np.cos(theta)], axis=1)
    brute = np.linalg.norm(p[:, None, :] - surface[None], axis=2).min(axis=1)
    outside = d > 0
    np.testing.assert_allclose(d[outside], brute[outside], atol=3e-3)  # sampling resolution
    np.testing.assert_allclose(np.linalg.norm(u, axis=1), 1.0)
    np.testing.assert_allclose(BALL.nearest_point(p), BALL.center + BALL.radius * u, atol=1e-12)
    d_in, u_in = BALL.distance_and_direction([BALL.center + [0.0, 0.0, 0.05], BALL.center])
    np.testing.assert_allclose(d_in, [-0.07, -0.12])  # inside: a penetration, pushed out
    np.testing.assert_allclose(u_in, [[0, 0, 1], [0, 0, 1]])


def test_direction_is_the_gradient_of_the_distance(rng):
    p = BALL.center + rng.normal(size=(50, 3)) * 0.3
    _, u = BALL.distance_and_direction(p)
    for k in range(3):
        e = np.zeros(3)
        e[k] = 1e-6
        grad = (BALL.distance_and_direction(p + e)[0] - BALL.distance_and_direction(p - e)[0]) / 2e-6
        np.testing.assert_allclose(grad, u[:, k], atol=1e-6)


def test_a_wall_set_mixes_spheres_with_rectangles_and_planes(rng):
    c1 = RectangleWall.from_corners([[0.5, -1, 0], [0.5, -1, 0.9], [0.5, 1, 0.9], [0.5, 1, 0]], "C1",
                                    allowed_point=[0, 0, 0.5])
    walls = WallSet([c1, BALL, PlaneWall([0, 0, 0.1], [0, 0, 1], "floor")])
    p = rng.uniform(-1, 1.5, size=(200, 3))
    d, u = walls.distances_and_directions(p)
    for j, wall in enumerate(walls):
        dj, uj = wall.distance_and_direction(p)
        np.testing.assert_allclose(d[:, j], dj, atol=1e-14)
        np.testing.assert_allclose(u[:, j], uj, atol=1e-14)
    d_C, u_C, side = walls.planar_distances_and_directions(p)
    np.testing.assert_allclose(d_C.T, d, atol=1e-14)
    np.testing.assert_allclose(np.einsum("cwp,wjc->pwj", u_C, walls.R_WC), u, atol=1e-14)
    np.testing.assert_allclose(walls.sum_over_walls_in_world(u_C), u.sum(axis=1), atol=1e-13)
    np.testing.assert_array_equal(side[1:], 1.0)  # a sphere and a plane have one side
    np.testing.assert_array_equal(side, walls.sides_after(p, 1.0).T)  # the rectangle's follows the points


def test_wall_field_pushes_a_link_radially_out_of_the_sphere(kinematics, controller_plant, rng):
    points = [ConstrainedPoint(n, i) for i, n in enumerate(LINK_NAMES)]
    for _ in range(10):
        kin = kinematics.compute(random_configuration(rng, controller_plant), np.zeros(7))
        p7 = kin.p_WL[6]
        direction = rng.normal(size=3)
        direction /= np.linalg.norm(direction)
        ball = SphereWall(p7 - (0.1 + 0.02) * direction, 0.1, "ball")  # link 7 sits 2 cm outside
        acts = np.zeros((7, 1), bool)
        acts[6] = True
        fields = WallFields(WallSet([ball]), points, acts)
        values = fields.evaluate(kin)
        np.testing.assert_allclose(values.distance[6, 0], 0.02, atol=1e-12)
        np.testing.assert_allclose(values.forces[6], 90.0 * direction, rtol=1e-9)  # Table I: 90 N at 2 cm


SCENARIO = """
name: sphere_keep_out
duration: 6.0
q0: [0.0, -0.15, 0.0, -1.7, 0.0, 0.35, 0.0]
walls:
  - name: ball
    shape: !Sphere {center: [0.52, 0.0, 0.718], radius: 0.05}
    contact: origins   # link 7's origin; its body and link 5's start inside the ball
trajectory:
  waypoints:
    - {time: 0.0, position: [0.416, 0.0, 0.718]}
    - {time: 1.0, position: [0.416, 0.0, 0.718]}
    - {time: 4.0, position: [0.60, 0.0, 0.718]}
claims:
  - !MinWallDistance {}
  - !EnergyBound {slack: 0.01}
"""


def test_a_trajectory_through_the_sphere_is_held_outside_it():
    """The end effector's target passes straight through the ball; the field holds link 7 outside."""
    log, claims, _ = run_scenario(loads_scenario(SCENARIO), None, progress=False, plots=False)
    by_name = {c.name: c for c in claims}
    assert by_name["min_wall_distance"].passed, by_name["min_wall_distance"].detail
    assert by_name["energy_bound"].passed, by_name["energy_bound"].detail
    ee = list(log["link_names"]).index("iiwa_link_7")
    d = log["wall_distance"][:, ee, 0]
    assert d.min() < 0.05  # it really came into the field's zone
    target_inside = np.linalg.norm(log["ee_desired_position"] - [0.52, 0.0, 0.718], axis=1) < 0.05
    assert target_inside.any()  # and its target really went through the ball


def test_a_bad_sphere_is_refused_with_one_line():
    from drake_energy_ctrl.config import ScenarioError

    with pytest.raises(ScenarioError, match=r"walls\[0\]\.shape\.radius: .*radius must be a finite number > 0"):
        loads_scenario(SCENARIO.replace("radius: 0.05", "radius: -1"))
