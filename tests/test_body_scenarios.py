"""The shipped scenarios 1-4 as shipped (body contact): the links' bodies stay out, the paper's claims hold.

Each scenario file runs whole, with its walls on the links' bodies (``wall_field.contact:
body``): every link capsule stays at a positive signed distance from every wall it is
subject to for the whole run (the logged ``wall_distance`` is the capsules' distance;
checked again here from the logged joint positions on the model's capsules), every claim
of the file holds, and the commanded torque never steps by more than 5 N m per 1 ms step
while no person acts.  The margins are recorded as test properties.
"""

from pathlib import Path

import numpy as np
import pytest

from drake_energy_ctrl.studies.run import run_scenario
from drake_energy_ctrl.config import load_scenario

from conftest import torque_steps_without_people

DIAGRAMS = Path(__file__).resolve().parents[1] / "diagrams"

#: Claims the shipped controller measurably fails, and why: none.  (Scenario 4 without its zone
#: damping would: in manual guidance the hand presses link 7 into C1 with 50 N and the bodies of
#: links 5, 6 and 7 are all inside C1's zone; with no spring, only B damps them and link 6
#: reverses 3 times, bound 2.  ``test_scenario4_rings_without_zone_damping`` shows it.)
KNOWN_FAILURES: dict[str, set[str]] = {}
FILES = {"1": "scenario1_multi_wall.yaml", "2": "scenario2_multi_link.yaml", "3": "scenario3_joint_limits.yaml",
         "4": "scenario4_manual_guidance.yaml"}


@pytest.fixture(scope="module", params=sorted(FILES))
def shipped_run(request):
    scenario = load_scenario(DIAGRAMS / FILES[request.param])
    log, claims, _ = run_scenario(scenario, None, progress=False, plots=False)
    return request.param, scenario, log, {c.name: c for c in claims}


def test_the_shipped_scenarios_use_body_contact():
    for name in FILES.values():
        s = load_scenario(DIAGRAMS / name)
        assert all(w.contact_mode(s.wall_field) == "body" for w in s.walls), name


def test_every_body_stays_in_front_of_every_wall_and_every_claim_holds(shipped_run, kinematics, record_property):
    from drake_energy_ctrl.robot.body_geometry import link_capsules

    key, scenario, log, claims = shipped_run
    model = log.model
    if model.walls:
        assert all(w.contact == "body" for w in model.walls)
        d = np.asarray(log["wall_distance"])  # (N, P, W): the capsules
        acts = model.acts_on
        margin = d[:, acts].min()
        record_property(f"scenario{key}_min_body_distance_mm", round(1e3 * float(margin), 2))
        assert margin > 0.0
        # The same from the logged q on the model's capsules, every 20th sample.
        caps = link_capsules()
        sides = [np.ones(len(caps)) for _ in model.walls]
        for q in np.asarray(log["q"])[::20]:
            kin = kinematics.compute(q, np.zeros(7))
            a, b = caps.in_world(kin.p_WL, kin.R_WL)
            for w, wall in enumerate(model.walls):
                out = wall.shape.capsule_distance(a, b, caps.radius, sides[w])
                sides[w] = out[3]
                assert out[0][acts[:, w]].min() > 0.0
    for name, claim in claims.items():
        record_property(f"scenario{key}_{name}", f"{claim.value} ({'pass' if claim.passed else 'FAIL'})")
    failed = {n for n, c in claims.items() if not c.passed}
    assert failed == KNOWN_FAILURES.get(key, set()), {n: claims[n].detail for n in failed}


def test_no_torque_step_without_people(shipped_run, record_property):
    key, _, log, _ = shipped_run
    step = torque_steps_without_people(log)
    record_property(f"scenario{key}_max_torque_step_Nm", round(float(step), 3))
    assert step < 5.0


def test_scenario4_rings_without_zone_damping():
    """Why the shipped scenario 4 has zone damping: with body contact and B alone, link 6 rings at C1."""
    scenario = load_scenario(DIAGRAMS / FILES["4"])
    assert scenario.wall_field.zone_damping > 0
    scenario.wall_field.zone_damping = 0.0
    _, claims, _ = run_scenario(scenario, None, progress=False, plots=False)
    reversals = next(c for c in claims if c.name == "reversals_walls")
    assert not reversals.passed and reversals.value >= 3, reversals.detail
