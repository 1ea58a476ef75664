"""The speed-aware joint-limit brake (terms/joint_limit_field.py, kernels/jla.py)."""

import numpy as np
import pytest

from drake_energy_ctrl.constraints import JointLimitParameters
from drake_energy_ctrl.kernels.damping import inverse_diagonal
from drake_energy_ctrl.robot.model import joint_limits
from drake_energy_ctrl.control.terms.joint_limit_field import BRAKING_ONSET, JointLimitField, braking_torque
from drake_energy_ctrl.common.validation import ConfigError

from conftest import Q1, random_configuration

RHO = 0.5


@pytest.fixture(scope="module")
def setup(controller_plant):
    model = joint_limits(controller_plant)
    return JointLimitParameters.from_model_limits(model.lower, model.upper), model.effort


def test_inverse_diagonal_is_that_of_the_inverse(rng, controller_plant, kinematics):
    for _ in range(20):
        M = kinematics.compute(random_configuration(rng, controller_plant), np.zeros(7)).M
        np.testing.assert_allclose(inverse_diagonal(M), np.diag(np.linalg.inv(M)), rtol=1e-12)


def test_the_brake_is_zero_for_motions_the_field_handles(setup, kinematics):
    limits, effort = setup
    M = kinematics.compute(Q1, np.zeros(7)).M
    for i in range(7):
        for side, sign in ((limits.q_lower, -1.0), (limits.q_upper, 1.0)):
            q = Q1.copy()
            q[i] = side[i] - sign * 0.2  # at the zone's edge
            v = np.zeros(7)
            v[i] = sign * 0.25  # the scenarios' hands move joints at up to 0.25 rad/s
            assert braking_torque(limits, q, v, M, effort, RHO)[i] == 0.0
            assert braking_torque(limits, q, -v, M, effort, RHO)[i] == 0.0  # moving away: never


def test_the_brake_opposes_a_fast_approach_and_stays_within_the_effort(setup, rng, kinematics):
    limits, effort = setup
    M = kinematics.compute(Q1, np.zeros(7)).M
    m = 1.0 / inverse_diagonal(M)
    active = 0
    for _ in range(2000):
        i = int(rng.integers(7))
        lower = bool(rng.integers(2))
        s = rng.uniform(0.0, 0.4)
        q = Q1.copy()
        q[i] = limits.q_lower[i] + limits.dq_min + s if lower else limits.q_upper[i] - limits.dq_min - s
        v = np.zeros(7)
        v[i] = (-1.0 if lower else 1.0) * rng.uniform(0.0, 3.0)
        tau = braking_torque(limits, q, v, M, effort, RHO)
        assert np.all(tau[np.arange(7) != i] == 0.0)
        assert tau[i] * v[i] <= 0.0  # dissipative
        assert abs(tau[i]) <= effort[i]
        r = 0.5 * m[i] * v[i] ** 2 / (RHO * effort[i] * s) if s > 0 else np.inf
        if r <= BRAKING_ONSET:
            assert tau[i] == 0.0
        elif r >= 1.0 and s > 0:  # from r = 1: the deceleration that stops the joint at dq_min
            assert abs(tau[i]) == pytest.approx(min(effort[i], m[i] * v[i] ** 2 / (2 * s)))
            active += 1
    assert active > 100


def test_braking_at_r_1_stops_a_free_joint_exactly_in_the_distance_left(setup, kinematics):
    """A lone joint of inertia m at r = 1 decelerated by the brake alone: r stays 1 and it stops at dq_min."""
    limits, effort = setup
    M = kinematics.compute(Q1, np.zeros(7)).M
    i = 1
    m = 1.0 / inverse_diagonal(M)[i]
    s0 = 0.15
    v0 = np.sqrt(2 * RHO * effort[i] * s0 / m)  # r = 1
    q = Q1.copy()
    q[i] = limits.q_lower[i] + limits.dq_min + s0
    v = np.zeros(7)
    v[i] = -v0
    h = 1e-5
    for _ in range(200000):
        if v[i] >= 0.0:
            break
        a = braking_torque(limits, q, v, M, effort, RHO)[i] / m
        v[i] += a * h
        q[i] += v[i] * h
    assert v[i] >= 0.0
    assert 0.0 <= q[i] - limits.q_lower[i] - limits.dq_min < 0.01 * s0


def test_a_broken_state_reaches_the_torque(setup, kinematics):
    limits, effort = setup
    M = kinematics.compute(Q1, np.zeros(7)).M
    v = np.full(7, np.nan)
    assert np.all(np.isnan(braking_torque(limits, Q1, v, M, effort, RHO)))
    assert np.all(np.isnan(braking_torque(limits, Q1, np.ones(7), np.full((7, 7), np.nan), effort, RHO)))


@pytest.mark.parametrize("braking, effort, line", [
    (1.0, None, "joint_limits.braking: a share of the effort limits below 1"),
    (-0.1, None, "joint_limits.braking: must be >= 0"),
    (0.5, None, "joint_limits.braking: the brake needs the effort limits"),
    (0.5, np.zeros(7), "effort_limits: 7 finite values > 0"),
])
def test_bad_brakes_are_refused_in_one_line(setup, braking, effort, line):
    limits, _ = setup
    with pytest.raises(ConfigError) as e:
        JointLimitField(limits, braking=braking, effort_limits=effort)
    assert str(e.value).startswith(line)


THROW = """
name: joint_throw
duration: 1.6
robot: !Sim {friction: !NoFriction {}}
q0: [0.0, 0.5, 0.0, -1.2, 0.0, 0.8, 0.0]
controller: {mode: manual_guidance}
joint_limits: {braking: %s}
pushes:
  - !JointPush {name: throw, joint: iiwa_joint_2, torque: 60.0, start: 0.1, ramp: 0.05, hold: 0.3, release: 0.05}
figures: []
"""


def _throw(braking):
    from drake_energy_ctrl.studies.run import run_scenario
    from drake_energy_ctrl.config import loads_scenario

    log, _, _ = run_scenario(loads_scenario(THROW % braking), None, progress=False, plots=False)
    return np.abs(np.asarray(log["v"])[:, 1]).max(), np.asarray(log["joint_limit_distance"])[:, 1].min()


def test_a_joint_thrown_at_its_limit_stops_before_it_with_the_brake():
    """A push of 60 N m for 0.3 s throws joint 2 (frictionless, no spring) at its upper limit at 2.7 rad/s."""
    speed, margin = _throw(0.0)
    assert speed > 2.5 and margin < 0.0  # the field alone (eqs. 23-24) lets it through
    speed, margin = _throw(RHO)
    assert speed > 2.5 and margin > 0.02
