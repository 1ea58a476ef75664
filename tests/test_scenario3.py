"""Scenario 3 of the paper (joint-limit avoidance in a compliant state): its claims, from a real run.

A hand drags the end effector 0.2 m off (lambda falls), three hands turn joints
2, 4 and 6 towards their limits, all three inside their zones for about 7 s.
With zone damping every claim must hold; the paper's controller must keep every
joint inside its limits too, and its reversal count is recorded.  The run is
cut at 12.5 s, 1 s after the hands let go (each joint has left its zone by
then, closing its approach).
"""

from pathlib import Path

import numpy as np
import pytest

from drake_energy_ctrl.config import load_scenario

from conftest import run_paper_scenario, torque_steps_without_people

SCENARIO = Path(__file__).resolve().parents[1] / "diagrams" / "scenario3_joint_limits.yaml"
DURATION = 12.5


@pytest.fixture(scope="module")
def zone_damping_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("scenario3")
    log, claims = run_paper_scenario(SCENARIO, "zone_damping", out, duration=DURATION, plots=True)
    return out, log, claims


@pytest.fixture(scope="module")
def paper_run():
    return run_paper_scenario(SCENARIO, "paper", duration=DURATION)[1]


@pytest.mark.parametrize("claim", ["joint_limits", "simultaneous_joints", "reversals_joints", "energy_bound"])
def test_every_claim_holds_with_zone_damping(zone_damping_run, claim):
    c = zone_damping_run[2][claim]
    assert c.passed, f"{c.name}: {c.value} vs {c.bound}: {c.detail}"


def test_the_robot_is_compliant_and_the_joints_are_pushed_together(zone_damping_run):
    _, log, claims = zone_damping_run
    t = log["time"]
    held = (t > 6.0) & (t < 11.0)
    # Dragged about 0.2 m off its desired pose: the spring has let go (lambda about 0.05).
    offset = np.linalg.norm(log["ee_position"] - log["ee_desired_position"], axis=1)
    assert np.median(offset[held]) == pytest.approx(0.2, abs=0.03)
    assert np.median(log["lambda"][held]) == pytest.approx(0.05, abs=0.03)
    # All three joints inside their zones together for about 7 s (the paper's 7 s).
    assert claims["simultaneous_joints"].value == pytest.approx(7.0, abs=1.0)
    # Pressed by the hands with their 20 N m cap, held by tau_JLA about 0.09 rad from the limits.
    assert np.abs(log["hand_torque"][held][:, 1:]).min() > 19.0
    dist = log["joint_limit_distance"][held][:, [1, 3, 5]]
    assert 0.07 < dist.min() and dist.max() < 0.11


def test_paper_controller_keeps_every_joint_inside_its_limits(paper_run, record_property):
    for name in ("joint_limits", "simultaneous_joints", "energy_bound"):
        assert paper_run[name].passed, f"{name}: {paper_run[name].detail}"
    record_property("reversals_paper_controller", paper_run["reversals_joints"].value)


def test_figures_written(zone_damping_run):
    out = zone_damping_run[0]
    for name in ("fig7_joint_limits.png", "fig4_energy.png", "overview.png", "metrics.json"):
        assert (out / name).stat().st_size > 0, name


def test_zone_damping_fades_in_without_torque_steps(zone_damping_run):
    """Zone damping rises smoothly across the zone: no step above 5 N m per 1 ms control step."""
    assert torque_steps_without_people(zone_damping_run[1]) < 5.0
