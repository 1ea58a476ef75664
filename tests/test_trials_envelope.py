"""Trials inside and beyond the safety envelope (studies/trials.py with control/envelope.py)."""

import numpy as np
import pytest

from pydrake.common.yaml import yaml_dump

from drake_energy_ctrl.config import loads_scenario
from drake_energy_ctrl.config.model_checks import scenario_envelope
from drake_energy_ctrl.studies.trials import INSIDE_SHARE, _Model, judge, make_trial, people_work_estimate


def _drawn(seed, index, beyond):
    s = loads_scenario(yaml_dump(make_trial(seed, index, beyond=beyond)))
    return s, people_work_estimate(s, _Model.get()), scenario_envelope(s).W_people_J


def test_people_are_drawn_inside_the_envelope_by_default_and_outside_with_beyond():
    inside = outside = 0
    for index in range(12):
        s, work, allowed = _drawn(3, index, beyond=False)
        assert work <= INSIDE_SHARE * allowed * (1 + 1e-9)
        inside += bool(s.hands or s.pushes)
        s, work, allowed = _drawn(3, index, beyond=True)
        assert s.hands or s.pushes
        assert work > allowed
        outside += 1
    assert inside >= 4 and outside == 12


def test_the_work_estimate_grows_with_the_people(controller_plant):
    s, work, _ = _drawn(3, 1, beyond=True)
    raw = make_trial(3, 1, beyond=True)
    for hand in raw["hands"]:
        hand["max_force"] *= 0.5
    for push in raw["pushes"]:
        if "force" in push:
            push["force"] = [0.5 * c for c in push["force"]]
        else:
            push["torque"] *= 0.5
    half = people_work_estimate(loads_scenario(yaml_dump(raw)), _Model.get())
    assert 0.25 * work - 1e-9 <= half <= 0.5 * work + 1e-9


@pytest.fixture(scope="module")
def short_log():
    from drake_energy_ctrl.studies.run import run_scenario

    scenario = loads_scenario(yaml_dump(make_trial(7, 0, max_duration=0.6)))
    log, _, _ = run_scenario(scenario, None, progress=False, plots=False)
    return log, scenario


def test_beyond_the_envelope_only_hard_failures_are_violations(short_log):
    from drake_energy_ctrl.wiring.logs import RunLog

    log, scenario = short_log
    env = scenario_envelope(scenario)
    g = RunLog({k: (np.array(v, copy=True) if isinstance(v, np.ndarray) else v) for k, v in log.items()},
               model=log.model)
    g["tau_commanded"][10, 3] += 6.0  # a torque step: a violation inside, a degradation beyond
    inside = judge(g, g.model, scenario, envelope=env)
    beyond = judge(g, g.model, scenario, envelope=env, beyond=True)
    assert "torque_step" in inside["violations"] and inside["violated"]
    assert beyond["violations"] == "" and not beyond["violated"] and "torque_step" in beyond["degraded"]
    assert inside["W_people_J"] == pytest.approx(env.W_people_J)
    assert inside["envelope_margin_J"] == pytest.approx(env.W_people_J - inside["W_in"])
    g["tau_commanded"][20, 5] = log.model.effort_limits[5] + 0.1  # above the effort limit: a violation in both
    assert "torque_limit" in judge(g, g.model, scenario, envelope=env, beyond=True)["violations"]


def test_a_25_J_push_is_outside_the_envelope_by_the_loaders_figure():
    """The issue's push of 43 N on link 7 for 0.74 s (25 J of work measured): far beyond W_people."""
    raw = make_trial(1, 0)
    raw["hands"] = []
    raw["pushes"] = [{"_tag": "!CartesianPush", "name": "push_c", "link": "iiwa_link_7", "force": [0.0, -43.0, 0.0],
                      "start": 0.5, "ramp": 0.2, "hold": 0.74, "release": 0.2}]
    s = loads_scenario(yaml_dump(raw))
    allowed = scenario_envelope(s).W_people_J
    assert 0 < allowed < 25.0 < people_work_estimate(s, _Model.get())
