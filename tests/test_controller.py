"""The controller diagram on its own: NaN states, gravity only when asked."""

import numpy as np
import pytest

from pydrake.common.value import AbstractValue

from drake_energy_ctrl.controller import ControllerParameters, EnergyAwareController

from conftest import Q1


def _context(controller, q, v, X_WD):
    ctx = controller.CreateDefaultContext()
    controller.GetInputPort("position").FixValue(ctx, q)
    controller.GetInputPort("velocity").FixValue(ctx, v)
    if controller.HasInputPort("X_WD"):
        controller.GetInputPort("X_WD").FixValue(ctx, AbstractValue.Make(X_WD))
    return ctx


def _X_WE(kinematics, q):
    return kinematics.compute(q, np.zeros(7)).X_WE


@pytest.mark.parametrize("where", ["position", "velocity"])
def test_nan_state_commands_zero_torque(controller_plant, kinematics, where, caplog):
    controller = EnergyAwareController(controller_plant, ControllerParameters())
    q, v = Q1.copy(), np.full(7, 0.1)
    (q if where == "position" else v)[2] = np.nan
    ctx = _context(controller, q, v, _X_WE(kinematics, Q1))
    np.testing.assert_array_equal(controller.GetOutputPort("torque_commanded").Eval(ctx), np.zeros(7))
    assert controller.GetOutputPort("fault").Eval(ctx)[0] == 1.0
    assert "non-finite" in caplog.text


def test_gravity_is_added_only_for_a_robot_that_does_not_compensate_it(controller_plant, kinematics):
    plain = EnergyAwareController(controller_plant, ControllerParameters())
    with_g = EnergyAwareController(controller_plant, ControllerParameters(), add_gravity=True)
    X = _X_WE(kinematics, Q1)
    tau_plain = plain.GetOutputPort("torque_commanded").Eval(_context(plain, Q1, np.zeros(7), X))
    tau_g = with_g.GetOutputPort("torque_commanded").Eval(_context(with_g, Q1, np.zeros(7), X))
    # At the desired pose and at rest, the command is only gravity compensation (JLA is off here).
    np.testing.assert_allclose(tau_plain, 0.0, atol=1e-9)
    np.testing.assert_allclose(tau_g, -kinematics.compute(Q1, np.zeros(7)).tau_g, atol=1e-9)
