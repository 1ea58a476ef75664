"""Joint friction of the simulated station: the law, its regularisation, its configuration, the real plant."""

import numpy as np
import pytest

from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder

from drake_energy_ctrl.config.robot import CustomFriction, NoFriction, PublishedFriction, Sim
from drake_energy_ctrl.config.scenario import loads_scenario
from drake_energy_ctrl.wiring.run_model import scenario_text
from drake_energy_ctrl.stations.friction import (
    PUBLISHED_COULOMB,
    PUBLISHED_VISCOUS,
    REGULARISATION_SPEED,
    FrictionLaw,
    JointFriction,
)
from drake_energy_ctrl.stations.sim_station import SimulatedIiwaStation
from drake_energy_ctrl.common.validation import ConfigError

FV = np.array(PUBLISHED_VISCOUS)
FS = np.array(PUBLISHED_COULOMB)


# ---------------------------------------------------------------------------
# The law


def test_published_values_are_table_3_of_stuerz_2017():
    np.testing.assert_array_equal(FV, [0.2415, 0.3733, 0.1103, 0.100, 0.100, 0.1248, 0.100])
    np.testing.assert_array_equal(FS, [0.3191, 0.1813, 0.0730, 0.1767, 0.0346, 0.1339, 0.0871])
    assert REGULARISATION_SPEED == 0.01
    law = PublishedFriction().law()
    assert law.viscous == tuple(FV) and law.coulomb == tuple(FS) and law.regularisation_speed == 0.01


def test_torque_opposes_velocity_and_is_bounded_by_coulomb_plus_viscous(rng):
    law = FrictionLaw.published()
    for scale in (1e-4, 1e-2, 1.0, 10.0):
        for _ in range(50):
            v = scale * rng.normal(size=7)
            tau = law.torque(v)
            assert np.all(v * tau < 0.0)  # opposes every moving joint
            assert np.all(np.abs(tau) <= FS + FV * np.abs(v))
    np.testing.assert_array_equal(law.torque(np.zeros(7)), np.zeros(7))


def test_torque_is_the_viscous_plus_coulomb_force_above_a_few_regularisation_speeds():
    law = FrictionLaw.published()
    for v in (0.04, 0.1, 1.0):  # 4, 10, 100 v_s
        tau = law.torque(np.full(7, v))
        np.testing.assert_allclose(-tau, FV * v + FS, rtol=0, atol=1e-3 * FS.max())
        np.testing.assert_allclose(law.torque(np.full(7, -v)), -tau, rtol=0, atol=0)


def test_regularisation_speed_changes_the_coulomb_force_only_below_a_few_v_s():
    """v_s = 0.01 and 0.001 rad/s: the same force above 4 v_s (to 0.07 % of Fs), different below v_s."""
    coarse, fine = FrictionLaw.published(0.01), FrictionLaw.published(0.001)
    for v in (0.04, 0.1, 0.5, 2.0):
        diff = np.abs(coarse.torque(np.full(7, v)) - fine.torque(np.full(7, v)))
        assert np.all(diff <= 7e-4 * FS)
    diff = np.abs(coarse.torque(np.full(7, 0.005)) - fine.torque(np.full(7, 0.005)))
    assert np.all(diff >= 0.5 * FS)  # tanh(0.5) = 0.46 against tanh(5) = 1.00


@pytest.mark.parametrize(
    "kwargs,match",
    [
        ({"viscous": [0.1] * 6, "coulomb": [0.1] * 7}, "viscous: must be 7 finite values >= 0"),
        ({"viscous": [0.1] * 7, "coulomb": [0.1] * 6 + [-0.1]}, "coulomb: must be 7 finite values >= 0"),
        ({"viscous": [0.1] * 6 + [np.inf], "coulomb": [0.1] * 7}, "viscous: must be 7 finite values >= 0"),
        ({"viscous": [0.1] * 7, "coulomb": [0.1] * 7, "regularisation_speed": 0.0}, "regularisation_speed"),
    ],
)
def test_law_refuses_bad_values(kwargs, match):
    with pytest.raises(ValueError, match=match):
        FrictionLaw(**kwargs)


def test_joint_friction_system_adds_the_applied_torque_when_connected():
    law = FrictionLaw.published()
    system = JointFriction(law)
    context = system.CreateDefaultContext()
    v = np.array([0.5, -0.2, 0.0, 0.003, -1.0, 0.02, 2.0])
    system.GetInputPort("state").FixValue(context, np.concatenate([np.zeros(7), v]))
    np.testing.assert_array_equal(system.GetOutputPort("friction_torque").Eval(context), law.torque(v))
    np.testing.assert_array_equal(system.GetOutputPort("generalized_force").Eval(context), law.torque(v))
    applied = np.arange(7.0)
    system.GetInputPort("applied_generalized_force").FixValue(context, applied)
    np.testing.assert_allclose(system.GetOutputPort("generalized_force").Eval(context), law.torque(v) + applied,
                               rtol=0, atol=1e-15)


# ---------------------------------------------------------------------------
# Configuration


def _robot(text):
    return loads_scenario(f"name: x\nrobot: {text}\n").robot


def test_published_is_the_default_and_the_three_tags_load():
    assert isinstance(_robot("!Sim {}").friction, PublishedFriction)
    assert isinstance(loads_scenario("name: x\n").robot.friction, PublishedFriction)
    assert isinstance(_robot("!Sim {friction: !NoFriction {}}").friction, NoFriction)
    assert _robot("!Sim {friction: !NoFriction {}}").friction.law() is None
    custom = _robot("!Sim {friction: !CustomFriction {viscous: [1, 1, 1, 1, 1, 1, 1], "
                    "coulomb: [0, 0, 0, 0, 0, 0, 2], regularisation_speed: 0.005}}").friction
    assert custom.law() == FrictionLaw((1.0,) * 7, (0.0,) * 6 + (2.0,), 0.005)
    assert _robot("!Sim {friction: !PublishedFriction {regularisation_speed: 0.002}}").friction.law() == \
        FrictionLaw.published(0.002)
    assert [f.kind for f in (PublishedFriction(), NoFriction(), CustomFriction())] == ["published", "none", "custom"]


def test_friction_survives_the_scenario_round_trip():
    s = loads_scenario("name: x\nrobot: !Sim {friction: !CustomFriction {coulomb: [0, 0, 0, 0, 0, 0, 2]}}\n")
    again = loads_scenario(scenario_text(s))
    assert again.robot == s.robot
    s = loads_scenario("name: x\nrobot: !Sim {friction: !NoFriction {}}\n")
    assert loads_scenario(scenario_text(s)).robot == s.robot


@pytest.mark.parametrize(
    "robot, message",
    [
        ("!Sim {friction: !CustomFriction {viscous: [1, 1, 1, 1, 1, 1]}}",
         "robot.friction.viscous: must be 7 values, got shape (6,) ([1., 1., 1., 1., 1., 1.])"),
        ("!Sim {friction: !CustomFriction {coulomb: [1, 1, 1, 1, 1, 1, -1]}}",
         "robot.friction.coulomb: must be 7 values >= 0, got [1.0, 1.0, 1.0, 1.0, 1.0, 1.0, -1.0]"),
        ("!Sim {friction: !CustomFriction {coulomb: [1, 1, 1, 1, 1, 1, .inf]}}",
         "robot.friction.coulomb: must be finite, got [ 1.,  1.,  1.,  1.,  1.,  1., inf]"),
        ("!Sim {friction: !CustomFriction {coulomb: [1, 1, 1, 1, 1, 1, x]}}",
         "robot.friction.coulomb[6]: must be a number, got 'x'"),
        ("!Sim {friction: !PublishedFriction {regularisation_speed: 0}}",
         "robot.friction.regularisation_speed: must be > 0, got 0.0"),
        ("!Sim {friction: !Published {}}",
         "robot.friction: unknown type !Published (did you mean '!PublishedFriction'?)"),
        ("!Sim {friction: published}",
         "robot.friction: must be one of !PublishedFriction, !NoFriction, !CustomFriction "
         "(e.g. !PublishedFriction {...}), got 'published'"),
        ("!Sim {friction: {coulomb: [1, 1, 1, 1, 1, 1, 1]}}",
         "robot.friction.coulomb: unknown field of !PublishedFriction (an untagged entry); tag it !CustomFriction"),
    ],
)
def test_config_errors_are_one_line_naming_the_field(robot, message):
    with pytest.raises(ConfigError) as e:
        _robot(robot)
    text = str(e.value)
    assert "\n" not in text
    assert text == f"<scenario>: {message}"


def test_sim_validate_names_the_friction_field_for_a_scenario_built_in_code():
    with pytest.raises(ConfigError, match=r"^friction\.viscous: must be 7 values >= 0"):
        Sim(friction=CustomFriction(viscous=[0.1] * 6 + [-1.0])).validate()


# ---------------------------------------------------------------------------
# The station (real discrete plant)


def _spin(law, v0, *, joint=0, duration=1.0, time_step=1e-3, q0=None):
    """The station at rest at q0 (default zeros, arm upright) with joint ``joint`` spinning at v0, zero command."""
    builder = DiagramBuilder()
    station = builder.AddSystem(SimulatedIiwaStation(time_step=time_step, q0=q0, friction=law))
    diagram = builder.Build()
    simulator = Simulator(diagram)
    root = simulator.get_mutable_context()
    context = station.GetMyMutableContextFromRoot(root)
    station.GetInputPort("torque_commanded").FixValue(context, np.zeros(7))
    plant_context = station.plant.GetMyMutableContextFromRoot(root)
    v = np.zeros(7)
    v[joint] = v0
    station.plant.SetVelocities(plant_context, station.iiwa, v)
    inertia = station.plant.CalcMassMatrix(plant_context)[joint, joint]
    n = int(round(duration / time_step))
    times, velocities = [0.0], [v.copy()]
    for k in range(1, n + 1):
        simulator.AdvanceTo(k * time_step)
        times.append(k * time_step)
        velocities.append(station.plant.GetVelocities(plant_context, station.iiwa).copy())
    return np.array(times), np.array(velocities), inertia, station


def test_none_model_applies_nothing():
    """``!NoFriction`` builds a station without a friction system, whose free joint keeps its speed.

    (That its runs equal the frictionless runs of before, bit for bit, is ``test_reference_runs``.)"""
    from drake_energy_ctrl.wiring.builder import add_station

    scenario = loads_scenario("name: x\nrobot: !Sim {friction: !NoFriction {}}\nq0: [0, 0, 0, 0, 0, 0, 0]\n")
    builder = DiagramBuilder()
    station = add_station(builder, scenario)
    assert station.friction is None
    names = [s.get_name() for s in station.GetSystems()]
    assert "joint_friction" not in names
    _, v_none, _, _ = _spin(None, 0.5, duration=0.3)
    # A free, frictionless joint keeps its speed (to the discretisation's 2e-8 rad/s in 0.3 s);
    # published friction takes 0.07 rad/s off it in that time.
    np.testing.assert_allclose(v_none[:, 0], 0.5, rtol=0, atol=1e-7)
    _, v_published, _, _ = _spin(FrictionLaw.published(), 0.5, duration=0.3)
    assert v_published[-1, 0] < 0.5 - 0.05


def test_published_model_is_wired_by_default_and_the_controller_plant_stays_frictionless():
    from drake_energy_ctrl.wiring.builder import add_station

    builder = DiagramBuilder()
    station = add_station(builder, loads_scenario("name: x\n"))
    assert station.friction is not None and station.friction.law == FrictionLaw.published()
    for plant in (station.plant, station.controller_plant):
        for i in range(7):
            joint = plant.GetJointByName(f"iiwa_joint_{i + 1}")
            assert joint.default_damping() == 0.0


def test_published_friction_decelerates_a_spinning_joint_as_the_law_predicts():
    """Joint 1 of the upright arm at 0.5 rad/s: m dv/dt = -(Fv v + Fs) while v >> v_s, so
    v(t) = (v0 + Fs/Fv) exp(-Fv t / m) - Fs/Fv; it stops at t = (m / Fv) ln(1 + Fv v0 / Fs)."""
    v0 = 0.5
    t, v, m, _ = _spin(FrictionLaw.published(), v0, duration=3.0)
    fv, fs = FV[0], FS[0]
    t_stop = (m / fv) * np.log(1.0 + fv * v0 / fs)
    assert 2.0 < t_stop < 3.0
    moving = t < t_stop - 0.1  # v above 10 v_s
    predicted = (v0 + fs / fv) * np.exp(-fv * t[moving] / m) - fs / fv
    np.testing.assert_allclose(v[moving, 0], predicted, rtol=0, atol=1e-3)
    assert abs(v[-1, 0]) < REGULARISATION_SPEED  # at rest (within the regularisation) after the predicted stop
    assert np.all(np.abs(v[:, 1:]) < 1e-3)  # the other joints stay put
    assert np.all(np.diff(v[:, 0]) <= 0.0)  # slows down monotonically, never reverses
    assert np.all(v[:, 0] >= 0.0)


def test_pure_coulomb_friction_stops_a_joint_linearly():
    """Coulomb only (Fs = 2 N m on joint 1): constant deceleration Fs / m, standstill at t = m v0 / Fs."""
    law = FrictionLaw((0.0,) * 7, (2.0,) + (0.0,) * 6)
    v0 = 1.0
    t, v, m, _ = _spin(law, v0, duration=1.2)
    t_stop = m * v0 / 2.0
    assert 0.9 < t_stop < 1.0
    moving = t < t_stop - 0.01
    np.testing.assert_allclose(v[moving, 0], v0 - 2.0 * t[moving] / m, rtol=0, atol=1.5e-3)
    assert abs(v[-1, 0]) < 1e-4


@pytest.mark.parametrize("time_step", [1e-3, 1e-2])
def test_default_regularisation_is_stable_at_every_allowed_step(time_step):
    """The joint comes to rest without a single reversal at 1 ms and at the longest step, 10 ms."""
    t, v, _, _ = _spin(FrictionLaw.published(), 0.05, duration=1.0, time_step=time_step)
    assert np.all(v[:, 0] >= 0.0) and np.all(np.diff(v[:, 0]) <= 0.0)
    assert v[-1, 0] < 0.05 * REGULARISATION_SPEED


def test_a_too_small_regularisation_speed_rings_at_10_ms():
    """v_s = 0.001 rad/s makes h Fs / (v_s m) = 1.7 > 1 on joint 1 at 10 ms: the velocity changes sign
    every step, as the stability bound in ``stations.friction`` says; at 1 ms it does not."""
    law = FrictionLaw.published(0.001)
    _, v, _, _ = _spin(law, 0.05, duration=1.0, time_step=1e-2)
    assert np.sum(np.diff(np.sign(v[:, 0])) != 0) >= 5
    _, v, _, _ = _spin(law, 0.05, duration=1.0, time_step=1e-3)
    assert np.all(v[:, 0] >= 0.0)


def test_friction_is_not_external_or_measured_torque():
    """torque_external is the environment's force only; torque_measured the drives' only."""
    builder = DiagramBuilder()
    station = builder.AddSystem(SimulatedIiwaStation(friction=FrictionLaw.published()))
    diagram = builder.Build()
    root = diagram.CreateDefaultContext()
    context = station.GetMyMutableContextFromRoot(root)
    station.GetInputPort("torque_commanded").FixValue(context, np.zeros(7))
    station.plant.SetVelocities(station.plant.GetMyMutableContextFromRoot(root), station.iiwa, np.full(7, 0.5))
    np.testing.assert_array_equal(station.GetOutputPort("torque_external").Eval(context), np.zeros(7))
    station.GetInputPort("applied_generalized_force").FixValue(context, np.arange(7.0))
    np.testing.assert_array_equal(station.GetOutputPort("torque_external").Eval(context), np.arange(7.0))


def test_run_info_and_summary_say_which_friction_model_ran(capsys):
    from drake_energy_ctrl.cli import _print_summary
    from drake_energy_ctrl.studies.run import run_scenario

    for tag, kind in (("!NoFriction {}", "none"), ("!PublishedFriction {}", "published")):
        scenario = loads_scenario(f"name: x\nduration: 0.05\nrobot: !Sim {{friction: {tag}}}\n")
        _, claims, info = run_scenario(scenario, None, progress=False, plots=False)
        assert info["friction"] == kind
        _print_summary(info, claims, None)
        assert f"  joint friction     {kind}\n" in capsys.readouterr().out


def test_the_friction_station_exports_the_same_ports():
    plain, with_friction = SimulatedIiwaStation(), SimulatedIiwaStation(friction=FrictionLaw.published())

    def ports(station):
        return ([station.get_input_port(i).get_name() for i in range(station.num_input_ports())],
                [station.get_output_port(i).get_name() for i in range(station.num_output_ports())])

    assert ports(with_friction) == ports(plain)
    assert plain.friction is None and with_friction.friction.law == FrictionLaw.published()
    with pytest.raises(TypeError, match="FrictionLaw"):
        SimulatedIiwaStation(friction=PublishedFriction())
