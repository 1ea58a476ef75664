"""Scenario 4 (manual guidance): walls and joint limits hold while the robot is otherwise free.

The desired pose follows the robot: the spring stores nothing.  A hand moves the
end effector 0.2 m freely, then into C1; later a hand turns joint 4 towards its
limit.  With zone damping every claim must hold; the paper's controller must
keep the wall and the limit and leave the robot freely movable, and its
reversal counts are recorded.  Cut at 13.0 s, after joint 4 has left its zone.
"""

from pathlib import Path

import numpy as np
import pytest

from drake_energy_ctrl.config import load_scenario

from conftest import run_paper_scenario, torque_steps_without_people

SCENARIO = Path(__file__).resolve().parents[1] / "diagrams" / "scenario4_manual_guidance.yaml"
DURATION = 13.0
CLAIMS = ["min_wall_distance", "sigma_rises", "joint_limits", "reversals_walls", "reversals_joints", "energy_bound",
          "freely_movable"]


@pytest.fixture(scope="module")
def zone_damping_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("scenario4")
    log, claims = run_paper_scenario(SCENARIO, "zone_damping", out, duration=DURATION, plots=True)
    return out, log, claims


@pytest.fixture(scope="module")
def paper_run():
    return run_paper_scenario(SCENARIO, "paper", duration=DURATION)[1]


def test_the_scenario_is_manual_guidance():
    assert load_scenario(SCENARIO).controller.mode == "manual_guidance"


@pytest.mark.parametrize("claim", CLAIMS)
def test_every_claim_holds_with_zone_damping(zone_damping_run, claim):
    c = zone_damping_run[2][claim]
    assert c.passed, f"{c.name}: {c.value} vs {c.bound}: {c.detail}"


def test_the_hand_really_presses_into_c1_and_the_joint_into_its_zone(zone_damping_run):
    _, log, claims = zone_damping_run
    t = log["time"]
    ee, c1 = list(log["link_names"]).index("iiwa_link_7"), list(log["wall_names"]).index("C1")
    pressed = (t > 5.3) & (t < 6.4)  # the hand's path runs 8 cm further into C1 (body contact): 0.8 s more
    assert np.all(log["wall_distance"][pressed, ee, c1] < 0.035)  # held inside the zone, by the wall alone
    assert np.linalg.norm(log["hand_force"][pressed, 0], axis=1).min() > 45.0
    # Joint 4 near its limit (it starts from where the longer push into C1 left the arm: later there).
    assert log["joint_limit_distance"][(t > 11.0) & (t < 11.9), 3].max() < 0.11
    # After the hand lets go the robot stays where the wall left it: no spring pulls it back.
    after = t > 7.5
    assert np.ptp(log["ee_position"][after & (t < 7.6), 0]) < 0.01
    assert claims["freely_movable"].data["duration"] > 1.5


def test_paper_controller_holds_walls_and_limits_and_is_freely_movable(paper_run, record_property):
    for name in ("min_wall_distance", "sigma_rises", "joint_limits", "energy_bound", "freely_movable"):
        assert paper_run[name].passed, f"{name}: {paper_run[name].detail}"
    record_property("reversals_walls_paper_controller", paper_run["reversals_walls"].value)
    record_property("reversals_joints_paper_controller", paper_run["reversals_joints"].value)


def test_zone_damping_fades_in_without_torque_steps(zone_damping_run):
    """Zone damping rises smoothly across the zone: no step above 5 N m per 1 ms control step."""
    assert torque_steps_without_people(zone_damping_run[1]) < 5.0
