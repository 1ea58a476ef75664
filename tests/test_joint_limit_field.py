"""The joint-limit field system (eqs. 23-24)."""

import numpy as np
import pytest

from pydrake.common.value import AbstractValue

from drake_energy_ctrl.constraints import JointLimitParameters
from drake_energy_ctrl.robot.model import joint_limits
from drake_energy_ctrl.control.terms.joint_limit_field import JointLimitField


def _out(system, kin, port):
    ctx = system.CreateDefaultContext()
    system.GetInputPort("kinematics").FixValue(ctx, AbstractValue.Make(kin))
    return system.GetOutputPort(port).Eval(ctx)


def test_reference_torques_at_both_limits(kinematics, controller_plant):
    model = joint_limits(controller_plant)
    params = JointLimitParameters.from_model_limits(model.lower, model.upper, 0.05)
    field = JointLimitField(params)
    q = np.zeros(7)
    q[1] = params.q_lower[1] + 0.1  # 12.5 N m pushing up
    q[3] = params.q_upper[3] - 0.05  # 150 N m pushing down
    q[5] = params.q_upper[5] - 0.2  # at the activation distance: 0
    tau = _out(field, kinematics.compute(q, np.zeros(7)), "torque")
    np.testing.assert_allclose(tau, [0, 12.5, 0, -150.0, 0, 0, 0], rtol=1e-9, atol=1e-12)
    d = _out(field, kinematics.compute(q, np.zeros(7)), "joint_limit_distance")
    np.testing.assert_allclose(d[[1, 3, 5]], [0.1, 0.05, 0.2])


def test_controller_limits_sit_inside_the_model_limits(controller_plant):
    model = joint_limits(controller_plant)
    params = JointLimitParameters.from_model_limits(model.lower, model.upper, 0.05)
    np.testing.assert_allclose(params.q_lower, model.lower + 0.05)
    np.testing.assert_allclose(params.q_upper, model.upper - 0.05)


def test_zone_damping_opposes_motion_towards_the_limit(kinematics, controller_plant):
    model = joint_limits(controller_plant)
    params = JointLimitParameters.from_model_limits(model.lower, model.upper, 0.05)
    q = np.zeros(7)
    q[1] = params.q_upper[1] - 0.1
    v = np.zeros(7)
    v[1] = 0.5
    plain = _out(JointLimitField(params), kinematics.compute(q, v), "torque")
    damped = _out(JointLimitField(params, zone_damping=10.0), kinematics.compute(q, v), "torque")
    assert damped[1] - plain[1] == pytest.approx(-5.0)  # half way into the zone: the ramp's full weight
    q[1] = params.q_upper[1] - 0.15  # a quarter into the zone: half the weight
    plain = _out(JointLimitField(params), kinematics.compute(q, v), "torque")
    damped = _out(JointLimitField(params, zone_damping=10.0), kinematics.compute(q, v), "torque")
    assert damped[1] - plain[1] == pytest.approx(-2.5)
    away = _out(JointLimitField(params, zone_damping=10.0), kinematics.compute(q, -v), "torque")
    assert away[1] == pytest.approx(plain[1])


@pytest.mark.parametrize("zone_damping", [0.0, 10.0])
def test_compiled_kernels_equal_the_numpy_forms(controller_plant, zone_damping):
    """kernels/jla.py against JointLimitParameters' numpy forms, at random states in and beyond the limits."""
    from drake_energy_ctrl.control.terms.field_energy import FieldEnergy
    from drake_energy_ctrl.control.terms.joint_limit_field import joint_limit_field_torque

    model = joint_limits(controller_plant)
    params = JointLimitParameters.from_model_limits(model.lower, model.upper, 0.05, q_activation_lower=0.2,
                                                    q_activation_upper=0.3)
    field = JointLimitField(params, zone_damping=zone_damping)
    energy = FieldEnergy(np.zeros((1, 1), bool), 10.0, 0.05, 2.0, 1e-3, params)
    rng = np.random.default_rng(3)
    inside = 0
    for _ in range(500):
        q = rng.uniform(model.lower - 0.02, model.upper + 0.02)
        v = rng.normal(size=7)
        tau = field.torque(q, v)
        np.testing.assert_allclose(tau, joint_limit_field_torque(params, q, v, zone_damping), rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(field.distance(q), params.distance(q), rtol=0, atol=1e-15)
        assert energy.joint_limit_energy(q) == pytest.approx(float(np.sum(params.potential(q))), rel=1e-12, abs=1e-15)
        inside += int(np.any(tau != 0.0))
    assert inside > 100  # the states reach the zones (and beyond the limits, where the torque is held)


def test_compiled_kernels_keep_a_nan_state(controller_plant):
    """A NaN joint state gives NaN torque, distance and energy, so the torque sum sees the fault."""
    from drake_energy_ctrl.control.terms.field_energy import FieldEnergy

    model = joint_limits(controller_plant)
    params = JointLimitParameters.from_model_limits(model.lower, model.upper, 0.05)
    q = np.zeros(7)
    q[2] = np.nan
    for c in (0.0, 10.0):
        assert np.isnan(JointLimitField(params, zone_damping=c).torque(q, np.ones(7))[2])
    assert np.isnan(JointLimitField(params).distance(q)[2])
    assert np.isnan(FieldEnergy(np.zeros((1, 1), bool), 10.0, 0.05, 2.0, 1e-3, params).joint_limit_energy(q))
