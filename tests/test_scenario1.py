"""Scenario 1 of the paper (multi Cartesian constraints): its claims, from the logs.

The paper's controller must keep every link out of C1 and C2, keep E_total
below E_max, return to the trajectory and not oscillate (at most 2 reversals per
approach) on the default simulated robot, whose joints have the published
friction (docs/user/scenarios.md).  Zone damping (docs/theory.md, "Choices and
where the physics disagrees with the paper") is checked on the worst case, a
frictionless plant (``friction: !NoFriction {}``), where the paper's controller
alone rings at C1 (3 reversals): with it every claim must hold without help
from friction.
"""

from pathlib import Path

import pytest

from drake_energy_ctrl.studies.run import run_scenario
from drake_energy_ctrl.config import load_scenario

from drake_energy_ctrl.config.robot import NoFriction
from drake_energy_ctrl.studies.reproduce import with_controller

from conftest import torque_steps_without_people

SCENARIO = Path(__file__).resolve().parents[1] / "diagrams" / "scenario1_multi_wall.yaml"


def _claims(claims):
    return {c.name: c for c in claims}


@pytest.fixture(scope="module")
def paper_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("scenario1")
    # The paper's controller: the walls on the link origins (the shipped file's body contact is
    # tests/test_body_scenarios.py's).
    log, claims, info = run_scenario(with_controller(load_scenario(SCENARIO), "paper"), out, progress=False)
    return out, log, _claims(claims), info


@pytest.fixture(scope="module")
def zone_damping_both():
    scenario = with_controller(load_scenario(SCENARIO), "zone_damping")
    scenario.robot.friction = NoFriction()  # the worst case: nothing but the controller dissipates
    log, claims, info = run_scenario(scenario, None, progress=False, plots=False)
    assert info["friction"] == "none"
    return log, _claims(claims)


@pytest.fixture(scope="module")
def zone_damping_run(zone_damping_both):
    return zone_damping_both[1]


@pytest.fixture(scope="module")
def zone_damping_run_log(zone_damping_both):
    return zone_damping_both[0]


@pytest.mark.parametrize("claim", ["min_wall_distance", "energy_bound", "return_time", "reversals_walls"])
def test_paper_controller_claims_hold(paper_run, claim):
    _, _, claims, _ = paper_run
    c = claims[claim]
    assert c.passed, f"{c.name}: {c.value} vs {c.bound}: {c.detail}"


def test_the_trajectory_really_runs_behind_both_walls_and_into_their_corner(paper_run):
    _, log, claims, _ = paper_run
    d = log["wall_distance"]
    names = list(log["wall_names"])
    ee = list(log["link_names"]).index("iiwa_link_7")
    in_c1 = d[:, ee, names.index("C1")] < 0.05
    in_c2 = d[:, ee, names.index("C2")] < 0.05
    both = in_c1 & in_c2
    dt = log["time"][1] - log["time"][0]
    assert both.sum() * dt > 1.0  # both walls act at once for more than a second
    assert claims["min_wall_distance"].value > 0.0


def test_zone_damping_removes_the_oscillation(zone_damping_run, paper_run, record_property):
    c = zone_damping_run["reversals_walls"]
    assert c.passed, c.detail
    paper = paper_run[2]["reversals_walls"]
    record_property("reversals_paper_controller", paper.value)
    record_property("reversals_zone_damping", c.value)
    for name in ("min_wall_distance", "energy_bound", "return_time"):
        assert zone_damping_run[name].passed, zone_damping_run[name].detail


def test_outputs_written(paper_run):
    out, _, _, info = paper_run
    for name in ("log.npz", "log.csv", "metrics.json", "diagram.dot", "fig3_ee_position.png", "fig4_energy.png"):
        assert (out / name).stat().st_size > 0, name
    assert info["real_time_factor"] > 0


@pytest.mark.parametrize("which", ["paper", "zone_damping"])
def test_no_torque_steps(paper_run, zone_damping_run_log, which):
    """No step above 5 N m per 1 ms control step, with the paper's controller and with zone damping."""
    log = paper_run[1] if which == "paper" else zone_damping_run_log
    assert torque_steps_without_people(log) < 5.0
