"""The wall-field system (eqs. 16-22) on the real controller plant."""

import numpy as np
import pytest

from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform

from drake_energy_ctrl.constraints import PlaneWall, RectangleWall, WallSet
from drake_energy_ctrl.robot.kinematics import KinematicsData
from drake_energy_ctrl.robot.model import LINK_NAMES
from drake_energy_ctrl.control.terms.wall_fields import ConstrainedPoint, WallFields

from conftest import Q1, random_configuration

POINTS = [ConstrainedPoint(n, i) for i, n in enumerate(LINK_NAMES)]


def _eval(system, kin, port):
    ctx = system.CreateDefaultContext()
    system.GetInputPort("kinematics").FixValue(ctx, AbstractValue.Make(kin))
    return system.GetOutputPort(port).Eval(ctx)


def _plane_below(z, name="floor"):
    return PlaneWall([0, 0, z], [0, 0, 1.0], name)


def test_force_on_link7_is_sigma_l_d_along_normal(kinematics):
    kin = kinematics.compute(Q1, np.zeros(7))
    z7 = kin.p_WL[6, 2]
    wall = _plane_below(z7 - 0.02)  # link 7 origin 2 cm above
    acts = np.zeros((7, 1), dtype=bool)
    acts[6, 0] = True
    fields = WallFields(WallSet([wall]), POINTS, acts)
    forces = _eval(fields, kin, "point_forces").reshape(7, 3)
    np.testing.assert_allclose(forces[6], [0, 0, 90.0], rtol=1e-9)  # Table I parameters: 90 N at 2 cm
    np.testing.assert_allclose(forces[:6], 0)
    sigma = _eval(fields, kin, "sigma").reshape(7, 1)
    assert sigma[6, 0] == pytest.approx(0.5 * (1 / 0.02 - 1 / 0.05) ** 2)
    tau = _eval(fields, kin, "torque")
    Jv = kin.translational_jacobians(np.array([6]), kin.p_WL[[6]])[0]
    np.testing.assert_allclose(tau, Jv.T @ [0, 0, 90.0], atol=1e-9)


def test_field_is_zero_outside_the_activation_zone(kinematics):
    kin = kinematics.compute(Q1, np.zeros(7))
    fields = WallFields(WallSet([_plane_below(kin.p_WL[:, 2].min() - 0.0501)]), POINTS, np.ones((7, 1), bool))
    np.testing.assert_array_equal(_eval(fields, kin, "torque"), np.zeros(7))
    np.testing.assert_array_equal(_eval(fields, kin, "sigma"), np.zeros(7))


def test_torque_pushes_the_point_away_from_the_wall(kinematics, controller_plant, rng):
    """The field does negative work on a motion towards the wall: tau . (J^T u) > 0."""
    for _ in range(20):
        q = random_configuration(rng, controller_plant)
        kin = kinematics.compute(q, np.zeros(7))
        k = rng.integers(2, 7)  # links 1 and 2 sit on joint 1's axis
        wall = _plane_below(kin.p_WL[k, 2] - rng.uniform(0.002, 0.049))
        acts = np.zeros((7, 1), bool)
        acts[k] = True
        tau = _eval(WallFields(WallSet([wall]), POINTS, acts), kin, "torque")
        Jv = kin.translational_jacobians(np.array([k]), kin.p_WL[[k]])[0]
        # tau = |f| J^T n, so moving the joints along J^T n raises the point.
        g = Jv.T @ np.array([0, 0, 1.0])
        assert np.linalg.norm(g) > 1e-3
        assert tau @ g > 0
        np.testing.assert_allclose(tau / np.linalg.norm(tau), g / np.linalg.norm(g), atol=1e-9)


def test_points_behind_the_wall_are_pushed_out_with_the_saturated_force(kinematics):
    kin = kinematics.compute(Q1, np.zeros(7))
    wall = _plane_below(kin.p_WL[6, 2] + 0.01)  # link 7 is 1 cm behind
    acts = np.zeros((7, 1), bool)
    acts[6] = True
    fields = WallFields(WallSet([wall]), POINTS, acts, d_min=1e-3)
    f = _eval(fields, kin, "point_forces").reshape(7, 3)[6]
    held = 10 * 1e-3 * 0.5 * (1 / 1e-3 - 1 / 0.05) ** 2
    np.testing.assert_allclose(f, [0, 0, held], rtol=1e-9)
    assert _eval(fields, kin, "wall_distance").reshape(7, 1)[6, 0] == pytest.approx(-0.01)


def test_two_walls_meeting_at_an_edge_both_push(kinematics):
    """C1 and C2 of scenario 1 (diagrams/scenario1_multi_wall.yaml) fence their corner together."""
    C1 = RectangleWall.from_corners([[0.5, -1, 0], [0.5, -1, 0.9], [0.5, 1, 0.9], [0.5, 1, 0]], "C1")
    C2 = RectangleWall.from_corners([[0.5, -1, 0.9], [-1, -1, 0.9], [-1, 1, 0.9], [0.5, 1, 0.9]], "C2")
    np.testing.assert_allclose(C1.normal, [-1, 0, 0])
    np.testing.assert_allclose(C2.normal, [0, 0, -1])

    # One link (its joint turns about z through the link origin) whose origin sits at the corner, 2 cm in
    # front of both walls: a hand-built KinematicsData of a one-joint robot.
    kin = KinematicsData(q=np.zeros(1), v=np.zeros(1), p_WL=np.array([[0.48, 0.0, 0.88]]), R_WL=np.eye(3)[None],
                         X_WE=RigidTransform(), J_WE=np.zeros((6, 1)), M=np.eye(1), Cv=np.zeros(1),
                         tau_g=np.zeros(1), T=0.0)

    fields = WallFields(WallSet([C1, C2]), [ConstrainedPoint("p", 0)], np.ones((1, 2), bool), num_joints=1)
    ctx = fields.CreateDefaultContext()
    fields.GetInputPort("kinematics").FixValue(ctx, AbstractValue.Make(kin))
    f = fields.GetOutputPort("point_forces").Eval(ctx)
    np.testing.assert_allclose(f, [-90.0, 0, -90.0], rtol=1e-9)


def test_zone_damping_only_removes_energy(kinematics, controller_plant, rng):
    for _ in range(20):
        q = random_configuration(rng, controller_plant)
        v = rng.normal(scale=0.5, size=7)
        kin = kinematics.compute(q, v)
        wall = _plane_below(kin.p_WL[3:, 2].min() - 0.02)
        plain = WallFields(WallSet([wall]), POINTS, np.ones((7, 1), bool))
        damped = WallFields(WallSet([wall]), POINTS, np.ones((7, 1), bool), zone_damping=400.0)
        extra = _eval(damped, kin, "torque") - _eval(plain, kin, "torque")
        assert extra @ v <= 1e-12


def test_bad_parameters_are_refused():
    walls = WallSet([_plane_below(0.0)])
    with pytest.raises(ValueError, match="activation"):
        WallFields(walls, POINTS, np.ones((7, 1), bool), activation_distance=0.0)
    with pytest.raises(ValueError, match="stiffness"):
        WallFields(walls, POINTS, np.ones((7, 1), bool), stiffness=-1.0)
    with pytest.raises(ValueError, match="gamma"):
        WallFields(walls, POINTS, np.ones((7, 1), bool), gamma=0.0)
