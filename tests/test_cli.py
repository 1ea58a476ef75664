"""The command line, as a user runs it: exit codes, one-line errors, files written.

The catalogue of bad inputs (exit 2, one line naming the field) is tests/test_bad_inputs.py.
"""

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


def _with_robot(tmp_path, robot: str, name: str = "bad.yaml") -> Path:
    """Scenario 1 with its ``robot:`` section replaced by ``robot``."""
    text = SCENARIO.read_text()
    start = text.index("robot: !Sim")
    end = text.index("\n", text.index("time_step:", start)) + 1
    path = tmp_path / name
    path.write_text(text[:start] + robot + "\n" + text[end:])
    return path


def _main_bad_input(capsys, *argv) -> str:
    """Run the CLI in this process; it must exit 2 with exactly one line on stderr and no traceback."""
    from drake_energy_ctrl.cli import main

    assert main(list(argv)) == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err
    lines = err.splitlines()
    assert len(lines) == 1, err
    return lines[0]


def test_bad_station_setting_in_the_diagram_and_fri_sim_commands(tmp_path, capsys):
    bad = _with_robot(tmp_path, "robot: !Fri {port: 99999}")
    line = _main_bad_input(capsys, "diagram", str(bad), "--out", str(tmp_path / "d.dot"))
    assert line == f"error: {bad}: robot.port: must be in 0..65535 (0: any free port), got 99999"
    line = _main_bad_input(capsys, "fri-sim", "--scenario", str(bad))
    assert line == f"fri-sim: {bad}: robot.port: must be in 0..65535 (0: any free port), got 99999"


def test_fri_sim_takes_port_period_protocol_and_q0_from_the_robot_section(tmp_path):
    from drake_energy_ctrl.fri_sim.cli import build_parser, configs_from_args

    fri = _with_robot(tmp_path, "robot: !Fri {port: 30205, send_period: 0.002, protocol: fri2.7}", "fri.yaml")
    sim, _ = configs_from_args(build_parser().parse_args(["--scenario", str(fri)]))
    assert (sim.client_port, sim.send_period, sim.protocol) == (30205, 0.002, "fri2.7")
    assert sim.q0 == [0.0, -0.15, 0.0, -1.7, 0.0, 0.35, 0.0]
    sim, _ = configs_from_args(build_parser().parse_args(["--scenario", str(fri), "--client-port", "30300"]))
    assert sim.client_port == 30300  # an explicit option still wins
    sim, _ = configs_from_args(build_parser().parse_args(["--scenario", str(SCENARIO)]))
    assert (sim.client_port, sim.send_period, sim.protocol) == (30200, 0.001, "fri1")  # !Sim: FRI's defaults


def _one_line_error(capsys, argv) -> str:
    from drake_energy_ctrl.cli import main

    code = main(argv)
    err = capsys.readouterr().err
    lines = [line for line in err.splitlines() if line.strip()]
    assert code == 2, err
    assert len(lines) == 1 and "Traceback" not in err, err
    return lines[0]


def test_wall_potential_is_the_work_of_the_wall_force():
    import numpy as np

    from drake_energy_ctrl.constraints.potential import wall_field, wall_potential

    l, x, d_min = 10.0, 0.05, 1e-3
    for d in (0.002, 0.005, 0.01, 0.03):  # gamma = 2 in closed form
        closed = l / 2 * (np.log(x / d) - 2 * (x - d) / x + (x * x - d * d) / (2 * x * x))
        assert wall_potential(d, x, l, 2.0, d_min) == pytest.approx(closed, rel=1e-6)
    for gamma in (1.0, 2.0, 3.5):  # any gamma: -dV/dd is the force
        d, h = 0.01, 1e-6
        slope = (wall_potential(d + h, x, l, gamma, d_min) - wall_potential(d - h, x, l, gamma, d_min)) / (2 * h)
        assert -slope == pytest.approx(float(wall_field(np.array(d), x, 1 / x, l, gamma, d_min)[1]), rel=1e-4)
    assert wall_potential(x, x, l, 2.0, d_min) == 0.0


@pytest.mark.parametrize("gap_mm, refused", [(5.0, True), (11.0, True), (13.0, False)])
def test_a_start_pose_whose_wall_fields_hold_more_than_e_max_is_refused(tmp_path, capsys, gap_mm, refused):
    """Link 7 starts at x = 0.416 m: a plane at x = 0.416 + gap pushes it with V(gap) (E_max = 2 J at 11.6 mm)."""
    from drake_energy_ctrl.config import load_scenario

    text = SCENARIO.read_text()
    start = text.index("walls:")
    end = text.index("joint_limits:")
    plane = f"walls:\n  - {{name: P, links: [iiwa_link_7], contact: origins, shape: !Plane {{point: [{0.416 + gap_mm / 1000}, 0, 0], normal: [-1, 0, 0]}}}}\n\n"
    bad = tmp_path / "close.yaml"
    bad.write_text(text[:start] + plane + text[end:])
    if not refused:
        load_scenario(bad)
        return
    line = _one_line_error(capsys, ["simulate", str(bad), "--out", str(tmp_path / "o")])
    assert "q0: the wall fields hold" in line and "more than E_max = 2 J" in line
    assert "iiwa_link_7 starts" in line and "start it at least 11.6 mm away" in line

