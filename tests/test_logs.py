"""Run logs written to .npz and .csv and read back."""

import csv

import numpy as np
import pytest

from drake_energy_ctrl.wiring.logs import RunLog, load_log, save_log
from drake_energy_ctrl.wiring.run_model import RunModel
from drake_energy_ctrl.config import load_scenario

from test_scenario1 import SCENARIO


def _log(N=5, model=None):
    rng = np.random.default_rng(1)
    log = RunLog(model=model)
    log["time"] = np.arange(N) * 1e-3
    log["q"] = rng.normal(size=(N, 7))
    log["E_total"] = rng.uniform(size=N)
    log["wall_distance"] = rng.normal(size=(N, 2, 1))
    log["ee_position"] = rng.normal(size=(N, 3))
    log["link_names"] = np.array(["a", "b"])
    log["wall_names"] = np.array(["C1"])
    log["push_names"] = np.array([], dtype=str)
    return log


def test_npz_round_trip(tmp_path):
    log = _log()
    npz, _ = save_log(log, tmp_path)
    back = load_log(npz)
    assert back.model is None
    for key in log:
        np.testing.assert_array_equal(back[key], log[key])


def test_a_saved_log_re_reads_into_the_same_run_model(tmp_path):
    model = RunModel.from_scenario(load_scenario(SCENARIO))
    npz, _ = save_log(_log(model=model), tmp_path)
    back = load_log(npz).model
    assert back.scenario_yaml == model.scenario_yaml
    assert back.wall_names == model.wall_names == ("C1", "C2") and back.point_names == model.point_names
    np.testing.assert_array_equal(back.acts_on, model.acts_on)
    np.testing.assert_array_equal(back.joint_limits.q_upper, model.joint_limits.q_upper)
    for a, b in zip(back.walls, model.walls):
        assert (a.name, a.links, a.stiffness, a.activation_distance) == (b.name, b.links, b.stiffness, b.activation_distance)
        np.testing.assert_array_equal(a.shape.corners(), b.shape.corners())
    assert (back.E_max, back.P_max, back.mode, back.robot) == (model.E_max, model.P_max, model.mode, model.robot)


def test_csv_has_named_columns_one_row_per_sample(tmp_path):
    log = _log()
    _, path = save_log(log, tmp_path)
    with path.open() as fh:
        rows = list(csv.reader(fh))
    header = rows[0]
    assert header[0] == "time"
    assert "q[6]" in header and "E_total" in header
    assert "wall_distance[b,C1]" in header and "ee_position[z]" in header
    assert len(rows) == 1 + 5
    col = header.index("wall_distance[b,C1]")
    assert float(rows[3][col]) == pytest.approx(log["wall_distance"][2, 1, 0], rel=1e-8)
