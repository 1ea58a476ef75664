"""``load_log`` rebuilds a log's ``RunModel`` once per scenario text: a second load of the same run shares it.

The speed is measured by ``scripts/bench_load_log.py`` (against numpy reading the same file), not here.
"""

from pathlib import Path

import numpy as np

from drake_energy_ctrl.config import load_scenario
from drake_energy_ctrl.studies.run import run_scenario
from drake_energy_ctrl.wiring.logs import load_log
from drake_energy_ctrl.wiring.run_model import RunModel

ROOT = Path(__file__).resolve().parents[1]


def test_a_second_load_shares_the_model_and_it_is_the_runs(tmp_path):
    scenario = load_scenario(ROOT / "diagrams" / "scenario1_multi_wall.yaml")
    log, _, _ = run_scenario(scenario, tmp_path, duration=0.1, progress=False, plots=False)
    first, again = load_log(tmp_path), load_log(tmp_path / "log.npz")
    assert again.model is first.model
    fresh = RunModel.from_scenario(scenario)
    assert first.model.point_names == fresh.point_names == log.model.point_names
    assert first.model.wall_names == fresh.wall_names
    assert first.model.scenario_yaml == fresh.scenario_yaml
    np.testing.assert_array_equal(first.model.acts_on, fresh.acts_on)
    np.testing.assert_array_equal(first["q"], log["q"])
