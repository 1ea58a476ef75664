"""Wiring: the scenario-built diagram, gravity handled once, every log signal present."""

import numpy as np
import pytest

from pydrake.systems.analysis import Simulator

from drake_energy_ctrl.wiring.builder import build_diagram
from drake_energy_ctrl.wiring.logs import HOLD_SIGNALS, LINK_SIGNALS, SIGNALS, collect_log
from drake_energy_ctrl.config import loads_scenario

HOLD = """
name: hold
duration: 1.0
q0: [0.0, -0.15, 0.0, -1.7, 0.0, 0.35, 0.0]
walls:
  - name: C1
    shape: !Rectangle {corners: [[0.5, -1.0, 0.0], [0.5, -1.0, 0.9], [0.5, 1.0, 0.9], [0.5, 1.0, 0.0]]}
    contact: origins
  - name: floor
    shape: !Plane {point: [0, 0, 0.05], normal: [0, 0, 1]}
    links: [iiwa_link_4, iiwa_link_6, iiwa_link_7]
    contact: origins
pushes:
  - !CartesianPush {name: push4, link: iiwa_link_4, force: [0, 0, -20], start: 0.2, ramp: 0.1, hold: 0.1, release: 0.1}
"""


@pytest.fixture(scope="module")
def hold_run():
    built = build_diagram(loads_scenario(HOLD))
    sim = Simulator(built.diagram)
    sim.AdvanceTo(0.2)
    q_before = built.station.GetOutputPort("position_measured").Eval(
        built.station.GetMyContextFromRoot(sim.get_context())).copy()
    sim.AdvanceTo(1.0)
    return built, sim, q_before


def test_controller_never_adds_gravity_to_a_station_that_compensates_it(hold_run):
    built, _, q_before = hold_run
    assert built.station.compensates_gravity
    assert not built.controller.systems["sum"].HasInputPort("tau_gravity")
    # At the desired pose and at rest, the robot holds still until pushed: no
    # gravity counted twice, none missing.
    np.testing.assert_allclose(q_before, [0.0, -0.15, 0.0, -1.7, 0.0, 0.35, 0.0], atol=1e-6)


def test_every_signal_is_logged_with_its_shape(hold_run):
    built, sim, _ = hold_run
    log = collect_log(built, sim.get_context())
    expected = set(SIGNALS) - LINK_SIGNALS - HOLD_SIGNALS  # no controller_period: no hold
    assert expected <= set(log), expected - set(log)
    assert not HOLD_SIGNALS & set(log)
    assert not LINK_SIGNALS & set(log)  # the simulated station has no FRI link
    N = len(log["time"])
    assert N == pytest.approx(1001, abs=1)
    assert log["q"].shape == (N, 7) and log["ee_position"].shape == (N, 3)
    assert log["wall_distance"].shape == (N, 7, 2) and log["sigma"].shape == (N, 7, 2)
    assert log["link_positions"].shape == (N, 7, 3)
    assert log["push_force"].shape == (N, 1, 3)
    assert list(log["wall_names"]) == ["C1", "floor"]
    # sigma is zero where a wall does not act (the floor acts on links 4, 6, 7 only).
    assert np.all(log["sigma"][:, :3, 1] == 0)
    # The push shows in the log and moves the robot; the spring brings it back.
    assert log["push_force"][:, 0, 2].min() == pytest.approx(-20.0)
    err = np.linalg.norm(log["ee_position"] - log["ee_desired_position"], axis=1)
    assert err.max() > 1e-3
    assert err[-1] < err.max()
    # Energies are consistent: E_total = T + lambda U.
    np.testing.assert_allclose(log["E_total"], log["T"] + log["lambda"] * log["U"], atol=1e-12)
    # The commanded torque is the sum of eq. (2).
    total = log["tau_motion"] - log["tau_damping"] + log["tau_walls"] + log["tau_jla"] + log["tau_coriolis"]
    np.testing.assert_allclose(log["tau_commanded"], np.clip(total, -built.model.effort_limits,
                                                            built.model.effort_limits), atol=1e-9)


def test_manual_guidance_has_no_spring_and_keeps_the_fields():
    built = build_diagram(loads_scenario(HOLD + "controller: {mode: manual_guidance}\n"))
    assert built.desired is None
    assert not built.controller.HasInputPort("X_WD")
    sim = Simulator(built.diagram)
    sim.AdvanceTo(0.6)
    log = collect_log(built, sim.get_context())
    np.testing.assert_allclose(log["U"], 0.0, atol=1e-12)
    np.testing.assert_allclose(log["tau_motion"], 0.0, atol=1e-9)
    # Pushed, the robot moves and is not pulled back.
    moved = np.linalg.norm(log["q"][-1] - log["q"][0])
    assert moved > 1e-3


def test_no_algebraic_loop_and_terms_depend_only_on_what_they_need(hold_run):
    built, _, _ = hold_run
    ctrl = built.controller
    spring = ctrl.systems["spring"]
    U = spring.GetOutputPort("potential_energy")
    assert not spring.HasDirectFeedthrough(spring.GetInputPort("lambda").get_index(), U.get_index())
    station = built.station
    for name in ("position_measured", "velocity_estimated"):
        port = station.GetOutputPort(name)
        assert not station.HasDirectFeedthrough(
            station.GetInputPort("torque_commanded").get_index(), port.get_index())
