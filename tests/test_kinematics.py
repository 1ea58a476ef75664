"""The shared kinematics system against Drake's own MultibodyPlant queries."""

import numpy as np
import pytest

from pydrake.multibody.tree import JacobianWrtVariable

from drake_energy_ctrl.robot.kinematics import RobotKinematics
from drake_energy_ctrl.robot.model import FLANGE_FRAME, LINK_NAMES

from conftest import random_configuration


def _drake_jacobian(plant, ctx, frame, p_FP=np.zeros(3)):
    return plant.CalcJacobianSpatialVelocity(
        ctx, JacobianWrtVariable.kV, frame, p_FP, plant.world_frame(), plant.world_frame()
    )


@pytest.mark.parametrize("ee_frame", ["iiwa_link_7", FLANGE_FRAME])
def test_end_effector_jacobian_matches_drake(controller_plant, rng, ee_frame):
    kin_sys = RobotKinematics(controller_plant, LINK_NAMES, ee_frame)
    ctx = controller_plant.CreateDefaultContext()
    frame = controller_plant.GetFrameByName(ee_frame)
    for _ in range(10):
        q = random_configuration(rng, controller_plant)
        v = rng.normal(size=7)
        kin = kin_sys.compute(q, v)
        controller_plant.SetPositions(ctx, q)
        controller_plant.SetVelocities(ctx, v)
        np.testing.assert_allclose(kin.J_WE, _drake_jacobian(controller_plant, ctx, frame), atol=1e-12)
        X = frame.CalcPoseInWorld(ctx)
        np.testing.assert_allclose(kin.X_WE.GetAsMatrix4(), X.GetAsMatrix4(), atol=1e-12)
        np.testing.assert_allclose(kin.M, controller_plant.CalcMassMatrix(ctx), atol=1e-12)
        np.testing.assert_allclose(kin.Cv, controller_plant.CalcBiasTerm(ctx), atol=1e-12)
        np.testing.assert_allclose(kin.tau_g, controller_plant.CalcGravityGeneralizedForces(ctx), atol=1e-12)
        assert kin.T == pytest.approx(0.5 * v @ kin.M @ v)


def test_point_jacobians_match_drake(controller_plant, kinematics, rng):
    ctx = controller_plant.CreateDefaultContext()
    q = random_configuration(rng, controller_plant)
    kin = kinematics.compute(q, np.zeros(7))
    controller_plant.SetPositions(ctx, q)
    link_index = np.array([0, 2, 3, 5, 6, 6])
    p_LP = rng.normal(scale=0.1, size=(6, 3))
    p_WP = kin.point_positions(link_index, p_LP)
    Jv = kin.translational_jacobians(link_index, p_WP)
    for k, (i, p) in enumerate(zip(link_index, p_LP)):
        frame = controller_plant.GetBodyByName(LINK_NAMES[i]).body_frame()
        np.testing.assert_allclose(p_WP[k], frame.CalcPoseInWorld(ctx) @ p, atol=1e-12)
        np.testing.assert_allclose(Jv[k], _drake_jacobian(controller_plant, ctx, frame, p)[3:], atol=1e-12)


def test_kinematics_ports_need_only_their_inputs(kinematics):
    """No output depends on anything but position and velocity (no false loops)."""
    ctx = kinematics.CreateDefaultContext()
    kinematics.get_input_port(0).FixValue(ctx, np.zeros(7))
    kinematics.get_input_port(1).FixValue(ctx, np.zeros(7))
    p = kinematics.GetOutputPort("ee_position").Eval(ctx)
    np.testing.assert_allclose(p, [0.0, 0.0, 1.22], atol=1e-9)
    assert kinematics.GetOutputPort("link_positions").Eval(ctx).shape == (21,)
    for i in range(kinematics.num_output_ports()):
        for j in range(kinematics.num_input_ports()):
            assert kinematics.HasDirectFeedthrough(j, i)
