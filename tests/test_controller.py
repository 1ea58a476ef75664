"""The controller diagram on its own: built from the term registry, NaN states, gravity only when asked."""

import numpy as np
import pytest

from pydrake.common.value import AbstractValue

from drake_energy_ctrl.control.controller import EXPORTED_OUTPUTS, LOGGED_OUTPUTS, ControllerParameters, EnergyAwareController
from drake_energy_ctrl.wiring.logs import SIGNALS
from drake_energy_ctrl.robot.model import joint_limits
from drake_energy_ctrl.control.terms import TERMS, TORQUE_TERMS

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


#: The exported outputs before eq. (2) was built from the registry, in order (tau_bias, the bounded damping
#: injection's beta_printed, beta_max, P_excess and the field energy are new).
OUTPUTS_BEFORE = [
    "torque_commanded", "saturated", "fault", "tau_motion", "tau_damping", "tau_walls", "tau_jla", "tau_coriolis",
    "ee_position", "ee_desired_position", "F_E_W", "link_positions", "T", "U", "lambda", "E_total", "beta",
    "P_motion", "wall_distance", "sigma", "point_forces", "point_positions", "witness_points", "joint_limit_distance",
]


def test_exported_outputs_keep_their_names_and_order(controller_plant):
    new = ("tau_bias", "beta_printed", "beta_max", "P_excess", "V_walls", "V_jla", "E_fields")
    assert [n for n in EXPORTED_OUTPUTS if n not in new] == OUTPUTS_BEFORE
    assert list(EXPORTED_OUTPUTS)[-3:] == ["V_walls", "V_jla", "E_fields"]
    controller = EnergyAwareController(controller_plant, ControllerParameters())
    names = [controller.get_output_port(i).get_name() for i in range(controller.num_output_ports())]
    assert names == list(EXPORTED_OUTPUTS)
    assert [controller.get_input_port(i).get_name() for i in range(controller.num_input_ports())] == [
        "position", "velocity", "X_WD", "Kt_scale", "E_max_scale", "P_max_scale", "stiffness_scale"]


def test_the_diagram_follows_the_registry(controller_plant):
    controller = EnergyAwareController(controller_plant, ControllerParameters(), add_gravity=True)
    systems = controller.systems
    on = [t for t in TERMS if t.key in systems]
    assert [t.key for t in on] == [t.key for t in TERMS if t.name != "tau_bias"]
    for t in on:
        assert systems[t.key].get_name() == t.system_name
    # The sum: one input per term switched on, named after it, with its sign, then gravity.
    assert systems["sum"].terms == tuple((t.name, t.sign) for t in TORQUE_TERMS if t.key in systems) + (
        ("tau_gravity", 1.0),)
    assert [systems["sum"].get_input_port(i).get_name() for i in range(systems["sum"].num_input_ports())] == [
        "tau_motion", "tau_damping", "tau_walls", "tau_jla", "tau_coriolis", "tau_gravity"]


def test_log_signals_follow_the_registry():
    assert {k: v for k, v in SIGNALS.items() if v[0] == "controller"} == {
        k: ("controller", v) for k, v in LOGGED_OUTPUTS.items()}
    assert SIGNALS["link_positions"] == ("controller", "point_positions")
    assert SIGNALS["wall_force"] == ("controller", "point_forces")
    assert SIGNALS["tau_commanded"] == ("controller", "torque_commanded")
    assert "F_E_W" not in SIGNALS and all(t.name in SIGNALS for t in TORQUE_TERMS)


def test_limits_default_to_the_model(controller_plant):
    model = joint_limits(controller_plant)
    params = EnergyAwareController(controller_plant, ControllerParameters()).params
    np.testing.assert_array_equal(params.effort_limits, model.effort)
    np.testing.assert_allclose(params.joint_limits.q_lower, model.lower + 0.05, rtol=0, atol=1e-15)
    np.testing.assert_allclose(params.joint_limits.q_upper, model.upper - 0.05, rtol=0, atol=1e-15)
    given = ControllerParameters(effort_limits=np.full(7, 30.0))
    assert given.for_plant(controller_plant).effort_limits.tolist() == [30.0] * 7
    assert given.joint_limits is None  # for_plant returns a copy


def test_command_is_clipped_to_the_model_effort_limits(controller_plant, kinematics):
    controller = EnergyAwareController(controller_plant, ControllerParameters(bias_torque=np.full(7, 1e4)))
    tau = controller.GetOutputPort("torque_commanded").Eval(_context(controller, Q1, np.zeros(7), _X_WE(kinematics, Q1)))
    np.testing.assert_allclose(tau, joint_limits(controller_plant).effort, rtol=0, atol=1e-9)
