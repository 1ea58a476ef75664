"""Every claim metric FAILS on a real run made to violate it.

Each run is a real simulation (station, controller, hands) with one thing
changed so that the paper's claim is broken in fact: a wall whose field is
switched off (stiffness 0) is crossed, a joint whose field is off (Omega 0) is
pushed past its limit, a person throws the arm, the energy budget is too small
to pull the robot back, the hand rams the wall and lets go... and the metric
that guards that claim must say so.  (The scenario tests show the same metrics
passing on the paper's scenarios.)
"""

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from drake_energy_ctrl.studies.run import run_scenario
from drake_energy_ctrl.analysis.metrics import evaluate_claims
from drake_energy_ctrl.analysis.metrics.specs import FreelyMovable, MinWallDistance, TrackingOffset
from drake_energy_ctrl.config import load_scenario, loads_scenario

DIAGRAMS = Path(__file__).resolve().parents[1] / "diagrams"
Q1 = "[0.0, -0.15, 0.0, -1.7, 0.0, 0.35, 0.0]"
C1 = ("{name: C1, contact: origins, shape: !Rectangle {corners: [[0.5, -1.0, 0.0], [0.5, -1.0, 0.9], [0.5, 1.0, 0.9], [0.5, 1.0, 0.0]], "
      "allowed_point: [0, 0, 0.5]}}")


def _run(scenario, duration=None):
    log, claims, _ = run_scenario(scenario, None, duration=duration, progress=False, plots=False)
    return log, {c.name: c for c in claims}


@pytest.fixture(scope="module")
def c3_switched_off():
    """Scenario 2 with C3's field off (stiffness 0) and, for sigma, its zone cut to 20 mm: the hands push through."""
    s = load_scenario(DIAGRAMS / "scenario2_multi_link.yaml")
    s.walls[0].stiffness = 0.0
    s.walls[0].activation_distance = 0.02
    return _run(s, duration=6.0)


def test_a_wall_with_its_field_off_is_crossed(c3_switched_off):
    log, claims = c3_switched_off
    c = claims["min_wall_distance"]
    assert not c.passed and c.value < 0 and "CROSSES" in c.detail
    assert log["wall_distance"][:, [3, 5, 6], 0].min() < -0.01  # really through, not a rounding error


def test_sigma_that_starts_late_fails_the_papers_activation_zone(c3_switched_off):
    log, claims = c3_switched_off
    assert claims["sigma_rises"].passed  # against the 20 mm zone the controller used...
    model = log.model  # ...but the paper's zone is 50 mm:
    paper_zone = dataclasses.replace(
        model, walls=tuple(dataclasses.replace(w, activation_distance=0.05) if w.name == "C3" else w for w in model.walls)
    )
    (c,) = evaluate_claims(log, paper_zone, [{"kind": "sigma_rises", "links": ["iiwa_link_4", "iiwa_link_6", "iiwa_link_7"],
                                        "walls": ["C3"]}])
    assert not c.passed and c.value > 100 and "zero inside" in c.detail


def test_tracking_through_a_wall_with_its_field_off_fails():
    s = load_scenario(DIAGRAMS / "scenario1_multi_wall.yaml")
    s.walls[1].stiffness = 0.0  # C2: the trajectory rises 8 cm behind it at 4 s
    s.claims = [TrackingOffset(walls=["C1", "C2"]), MinWallDistance(walls=["C2"])]
    _, claims = _run(s, duration=5.5)
    c = claims["tracking_offset"]
    assert not c.passed and "NOT held back" in c.detail
    assert not claims["min_wall_distance"].passed


def test_a_joint_with_its_field_off_is_pushed_past_its_limit_and_alone_in_its_zone():
    s = loads_scenario(f"""
name: jla_off
duration: 3.0
q0: {Q1}
controller: {{mode: manual_guidance}}
joint_limits: {{omega: 0.0}}
hands:
  - !JointHand {{name: h, joint: iiwa_joint_4, path: [-2.3], speed: 0.25, max_force: 20, contact: 0.2}}
claims:
  - !JointLimits {{}}
  - !SimultaneousActivity {{joints: [2, 4, 6], min_duration: 4.0}}
""")
    log, claims = _run(s)
    c = claims["joint_limits"]
    assert not c.passed and c.value < 0 and "PAST the controller limit" in c.detail and "hard stop" in c.detail
    # Only joint 4 was pushed: joints 2, 4 and 6 are never in their zones together.
    c = claims["simultaneous_joints"]
    assert not c.passed and c.value == 0.0
    assert log["joint_limit_distance"][:, 3].min() < 0


def test_a_person_who_throws_the_arm_breaks_the_energy_bound():
    """The controller bounds the energy it stores, not the kinetic energy a person puts in."""
    s = loads_scenario(f"""
name: throw
duration: 1.0
q0: {Q1}
hands:
  - !CartesianHand {{name: h, link: iiwa_link_7, path: [[0, 0.4, 0]], relative: true, speed: 1.5, max_force: 100, contact: 0.2, release: 0.6}}
claims:
  - !EnergyBound {{slack: 0.01}}
""")
    log, claims = _run(s)
    c = claims["energy_bound"]
    assert not c.passed and c.value > 1.5
    assert log["lambda"].min() == 0.0  # T > E_max: the spring let go entirely, yet E_total = T is above E_max


def test_an_energy_budget_too_small_to_pull_back_fails_the_return():
    s = loads_scenario(f"""
name: no_return
duration: 7.0
q0: {Q1}
controller: {{E_max: 0.001}}
hands:
  - !CartesianHand {{name: h, link: iiwa_link_7, path: [[0, 0.1, 0]], relative: true, speed: 0.1, max_force: 50, contact: 0.2, release: 1.5}}
claims:
  - !ReturnToDesired {{release_time: 1.5, tol: 0.005, bound: 5.0}}
""")
    log, claims = _run(s)
    c = claims["return_time"]
    assert not c.passed and not np.isfinite(c.value) and "never back" in c.detail


def test_a_link_rammed_into_a_wall_and_let_go_rings():
    """Manual guidance, the paper's controller: a 100 N hand rams the end effector into C1 and lets go at once."""
    s = loads_scenario(f"""
name: ring_wall
duration: 3.0
q0: {Q1}
controller: {{mode: manual_guidance}}
walls: [{C1}]
hands:
  - !CartesianHand {{name: h, link: iiwa_link_7, path: [[0.15, 0, 0]], relative: true, speed: 0.25, max_force: 100, contact: 0.2, release: 1.5, release_ramp: 0.0}}
claims:
  - !Reversals {{walls: [C1], max_per_approach: 2, use_desired_mask: false}}
  - !MinWallDistance {{}}
""")
    _, claims = _run(s)
    c = claims["reversals_walls"]
    assert not c.passed and c.value > 2
    assert claims["min_wall_distance"].passed  # it rings, but it holds


def test_a_joint_rammed_into_its_limit_bounces():
    s = loads_scenario(f"""
name: ring_joint
duration: 2.5
q0: {Q1}
controller: {{mode: manual_guidance}}
hands:
  - !JointHand {{name: h, joint: iiwa_joint_4, path: [-2.4], speed: 1.0, max_force: 40, contact: 0.2, release: 2.0, release_ramp: 0.0}}
claims:
  - !Reversals {{joints: [4], max_per_approach: 2, use_desired_mask: false}}
""")
    _, claims = _run(s)
    c = claims["reversals_joints"]
    assert not c.passed and c.value > 2


def test_a_robot_that_pulls_back_is_not_freely_movable():
    """Scenario 4's free drag, but in automatic mode: the spring resists and the hand presses to its cap."""
    s = load_scenario(DIAGRAMS / "scenario4_manual_guidance.yaml")
    s.controller.mode = "automatic"
    s.claims = [FreelyMovable(hands=["hand_ee"], max_force=20.0)]
    _, claims = _run(s, duration=3.0)
    c = claims["freely_movable"]
    assert not c.passed and c.value > 40.0 and "spring ACTS" in c.detail
