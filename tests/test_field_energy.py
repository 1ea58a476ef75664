"""The energy the fields store: closed-form potentials, the FieldEnergy system, and count_fields.

The potentials are checked against their forces, never against themselves:
V_walls and V_jla against Gauss-Legendre quadrature of the wall force (eq. 20)
and the joint-limit torque (eq. 23), and -dV/dd (-dV/dq) against the force
(torque) by central differences, in the saturated region too.  In closed loop,
the logged V_walls is recomputed from the logged wall distances, E_fields is
the sum of its logged parts, and with ``energy: {count_fields: true}`` a run
whose spring pulls a link into a wall keeps E_fields at or below E_max, where
the paper's accounting lets it exceed E_max.
"""

import numpy as np
import pytest

from pydrake.common.value import AbstractValue

from drake_energy_ctrl.constraints import JointLimitParameters
from drake_energy_ctrl.constraints.potential import joint_limit_potential, wall_field, wall_potential
from drake_energy_ctrl.config import ScenarioError, loads_scenario
from drake_energy_ctrl.control.terms.energy_scaler import EnergyScaler, energy_scale
from drake_energy_ctrl.control.terms.field_energy import FieldEnergy
from drake_energy_ctrl.common.validation import ConfigError

from conftest import Q1

X, L, D_MIN = 0.05, 10.0, 1e-3
GAMMAS = (0.5, 1.0, 1.5, 2.0, 2.5, 3.0, 3.7, 6.0)
_NODES, _WEIGHTS = np.polynomial.legendre.leggauss(64)


def _gauss(f, a, b):
    s = 0.5 * (b - a) * _NODES + 0.5 * (a + b)
    return 0.5 * (b - a) * float(np.sum(_WEIGHTS * f(s)))


def _work_of_wall_force(d, gamma):
    """Integral of eq. 20's force from d to x: 24 geometric pieces up to x/2, then s = x - u^2 up to x
    (the force falls like (x - s)^gamma there, smooth in u), plus the held force below d_min."""
    force = lambda s: wall_field(s, X, 1 / X, L, gamma, D_MIN)[1]  # noqa: E731
    a = max(d, D_MIN)
    total = 0.0
    if a < X / 2:
        edges = np.geomspace(a, X / 2, 25)
        total += sum(_gauss(force, lo, hi) for lo, hi in zip(edges[:-1], edges[1:]))
    u_top = np.sqrt(X - max(a, X / 2))
    total += _gauss(lambda u: force(X - u * u) * 2 * u, 0.0, u_top)
    return total + float(force(np.array(D_MIN))) * max(0.0, D_MIN - d)


@pytest.mark.parametrize("gamma", GAMMAS)
def test_wall_potential_is_the_work_of_the_wall_force(gamma):
    # Both halves of the closed form (t0 = d / x below and above 1/2), the saturated region, behind the wall.
    for d in (-0.01, 0.0, 0.0005, D_MIN, 0.002, 0.01, 0.0249, 0.025, 0.0251, 0.04, 0.049, 0.04999):
        expected = _work_of_wall_force(d, gamma)
        assert wall_potential(d, X, L, gamma, D_MIN) == pytest.approx(expected, rel=1e-9, abs=1e-300), d
    assert wall_potential(X, X, L, gamma, D_MIN) == 0.0
    assert wall_potential(0.07, X, L, gamma, D_MIN) == 0.0


def test_gamma_2_is_the_elementary_integral():
    d = np.array([0.002, 0.01, 0.03, 0.045])
    elementary = L / 2 * (np.log(X / d) - 2 * (1 - d / X) + (1 - d**2 / X**2) / 2)
    np.testing.assert_allclose(wall_potential(d, X, L, 2.0, D_MIN), elementary, rtol=1e-12)


@pytest.mark.parametrize("gamma", GAMMAS)
def test_minus_the_slope_of_the_wall_potential_is_the_force(gamma):
    h = 1e-7
    d = np.array([-0.005, 0.0003, 0.0015, 0.004, 0.012, 0.02, 0.026, 0.035, 0.047])
    slope = (wall_potential(d + h, X, L, gamma, D_MIN) - wall_potential(d - h, X, L, gamma, D_MIN)) / (2 * h)
    force = wall_field(d, X, 1 / X, L, gamma, D_MIN)[1]
    np.testing.assert_allclose(-slope, force, rtol=1e-5)
    # Continuous at d_min and at x (the saturated line joins the curve, the curve reaches 0).
    # The jump over 2 eps is what the held force does over it, no more.
    eps = 1e-12
    for at in (D_MIN, X):
        f = float(np.max(wall_field(np.array([at - eps, at + eps]), X, 1 / X, L, gamma, D_MIN)[1]))
        jump = wall_potential(at - eps, X, L, gamma, D_MIN) - wall_potential(at + eps, X, L, gamma, D_MIN)
        assert 0.0 <= jump <= 2 * eps * f * 1.01 + 1e-12 * wall_potential(at, X, L, gamma, D_MIN), (at, jump)


def test_wall_potential_per_wall_and_masked():
    d = np.array([[0.01, 0.02], [0.03, 0.001]])  # points x walls
    x, l = np.array([0.05, 0.04]), np.array([10.0, 20.0])
    mask = np.array([[True, False], [True, True]])
    v = wall_potential(d, x, l, 2.0, D_MIN, mask)
    assert v[0, 1] == 0.0
    for p, w in ((0, 0), (1, 0), (1, 1)):
        assert v[p, w] == pytest.approx(wall_potential(d[p, w], x[w], l[w], 2.0, D_MIN), rel=1e-14)


LIMITS = JointLimitParameters(np.full(7, -2.0), np.full(7, 2.0), 0.2, 0.3, omega=0.025, dq_min=1e-3)


def test_joint_limit_potential_is_the_work_of_the_torque():
    for qa in (0.2, 0.3):
        torque = lambda s: LIMITS.omega / s**2 * (1 / s - 1 / qa)  # noqa: E731, eq. 23's magnitude
        for d in (-0.02, 0.0005, 0.001, 0.01, 0.09, 0.15, 0.199):
            a = max(d, LIMITS.dq_min)
            edges = np.geomspace(a, qa, 25)
            expected = sum(_gauss(torque, lo, hi) for lo, hi in zip(edges[:-1], edges[1:]) if hi > lo)
            expected += torque(LIMITS.dq_min) * max(0.0, LIMITS.dq_min - d)
            got = float(joint_limit_potential(d, qa, LIMITS.omega, LIMITS.dq_min))
            assert got == pytest.approx(expected, rel=1e-9), (qa, d)
        assert float(joint_limit_potential(qa + 0.1, qa, LIMITS.omega, LIMITS.dq_min)) == 0.0


def test_minus_the_gradient_of_the_joint_limit_potential_is_eq_23(rng):
    h = 1e-7
    for _ in range(50):
        # Inside both zones, between them, beyond a limit.
        q = rng.choice([-2.05, -1.95, -1.85, 0.0, 1.8, 1.9, 1.999, 2.03], size=7) + rng.uniform(-0.01, 0.01, 7)
        # Joint by joint (V is separable), so that a saturated joint's 1e5 J does not drown the others' slopes.
        grad = np.array([(LIMITS.potential(q + h * e)[i] - LIMITS.potential(q - h * e)[i]) / (2 * h)
                         for i, e in enumerate(np.eye(7))])
        np.testing.assert_allclose(-grad, LIMITS.torque(q), rtol=1e-5, atol=1e-9)
    assert np.all(LIMITS.potential(np.zeros(7)) == 0.0)
    off = JointLimitParameters(np.full(7, -2.0), np.full(7, 2.0), omega=0.0)
    assert np.all(off.potential(np.full(7, 1.9)) == 0.0)


def test_the_system_sums_the_fields_and_the_controller_energy(kinematics):
    acts_on = np.array([[True, False], [True, True], [False, True]])
    energy = FieldEnergy(acts_on, [10.0, 20.0], [0.05, 0.04], 2.0, D_MIN, LIMITS)
    ctx = energy.CreateDefaultContext()
    q = Q1.copy()
    q[3] = -1.9  # joint 4 0.1 rad from its lower limit
    v = np.full(7, 0.2)
    kin = kinematics.compute(q, v)
    d = np.array([[0.01, 0.001], [0.03, 0.02], [0.0, 0.035]])  # (0, 1) and (2, 0) do not act: never counted
    energy.GetInputPort("kinematics").FixValue(ctx, AbstractValue.Make(kin))
    energy.GetInputPort("wall_distance").FixValue(ctx, d.reshape(-1))
    energy.GetInputPort("potential_energy").FixValue(ctx, [1.5])
    energy.GetInputPort("lambda").FixValue(ctx, [0.4])
    V_walls = sum(wall_potential(d[p, w], [0.05, 0.04][w], [10.0, 20.0][w], 2.0, D_MIN)
                  for p, w in ((0, 0), (1, 0), (1, 1), (2, 1)))
    V_jla = float(joint_limit_potential(0.1, 0.2, LIMITS.omega, LIMITS.dq_min))
    assert energy.GetOutputPort("V_walls").Eval(ctx)[0] == pytest.approx(V_walls, rel=1e-14)
    assert energy.GetOutputPort("V_jla").Eval(ctx)[0] == pytest.approx(V_jla, rel=1e-14) and V_jla > 0
    assert energy.GetOutputPort("V_fields").Eval(ctx)[0] == pytest.approx(V_walls + V_jla, rel=1e-14)
    T = 0.5 * v @ kin.M @ v
    assert energy.GetOutputPort("E_fields").Eval(ctx)[0] == pytest.approx(T + 0.4 * 1.5 + V_walls + V_jla, rel=1e-14)


# ---------------------------------------------------------------------------- the scaler's new input


@pytest.mark.parametrize(
    "T, U, V, expected",
    [
        (0.0, 1.0, 0.5, 1.0),  # everything fits
        (0.5, 3.0, 0.5, 1.0 / 3.0),  # the spring gets what T and the fields leave: (2 - 1) / 3
        (0.5, 1.0, 1.5, 0.0),  # T + V_fields = E_max: the spring lets go
        (0.5, 1.0, 4.0, 0.0),  # T + V_fields > E_max: clamped to 0
        (0.0, 0.0, 3.0, 0.0),  # no spring, fields above E_max: nothing to scale
        (0.0, 1.0, float("nan"), 0.0),  # a bad input releases the spring
        (0.0, 1.0, float("inf"), 0.0),
        (0.0, 1.0, -0.1, 0.0),  # a potential is never negative
    ],
)
def test_energy_scale_with_the_fields(T, U, V, expected):
    assert energy_scale(T, U, 2.0, V) == pytest.approx(expected)


def test_energy_scale_without_the_fields_is_unchanged(rng):
    for _ in range(200):
        T, U = rng.uniform(0, 3), rng.uniform(0, 5)
        assert energy_scale(T, U, 2.0, 0.0) == energy_scale(T, U, 2.0)


def test_the_scaler_reads_the_fields_only_when_asked(kinematics):
    plain, counting = EnergyScaler(2.0), EnergyScaler(2.0, count_fields=True)
    assert not plain.HasInputPort("field_energy") and counting.HasInputPort("field_energy")
    ctx = counting.CreateDefaultContext()
    v = np.full(7, 0.1)
    kin = kinematics.compute(Q1, v)
    T = 0.5 * v @ kin.M @ v
    counting.GetInputPort("kinematics").FixValue(ctx, AbstractValue.Make(kin))
    counting.GetInputPort("potential_energy").FixValue(ctx, [3.0])
    counting.GetInputPort("field_energy").FixValue(ctx, [0.8])
    assert counting.GetOutputPort("lambda").Eval(ctx)[0] == pytest.approx((2.0 - T - 0.8) / 3.0)
    assert counting.GetOutputPort("E_total").Eval(ctx)[0] == pytest.approx(2.0 - 0.8)  # E_total leaves V out
    counting.GetInputPort("field_energy").FixValue(ctx, [float("nan")])
    assert counting.GetOutputPort("lambda").Eval(ctx)[0] == 0.0


@pytest.mark.parametrize("bad", [1, "yes", None])
def test_count_fields_must_be_a_bool(bad):
    with pytest.raises(ConfigError, match="energy.count_fields"):
        EnergyScaler(2.0, count_fields=bad)


def test_a_scenario_with_a_bad_energy_section_is_refused_with_one_line():
    with pytest.raises(ScenarioError, match=r"energy.count_fields: .*must be") as e:
        loads_scenario("energy: {count_fields: 3}\n")
    assert "\n" not in str(e.value)
    with pytest.raises(ScenarioError, match="energy.count_field: unknown field"):
        loads_scenario("energy: {count_field: true}\n")


# ---------------------------------------------------------------------------- closed loop

#: Scenario 1's start, a plane 30 mm in front of link 7 and the desired point 74 mm behind it; joint 4
#: starts 0.144 rad from its lower limit (inside its zone), so both fields store energy from the start.
INTO_A_WALL = """
name: field_energy
duration: 2.0
q0: [0.0, -0.15, 0.0, -1.9, 0.0, 0.35, 0.0]
wall_field: {contact: origins}   # link 7's origin is driven into the plane (its body starts through it)
walls:
  - name: P
    shape: !Plane {point: [0.446, 0.0, 0.0], normal: [-1.0, 0.0, 0.0]}
    links: [iiwa_link_7]
trajectory:
  waypoints:
    - {time: 0.0, position: [0.416, 0.0, 0.718]}
    - {time: 0.6, position: [0.52, 0.0, 0.718]}
figures: []
energy: {count_fields: COUNT}
"""


def _run_into_a_wall(count_fields: bool):
    """A 2 s run of :data:`INTO_A_WALL` with the wall and the target placed relative to link 7's start."""
    from drake_energy_ctrl.studies.run import run_scenario

    from drake_energy_ctrl.robot.model import make_controller_plant
    from drake_energy_ctrl.robot.kinematics import RobotKinematics
    from drake_energy_ctrl.robot.model import LINK_NAMES

    scenario = loads_scenario(INTO_A_WALL.replace("COUNT", "true" if count_fields else "false"))
    plant = make_controller_plant()
    q0 = np.array(scenario.q0)
    p7 = RobotKinematics(plant, LINK_NAMES, "iiwa_link_7").compute(q0, np.zeros(7)).p_WL[6]
    scenario.trajectory.waypoints[0].position = p7.tolist()
    scenario.trajectory.waypoints[1].position = (p7 + [0.104, 0.0, 0.0]).tolist()
    scenario.walls[0].shape.point = (p7 + [0.03, 0.0, 0.0]).tolist()
    log, _, _ = run_scenario(scenario, None, progress=False, plots=False)
    return log


@pytest.fixture(scope="module")
def runs():
    return {count: _run_into_a_wall(count) for count in (False, True)}


def test_logged_field_energy_is_the_sum_of_its_parts(runs):
    for log in runs.values():
        model = log.model
        parts = log["T"] + log["lambda"] * log["U"] + log["V_walls"] + log["V_jla"]
        np.testing.assert_allclose(log["E_fields"], parts, rtol=0, atol=1e-12)
        # V_walls recomputed from the logged distances and the run's walls; V_jla from the logged q.
        x = model.activation_distances()
        l = np.array([w.stiffness for w in model.walls])
        again = wall_potential(log["wall_distance"], x, l, 2.0, model.d_min, model.acts_on).sum(axis=(1, 2))
        np.testing.assert_allclose(log["V_walls"], again, rtol=1e-12, atol=1e-15)
        np.testing.assert_allclose(log["V_jla"], [model.joint_limits.potential(q).sum() for q in log["q"]],
                                   rtol=1e-12, atol=1e-15)
        # Both fields hold energy: the wall's grows as the spring pulls link 7 in (0.15 J at the start).
        assert log["V_walls"].max() > 1.5 * log["V_walls"][0] > 0.2 and log["V_jla"][0] > 0.0


def test_counting_the_fields_keeps_e_fields_within_e_max(runs):
    paper, counting = runs[False], runs[True]
    E_max = paper.model.E_max
    # The paper's accounting: E_total is bounded, the fields come on top.
    assert paper["E_total"].max() <= E_max * (1 + 1e-9)
    assert paper["E_fields"].max() > 1.1 * E_max
    # Counting them: the spring makes room (lambda < 1 while pulling into the wall), E_fields stays bounded.
    assert counting["lambda"].min() < 0.5
    assert counting["E_fields"].max() <= E_max * (1 + 1e-9)
    # The spring is what gives way: the link stays further from the wall than with the paper's accounting.
    assert counting["wall_distance"][:, 6, 0].min() > paper["wall_distance"][:, 6, 0].min()


def test_the_fields_energy_does_not_read_lambda_so_the_scaler_can_read_it():
    energy = FieldEnergy(np.ones((7, 1), bool), 10.0, 0.05, 2.0, D_MIN, LIMITS)
    lam = energy.GetInputPort("lambda").get_index()
    for name in ("V_walls", "V_jla", "V_fields"):
        assert not energy.HasDirectFeedthrough(lam, energy.GetOutputPort(name).get_index()), name
    assert energy.HasDirectFeedthrough(lam, energy.GetOutputPort("E_fields").get_index())
    assert energy.HasDirectFeedthrough(energy.GetInputPort("wall_distance").get_index(),
                                       energy.GetOutputPort("V_fields").get_index())
