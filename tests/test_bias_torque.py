"""The bias-torque term: the example of adding a term (its own file plus one line in ``terms.TERMS``)."""

import numpy as np
import pytest

from pydrake.common.value import AbstractValue
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantValueSource, ConstantVectorSource

from drake_energy_ctrl.analysis import plots
from drake_energy_ctrl.control.controller import EXPORTED_OUTPUTS, ControllerParameters, EnergyAwareController
from drake_energy_ctrl.wiring.logs import SIGNALS, add_loggers
from drake_energy_ctrl.control.terms import TERMS, TORQUE_TERMS
from drake_energy_ctrl.control.terms.bias_torque import BiasTorque
from drake_energy_ctrl.common.validation import ConfigError

from conftest import Q1
from reference_controller import MonolithicController

BIAS = np.array([1.0, -2.0, 0.5, 0.0, 3.0, -0.25, 0.125])


def _eval(system, q, v, X_WD, port="torque_commanded"):
    ctx = system.CreateDefaultContext()
    system.GetInputPort("position").FixValue(ctx, q)
    system.GetInputPort("velocity").FixValue(ctx, v)
    system.GetInputPort("X_WD").FixValue(ctx, AbstractValue.Make(X_WD))
    return np.array(system.GetOutputPort(port).Eval(ctx))


def _desired(kinematics):
    return kinematics.compute(Q1 + 0.05, np.zeros(7)).X_WE


def test_registered_with_a_plus_sign_after_the_terms_of_the_paper():
    (term,) = [t for t in TERMS if t.name == "tau_bias"]
    assert term.sign == 1.0 and TORQUE_TERMS[-1] is term
    assert term.is_enabled(ControllerParameters(bias_torque=BIAS)) and not term.is_enabled(ControllerParameters())


def test_in_the_sum_with_its_sign(controller_plant, kinematics):
    v = np.full(7, 0.05)
    off = EnergyAwareController(controller_plant, ControllerParameters())
    on = EnergyAwareController(controller_plant, ControllerParameters(bias_torque=BIAS))
    X_WD = _desired(kinematics)
    tau_off, tau_on = _eval(off, Q1, v, X_WD), _eval(on, Q1, v, X_WD)
    assert np.all(np.abs(tau_off) + np.abs(BIAS) < off.params.effort_limits)  # no clip in the way
    np.testing.assert_allclose(tau_on - tau_off, BIAS, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(_eval(on, Q1, v, X_WD, "tau_bias"), BIAS)
    assert ("tau_bias", 1.0) in on.systems["sum"].terms


def test_off_by_default_not_built_and_exported_as_zero(controller_plant, kinematics):
    off = EnergyAwareController(controller_plant, ControllerParameters())
    assert "bias" not in off.systems and not off.systems["sum"].HasInputPort("tau_bias")
    np.testing.assert_array_equal(_eval(off, Q1, np.zeros(7), _desired(kinematics), "tau_bias"), np.zeros(7))
    assert list(EXPORTED_OUTPUTS).index("tau_bias") == list(EXPORTED_OUTPUTS).index("tau_coriolis") + 1


def test_reference_controller_sums_it_too(controller_plant, kinematics, rng):
    params = ControllerParameters(bias_torque=BIAS)
    diagram, mono = EnergyAwareController(controller_plant, params), MonolithicController(controller_plant, params)
    X_WD = _desired(kinematics)
    for _ in range(3):
        q, v = Q1 + rng.normal(scale=0.2, size=7), rng.normal(scale=0.3, size=7)
        np.testing.assert_allclose(_eval(mono, q, v, X_WD), _eval(diagram, q, v, X_WD), rtol=0, atol=1e-9)
        np.testing.assert_array_equal(mono.terms(q, v, X_WD)["tau_bias"], BIAS)


def test_logged(controller_plant, kinematics):
    assert SIGNALS["tau_bias"] == ("controller", "tau_bias")
    b = DiagramBuilder()
    ctrl = b.AddNamedSystem("controller", EnergyAwareController(controller_plant, ControllerParameters(bias_torque=BIAS)))
    for name, value in (("position", Q1), ("velocity", np.zeros(7))):
        b.Connect(b.AddSystem(ConstantVectorSource(value)).get_output_port(), ctrl.GetInputPort(name))
    X_WD = b.AddSystem(ConstantValueSource(AbstractValue.Make(_desired(kinematics))))
    b.Connect(X_WD.get_output_port(), ctrl.GetInputPort("X_WD"))

    class Built:  # the parts of builder.BuiltDiagram that add_loggers reads
        controller, station, pushes, hands = ctrl, None, None, None

    loggers = add_loggers(b, Built, 0.01)
    diagram = b.Build()
    sim = Simulator(diagram)
    sim.AdvanceTo(0.05)
    data = loggers["tau_bias"].FindLog(sim.get_context()).data()  # (7, N)
    assert data.shape[1] >= 5
    np.testing.assert_array_equal(data, np.tile(BIAS[:, None], (1, data.shape[1])))


def test_shows_in_the_torque_panel():
    assert plots._TORQUE_TERMS == ("tau_commanded", "tau_motion", "tau_damping", "tau_walls", "tau_jla",
                                   "tau_coriolis", "tau_bias")


@pytest.mark.parametrize("bad", [[1.0, np.nan, 0, 0, 0, 0, 0], np.zeros((7, 1))])
def test_bad_bias_is_refused(bad):
    with pytest.raises(ConfigError, match="controller.bias_torque"):
        BiasTorque(bad)
