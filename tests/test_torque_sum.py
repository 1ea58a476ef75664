"""The sum of eq. (2): signs from the term registry, clipping to the effort limits and the NaN guard."""

import numpy as np
import pytest

from drake_energy_ctrl.control.terms import TORQUE_TERMS
from drake_energy_ctrl.control.terms.torque_sum import TorqueSum

LIMITS = np.array([176, 176, 110, 110, 110, 40, 40.0])
#: The five terms of eq. (2) the paper's controller sums, with their signs from the registry.
EQ2 = [(t.name, t.sign) for t in TORQUE_TERMS if t.name != "tau_bias"]


def _ctx(system, values):
    ctx = system.CreateDefaultContext()
    for name, value in values.items():
        system.GetInputPort(name).FixValue(ctx, value)
    return ctx


def _inputs(rng, scale=1.0, **over):
    names = ["tau_motion", "tau_damping", "tau_walls", "tau_jla", "tau_coriolis"]
    values = {n: rng.normal(scale=scale, size=7) for n in names}
    values.update(over)
    return values


def test_registry_signs_are_those_of_eq_2():
    assert EQ2 == [("tau_motion", 1), ("tau_damping", -1), ("tau_walls", 1), ("tau_jla", 1), ("tau_coriolis", 1)]


def test_signs_of_eq_2(rng):
    s = TorqueSum(LIMITS, EQ2)
    x = _inputs(rng)
    tau = s.GetOutputPort("torque_commanded").Eval(_ctx(s, x))
    np.testing.assert_allclose(
        tau, x["tau_motion"] - x["tau_damping"] + x["tau_walls"] + x["tau_jla"] + x["tau_coriolis"]
    )
    assert not s.HasInputPort("tau_gravity")


def test_gravity_only_when_asked(rng):
    s = TorqueSum(LIMITS, EQ2 + [("tau_gravity", 1.0)])
    x = _inputs(rng, tau_gravity=np.full(7, 2.0))
    base = sum(x[n] * sg for n, sg in [("tau_motion", 1), ("tau_damping", -1), ("tau_walls", 1), ("tau_jla", 1), ("tau_coriolis", 1)])
    np.testing.assert_allclose(s.GetOutputPort("torque_commanded").Eval(_ctx(s, x)), base + 2.0)


def test_clipping_to_effort_limits(rng):
    s = TorqueSum(LIMITS, EQ2)
    x = _inputs(rng, tau_jla=np.full(7, 500.0))
    ctx = _ctx(s, x)
    tau = s.GetOutputPort("torque_commanded").Eval(ctx)
    np.testing.assert_allclose(np.abs(tau), LIMITS)
    assert s.GetOutputPort("saturated").Eval(ctx)[0] == 1.0
    ok = _ctx(s, _inputs(rng))
    assert s.GetOutputPort("saturated").Eval(ok)[0] == 0.0


@pytest.mark.parametrize("bad", [np.nan, np.inf])
def test_non_finite_term_commands_zero_torque(rng, bad, caplog):
    s = TorqueSum(LIMITS, EQ2)
    walls = np.zeros(7)
    walls[3] = bad
    ctx = _ctx(s, _inputs(rng, scale=10, tau_walls=walls))
    np.testing.assert_array_equal(s.GetOutputPort("torque_commanded").Eval(ctx), np.zeros(7))
    assert s.GetOutputPort("fault").Eval(ctx)[0] == 1.0
    assert s.GetOutputPort("saturated").Eval(ctx)[0] == 0.0
    assert "non-finite" in caplog.text


def test_inputs_follow_the_terms_given_like_a_signed_adder(rng):
    s = TorqueSum(LIMITS, [("a", -1), ("b", 1), ("c", -1)])
    assert [s.get_input_port(i).get_name() for i in range(s.num_input_ports())] == ["a", "b", "c"]
    x = {n: rng.normal(size=7) for n in "abc"}
    np.testing.assert_array_equal(s.GetOutputPort("torque_commanded").Eval(_ctx(s, x)), -x["a"] + x["b"] - x["c"])
    one = TorqueSum(LIMITS, [("only", 1)])
    np.testing.assert_array_equal(one.GetOutputPort("torque_commanded").Eval(_ctx(one, {"only": x["a"]})), x["a"])


@pytest.mark.parametrize("terms", [[], [("a", 2.0)], [("a", 0.0)]])
def test_bad_terms_are_refused(terms):
    with pytest.raises(ValueError):
        TorqueSum(LIMITS, terms)
