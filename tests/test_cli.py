"""The command line, as a user runs it: exit codes, one-line errors, files written."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SCENARIO = ROOT / "diagrams" / "scenario1_multi_wall.yaml"


def _run(*args, cwd=None):
    return subprocess.run(
        [sys.executable, "-m", "drake_energy_ctrl.cli", *args], capture_output=True, text=True, timeout=300, cwd=cwd
    )


def test_bad_scenario_exits_2_with_one_line_and_no_traceback(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text(SCENARIO.read_text().replace("E_max: 2.0", "E_max: -1.0"))
    r = _run("simulate", str(bad), "--out", str(tmp_path / "out"))
    assert r.returncode == 2
    assert "Traceback" not in r.stderr
    lines = [line for line in r.stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and "controller.E_max: must be > 0, got -1.0" in lines[0], r.stderr
    assert not (tmp_path / "out").exists()


def test_unknown_key_names_the_field(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text(SCENARIO.read_text().replace("duration: 20.0", "duraton: 20.0"))
    r = _run("simulate", str(bad), "--out", str(tmp_path / "out"))
    assert r.returncode == 2 and "duraton: unknown field (did you mean 'duration'?)" in r.stderr


def test_missing_file_and_bad_option(tmp_path):
    r = _run("simulate", str(tmp_path / "nope.yaml"), "--out", str(tmp_path))
    assert r.returncode == 2 and "no such scenario file" in r.stderr
    r = _run("simulate", str(SCENARIO), "--out", str(tmp_path), "--duration", "-1")
    assert r.returncode == 2 and "--duration" in r.stderr
    r = _run("simulate")
    assert r.returncode == 2


def test_short_simulation_writes_logs_metrics_and_plots(tmp_path):
    out = tmp_path / "out"
    r = _run("simulate", str(SCENARIO), "--out", str(out), "--duration", "0.5")
    assert r.returncode == 0, r.stderr
    assert "real-time factor" in r.stdout
    doc = json.loads((out / "metrics.json").read_text())
    assert doc["run"]["simulated_time_s"] == 0.5
    assert {c["name"] for c in doc["claims"]} >= {"min_wall_distance", "energy_bound"}
    for name in ("log.npz", "log.csv", "diagram.dot", "fig4_energy.png"):
        assert (out / name).stat().st_size > 0


def test_diagram_command_writes_graphviz(tmp_path):
    r = _run("diagram", str(SCENARIO), "--out", str(tmp_path / "d.dot"))
    assert r.returncode == 0, r.stderr
    text = (tmp_path / "d.dot").read_text()
    assert "digraph" in text and "motion_spring" in text and "wall_fields" in text
    r = _run("diagram", str(SCENARIO), "--out", str(tmp_path / "d.txt"))
    assert r.returncode == 2
