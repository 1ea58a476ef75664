"""The energy scaler (eqs. 10-12): lambda and E_total."""

import numpy as np
import pytest

from pydrake.common.value import AbstractValue

from drake_energy_ctrl.control.terms.energy_scaler import EnergyScaler, energy_scale
from drake_energy_ctrl.common.validation import ConfigError

from conftest import Q1


@pytest.mark.parametrize(
    "T, U, expected",
    [
        (0.0, 0.0, 1.0),  # at rest at the desired pose
        (0.5, 1.5, 1.0),  # exactly E_max
        (0.0, 4.0, 0.5),  # spring only: U scaled to E_max
        (1.0, 2.0, 0.5),
        (2.0, 1.0, 0.0),  # T = E_max: the spring lets go
        (3.0, 1.0, 0.0),  # T > E_max: clamped to 0, never negative
        (2.5, 0.0, 0.0),  # no spring energy, T above E_max
        (float("nan"), 1.0, 0.0),
        (0.0, float("inf"), 0.0),
    ],
)
def test_energy_scale_edge_cases(T, U, expected):
    assert energy_scale(T, U, 2.0) == pytest.approx(expected)


def test_scaled_energy_never_exceeds_limit(rng):
    for _ in range(1000):
        T, U = rng.uniform(0, 3), rng.uniform(0, 5)
        lam = energy_scale(T, U, 2.0)
        assert 0.0 <= lam <= 1.0
        if T <= 2.0:
            assert T + lam * U <= 2.0 + 1e-12


def test_system_outputs(kinematics):
    scaler = EnergyScaler(E_max=2.0)
    v = np.full(7, 0.3)
    kin = kinematics.compute(Q1, v)
    ctx = scaler.CreateDefaultContext()
    scaler.GetInputPort("kinematics").FixValue(ctx, AbstractValue.Make(kin))
    scaler.GetInputPort("potential_energy").FixValue(ctx, [3.0])
    T = 0.5 * v @ kin.M @ v
    lam = (2.0 - T) / 3.0
    assert 0 < lam < 1
    assert scaler.GetOutputPort("lambda").Eval(ctx)[0] == pytest.approx(lam)
    assert scaler.GetOutputPort("kinetic_energy").Eval(ctx)[0] == pytest.approx(T)
    assert scaler.GetOutputPort("E_total").Eval(ctx)[0] == pytest.approx(2.0)


@pytest.mark.parametrize("E_max", [0.0, -1.0, float("nan")])
def test_bad_energy_limit_is_refused(E_max):
    with pytest.raises(ConfigError, match="controller.E_max"):
        EnergyScaler(E_max)
