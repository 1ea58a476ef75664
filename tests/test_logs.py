"""Run logs written to .npz and .csv and read back."""

import csv

import numpy as np
import pytest

from drake_energy_ctrl.logs import RunLog, load_log, save_log


def _log(N=5):
    rng = np.random.default_rng(1)
    log = RunLog(meta={"E_max": 2.0, "walls": [{"name": "C1"}], "link_names": ["a", "b"], "wall_names": ["C1"]})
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
    assert back.meta == log.meta
    for key in log:
        np.testing.assert_array_equal(back[key], log[key])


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
