"""The monolithic reference (one LeafSystem) computes the diagram's torques.

``scripts/bench.py`` compares the controller diagram with this reference; the
comparison means something only if both compute the same control law.
"""

from pathlib import Path

import numpy as np
import pytest

from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform, RollPitchYaw

from drake_energy_ctrl.wiring.run_model import controller_parameters
from drake_energy_ctrl.constraints import PlaneWall, WallSet
from drake_energy_ctrl.control.controller import ControllerParameters, EnergyAwareController
from drake_energy_ctrl.robot.model import LINK_NAMES
from drake_energy_ctrl.config import load_scenario
from drake_energy_ctrl.control.terms.wall_fields import ConstrainedPoint

from conftest import Q1, random_configuration
from reference_controller import MonolithicController

SCENARIO = Path(__file__).resolve().parents[1] / "diagrams" / "scenario1_multi_wall.yaml"
TOL = 1e-9  # N m


def _eval(system, q, v, X_WD, port="torque_commanded"):
    ctx = system.CreateDefaultContext()
    system.GetInputPort("position").FixValue(ctx, q)
    system.GetInputPort("velocity").FixValue(ctx, v)
    if system.HasInputPort("X_WD"):
        system.GetInputPort("X_WD").FixValue(ctx, AbstractValue.Make(X_WD))
    return np.array(system.GetOutputPort(port).Eval(ctx))


def _states(rng, plant, count=12):
    """Near Q1 and anywhere, slow and fast (lambda < 1 and beta > 1 occur), links in and behind walls."""
    for k in range(count):
        q = Q1 + rng.normal(scale=0.3, size=7) if k % 2 else random_configuration(rng, plant)
        v = rng.normal(scale=0.05 + 0.3 * k, size=7)
        yield q, v


def _desired(kinematics, q, rng):
    X = RigidTransform(RollPitchYaw(rng.normal(scale=0.3, size=3)), rng.normal(scale=0.08, size=3))
    return kinematics.compute(q, np.zeros(7)).X_WE @ X


def _scenario1_params(plant):
    return controller_parameters(load_scenario(SCENARIO), plant)


def _rich_params(plant):
    """Coupling stiffness, zone damping on walls and joints, extra points, a partial acts_on."""
    walls = WallSet([PlaneWall([0, 0, 0.3], [0, 0.2, 1.0], "floor"), PlaneWall([0.45, 0, 0], [-1, 0, 0], "front")])
    points = [ConstrainedPoint(n, i) for i, n in enumerate(LINK_NAMES)]
    points += [ConstrainedPoint("iiwa_link_7/tip", 6, (0.0, 0.02, 0.1)), ConstrainedPoint("iiwa_link_4/p", 3, (0.05, 0, 0))]
    acts_on = np.ones((len(points), 2), dtype=bool)
    acts_on[:3, 1] = False
    return ControllerParameters(
        Kt=np.diag([1500.0, 2000.0, 2500.0]), Kc=np.array([[10.0, 2.0, 0], [2.0, -5.0, 1.0], [0, 1.0, 3.0]]),
        walls=walls, points=points, acts_on=acts_on, wall_zone_damping=400.0, joint_zone_damping=20.0,
    )


@pytest.mark.parametrize("make_params", [_scenario1_params, _rich_params])
@pytest.mark.parametrize("add_gravity", [False, True])
def test_monolithic_equals_diagram(controller_plant, kinematics, rng, make_params, add_gravity):
    params = make_params(controller_plant)
    diagram = EnergyAwareController(controller_plant, params, add_gravity=add_gravity)
    mono = MonolithicController(controller_plant, params, add_gravity=add_gravity)
    for q, v in _states(rng, controller_plant):
        X_WD = _desired(kinematics, q, rng)
        np.testing.assert_allclose(_eval(mono, q, v, X_WD), _eval(diagram, q, v, X_WD), rtol=0, atol=TOL)


def test_terms_equal_the_diagram_outputs(controller_plant, kinematics, rng):
    params = _rich_params(controller_plant)
    diagram = EnergyAwareController(controller_plant, params)
    mono = MonolithicController(controller_plant, params)
    names = ["tau_motion", "tau_damping", "tau_walls", "tau_jla", "tau_coriolis", "U", "T", "lambda", "E_total",
             "beta", "P_motion", "torque_commanded"]
    saw_scaled = saw_beta = False
    cases = [(q, v, _desired(kinematics, q, rng)) for q, v in _states(rng, controller_plant)]
    # A stretched spring moving the way it pulls: the spring injects power and beta > 1.
    X_WD = kinematics.compute(Q1, np.zeros(7)).X_WE @ RigidTransform([0.02, 0.0, 0.01])
    tau = mono.terms(Q1, np.zeros(7), X_WD)["tau_motion"]
    cases.append((Q1, 0.05 * tau / np.linalg.norm(tau), X_WD))
    for q, v, X_WD in cases:
        terms = mono.terms(q, v, X_WD)
        for name in names:
            np.testing.assert_allclose(np.atleast_1d(terms[name]), _eval(diagram, q, v, X_WD, name), atol=TOL,
                                       err_msg=name)
        saw_scaled |= terms["lambda"] < 1.0
        saw_beta |= terms["beta"] > 1.0
    assert saw_scaled and saw_beta  # the states exercise both branches


def test_manual_guidance_equals_diagram(controller_plant, rng):
    params = _scenario1_params(controller_plant)
    params.manual_guidance = True
    diagram = EnergyAwareController(controller_plant, params)
    mono = MonolithicController(controller_plant, params)
    assert not mono.HasInputPort("X_WD")
    for q, v in _states(rng, controller_plant, count=4):
        np.testing.assert_allclose(_eval(mono, q, v, None), _eval(diagram, q, v, None), atol=TOL)


def test_non_finite_state_commands_zero_torque(controller_plant, kinematics, caplog):
    mono = MonolithicController(controller_plant, ControllerParameters())
    q = Q1.copy()
    q[2] = np.nan
    tau = _eval(mono, q, np.zeros(7), kinematics.compute(Q1, np.zeros(7)).X_WE)
    np.testing.assert_array_equal(tau, np.zeros(7))
    assert "non-finite" in caplog.text
