"""Scenario 2 of the paper (multiple link restriction): its claims, from the logs of a real run.

Hands push links 4, 6 and 7 onto C3 together for about 5.5 s and let go at
9.0 s.  With zone damping (docs/theory.md, "Choices and where the physics disagrees with the paper") every claim of the scenario file
must hold.  The paper's controller must keep the links out of C3 and the energy
bounded too; its reversal count is recorded (``record_property``), not
asserted.  The run is cut at 12.5 s: the end effector is back within 5 mm
about 2 s after the release, and a cut run can only fail the return claim, not
pass it wrongly.
"""

from pathlib import Path

import numpy as np
import pytest

from drake_energy_ctrl.config import load_scenario

from conftest import run_paper_scenario, torque_steps_without_people

SCENARIO = Path(__file__).resolve().parents[1] / "diagrams" / "scenario2_multi_link.yaml"
DURATION = 12.5


@pytest.fixture(scope="module")
def zone_damping_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("scenario2")
    log, claims = run_paper_scenario(SCENARIO, "zone_damping", out, duration=DURATION, plots=True)
    return out, log, claims


@pytest.fixture(scope="module")
def paper_run():
    return run_paper_scenario(SCENARIO, "paper", duration=DURATION)[1]


def test_scenario_lists_the_claims_of_experiments_md():
    kinds = [type(c).kind for c in load_scenario(SCENARIO).claims]
    assert kinds[:4] == ["min_wall_distance", "sigma_rises", "return_to_desired", "energy_bound"]


@pytest.mark.parametrize("claim", ["min_wall_distance", "sigma_rises", "return_time", "energy_bound",
                                   "simultaneous_walls", "reversals_walls"])
def test_every_claim_holds_with_zone_damping(zone_damping_run, claim):
    c = zone_damping_run[2][claim]
    assert c.passed, f"{c.name}: {c.value} vs {c.bound}: {c.detail}"


def test_the_three_links_really_press_on_c3_together(zone_damping_run):
    _, log, claims = zone_damping_run
    assert claims["simultaneous_walls"].value == pytest.approx(5.5, abs=0.5)  # the paper's 5.5 s
    d = log["wall_distance"][:, [3, 5, 6], 0]  # links 4, 6, 7 to C3
    t = log["time"]
    pressed = (t > 6.0) & (t < 8.5)
    # Inside the 50 mm zone, never through.  With the walls on the origins, link 6 is held highest
    # (38 mm): the start pose turns link 7 down for body contact, its origin 39 mm below the others'.
    assert np.all(d[pressed] < 0.04) and np.all(d > 0.0)
    # The hands press with their 50 N cap while the wall holds the links (what pushes them there).
    f = np.linalg.norm(log["hand_force"][pressed], axis=2)
    assert f.min() > 45.0 and f.max() <= 50.0 + 1e-9
    # Compliant while pressed: the spring has given way.
    assert log["lambda"][pressed].max() < 0.2


def test_paper_controller_keeps_the_links_out_and_the_energy_bounded(paper_run, record_property):
    for name in ("min_wall_distance", "sigma_rises", "energy_bound", "return_time"):
        assert paper_run[name].passed, f"{name}: {paper_run[name].detail}"
    record_property("reversals_paper_controller", paper_run["reversals_walls"].value)


def test_figures_written(zone_damping_run):
    out = zone_damping_run[0]
    for name in ("fig6_link_walls.png", "fig4_energy.png", "overview.png", "metrics.json"):
        assert (out / name).stat().st_size > 0, name


def test_zone_damping_fades_in_without_torque_steps(zone_damping_run):
    """Zone damping rises smoothly across the zone: no step above 5 N m per 1 ms control step."""
    assert torque_steps_without_people(zone_damping_run[1]) < 5.0
