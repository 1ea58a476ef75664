"""Randomized trials: drawn scenarios are valid and reproducible, the judge sees every kind of violation.

Kept small (a few trials of at most 1 s); the campaign itself is
``drake-energy-ctrl trials --runs 1000``.
"""

import numpy as np
import pytest

from drake_energy_ctrl.cli import main
from drake_energy_ctrl.studies.runner import Engine, read_table
from drake_energy_ctrl.studies.trials import MAX_TORQUE_STEP, contact_modes, judge, make_trial, run_trials
from drake_energy_ctrl.robot.model import LINK_NAMES


def test_a_trial_is_a_pure_function_of_its_seed():
    from drake_energy_ctrl.config import loads_scenario
    from pydrake.common.yaml import yaml_dump

    a, b, other = make_trial(5, 2), make_trial(5, 2), make_trial(5, 3)
    assert yaml_dump(a) == yaml_dump(b) and yaml_dump(a) != yaml_dump(other)
    s = loads_scenario(yaml_dump(a))
    assert 1 <= len(s.walls) <= 3 and s.duration <= 8.0
    assert len(s.trajectory.waypoints) >= 4
    if len(contact_modes()) > 1:
        assert "contact" in yaml_dump(a)


def test_trials_run_and_end_with_the_count(tmp_path, capsys):
    code = main(["trials", "--runs", "2", "--seed", "3", "--out", str(tmp_path), "--workers", "0",
                 "--max-duration", "1.0", "--quiet"])
    lines = capsys.readouterr().out.strip().splitlines()
    rows = read_table(tmp_path)
    assert len(rows) == 2 and all(r["error"] is None for r in rows), [r["error"] for r in rows]
    k = sum(bool(r["violated"]) for r in rows)
    assert lines[-1] == f"runs=2 violations={k}"
    assert code == (1 if k else 0)
    for r in rows:
        assert r["W_in"] >= 0 and r["V_fields_0"] == pytest.approx(0.0, abs=1e-12)
        assert r["max_torque_step"] <= MAX_TORQUE_STEP or "torque_step" in r["violations"]


@pytest.fixture(scope="module")
def real_log():
    """One real short trial's log."""
    from pydrake.common.yaml import yaml_dump

    from drake_energy_ctrl.studies.run import run_scenario
    from drake_energy_ctrl.config import loads_scenario

    scenario = loads_scenario(yaml_dump(make_trial(7, 0, max_duration=0.6)))
    log, _, _ = run_scenario(scenario, None, progress=False, plots=False)
    return log, scenario


def _copy(log):
    from drake_energy_ctrl.wiring.logs import RunLog

    return RunLog({k: (np.array(v, copy=True) if isinstance(v, np.ndarray) else v) for k, v in log.items()},
                  model=log.model)


def test_the_judge_passes_the_real_run_and_sees_each_violation(real_log):
    log, scenario = real_log
    clean = judge(log, log.model, scenario)
    assert clean["violations"] == "", clean
    cases = {
        "non_finite": lambda g: g["q"].__setitem__((5, 2), np.nan),
        "energy_untouched": lambda g: g["E_total"].__setitem__(3, 1.5 * log.model.E_max),
        "torque_step": lambda g: g["tau_commanded"].__setitem__((10, 3), g["tau_commanded"][10, 3] + 6.0),
        "torque_limit": lambda g: g["tau_commanded"].__setitem__((20, 5), log.model.effort_limits[5] + 0.1),
    }
    for name, spoil in cases.items():
        g = _copy(log)
        spoil(g)
        assert name in judge(g, g.model, scenario)["violations"].split(","), name


def test_the_judge_holds_bodies_only_to_walls_in_body_contact(real_log):
    """A body crossing a wall is a violation in body contact, and the paper's behaviour in origins contact."""
    import dataclasses

    log, scenario = real_log
    assert "body_distance" in log and len(log.model.walls) > 0
    results = {}
    for contact in ("body", "origins"):
        g = _copy(log)
        walls = tuple(dataclasses.replace(w, contact=contact) for w in log.model.walls)
        g.model = dataclasses.replace(log.model, walls=walls)
        bd = g["body_distance"]
        bd[np.isnan(bd)] = 1.0  # every pair judged, whatever the drawn wall's links
        bd[len(bd) // 2, 0, 0] = -0.01  # one body 10 mm through the first wall, mid-run
        results[contact] = judge(g, g.model, scenario)["violations"].split(",")
    assert "body_behind_wall" in results["body"]
    assert "body_behind_wall" not in results["origins"]


def test_drawn_bodies_start_outside_every_activation_zone():
    """With body contact a link's capsule, not only its origin, starts clear of every zone (5 mm margin)."""
    from pydrake.common.yaml import yaml_dump

    from drake_energy_ctrl.robot.body_geometry import link_capsules
    from drake_energy_ctrl.config import loads_scenario, wall_shapes
    from drake_energy_ctrl.studies.trials import _Model

    model, caps = _Model.get(), link_capsules()
    body_walls = 0
    for index in range(40):
        scenario = loads_scenario(yaml_dump(make_trial(11, index, max_duration=1.0)))
        a, b, r, link = model.capsules(scenario.q0)
        x = scenario.wall_field.activation_distance
        for (shape, links), wall in zip(wall_shapes(scenario), scenario.walls):
            if wall.contact_mode(scenario.wall_field) != "body":
                continue
            body_walls += 1
            rows = np.isin(caps.link_index, [LINK_NAMES.index(n) for n in links])
            assert shape.capsule_distance(a[rows], b[rows], r[rows])[0].min() >= x + 0.005
    assert body_walls > 5
