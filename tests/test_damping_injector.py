"""The damping injector (eqs. 13-15): beta, P_motion and tau_damping."""

import numpy as np
import pytest

from pydrake.common.value import AbstractValue

from drake_energy_ctrl.control.terms.damping_injector import DampingInjector, damping_scale
from drake_energy_ctrl.common.validation import ConfigError

from conftest import Q1

B = 5.0 * np.eye(7)


def test_beta_is_one_below_power_limit():
    v = np.full(7, 0.1)
    beta, P = damping_scale(np.zeros(7), v, B, 0.5)
    assert beta == 1.0
    assert P == pytest.approx(-5 * 0.07)


def test_beta_limits_power_to_p_max(rng):
    for _ in range(200):
        v = rng.normal(scale=0.3, size=7)
        tau = rng.normal(scale=20, size=7)
        beta, P = damping_scale(tau, v, B, 0.5)
        net = tau @ v - beta * v @ B @ v
        if P > 0.5:
            assert beta > 1.0
            assert net == pytest.approx(0.5)
        else:
            assert beta == 1.0
            assert net <= 0.5 + 1e-12


def test_beta_at_rest_stays_one():
    beta, P = damping_scale(np.full(7, 50.0), np.zeros(7), B, 0.5)
    assert beta == 1.0 and P == 0.0


def test_system_outputs(kinematics):
    inj = DampingInjector(B, 0.5)
    v = np.full(7, 0.2)
    ctx = inj.CreateDefaultContext()
    inj.GetInputPort("kinematics").FixValue(ctx, AbstractValue.Make(kinematics.compute(Q1, v)))
    tau = np.full(7, 10.0)
    inj.GetInputPort("tau_motion").FixValue(ctx, tau)
    vBv = v @ B @ v
    beta = (tau @ v - 0.5) / vBv
    assert inj.GetOutputPort("beta").Eval(ctx)[0] == pytest.approx(beta)
    assert inj.GetOutputPort("P_motion").Eval(ctx)[0] == pytest.approx(tau @ v - vBv)
    np.testing.assert_allclose(inj.GetOutputPort("torque").Eval(ctx), beta * B @ v)


@pytest.mark.parametrize(
    "B_bad, P_max, field",
    [
        (np.diag([5, 5, 5, 5, 5, 5, 0.0]), 0.5, "controller.B: must be positive definite"),
        (np.diag([5, 5, 5, 5, 5, 5, -1.0]), 0.5, "controller.B: must be positive semi-definite"),
        (B, 0.0, "controller.P_max"),
    ],
)
def test_bad_damping_is_refused(B_bad, P_max, field):
    with pytest.raises(ConfigError, match=field):
        DampingInjector(B_bad, P_max)
