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


@pytest.mark.parametrize(
    "robot, message",
    [
        ("robot: !Fri {port: 99999}", "robot.port: must be in 0..65535 (0: any free port), got 99999"),
        ("robot: !Fri {port: thirty}", "robot.port: must be an integer, got 'thirty'"),
        ("robot: !Fri {send_period: 0}", "robot.send_period: must be 0.001 to 0.1 s (1 to 100 ms), got 0.0"),
        ("robot: !Fri {send_period: -0.001}", "robot.send_period: must be 0.001 to 0.1 s (1 to 100 ms), got -0.001"),
        ("robot: !Fri {send_period: 0.0015}", "robot.send_period: must be a whole number of ms, got 0.0015 s"),
        ("robot: !Fri {host: robot.local}", "robot.host: must be an IPv4 address or empty, got 'robot.local'"),
        ("robot: !Fri {bind_host: '300.1.1.1'}", "robot.bind_host: must be an IPv4 address or empty, got '300.1.1.1'"),
        ("robot: !Fri {protocol: fri3}", "robot.protocol: must be one of fri1, fri2.5, fri2.7, got 'fri3'"),
        ("robot: !Fri {receive_timeout: 0}", "robot.receive_timeout: must be > 0 s and finite, got 0.0"),
        ("robot: !Fri {max_torque: [1, 2]}", "robot.max_torque: must be empty or 7 positive values (N m), got [1.0, 2.0]"),
        ("robot: !Fri {min_quality: 4}", "robot.min_quality: must be 0 (POOR) to 3 (EXCELLENT), got 4"),
        ("robot: !Fri {prot: fri1}", "robot.prot: unknown field (did you mean 'port'?)"),
        ("robot: !Lcm {period: 0}", "robot.period: must be > 0 s, got 0.0"),
        ("robot: !Lcm {period: -0.005}", "robot.period: must be > 0 s, got -0.005"),
        ("robot: !Lcm {url: 'http://robot'}",
         "robot.url: must be an LCM URL udpm://... | memq://... | tcpq://... | file://..., got 'http://robot'"),
        ("robot: !Lcm {url: 'udpm://239.255.76.67:0'}",
         "robot.url: udpm:// needs a port in 1..65535 (udpm://ADDRESS:PORT), got '0'"),
        ("robot: !Lcm {url: 'udpm://192.168.1.2:7667'}",
         "robot.url: udpm:// needs a multicast IPv4 address (224.0.0.0/4), got '192.168.1.2'"),
        ("robot: !Lcm {status_channel: 'IIWA STATUS'}",
         "robot.status_channel: must be a channel name of letters, digits, '_', '-' or '/', got 'IIWA STATUS'"),
        ("robot: !Lcm {command_channel: IIWA_STATUS}",
         "robot.command_channel: must differ from status_channel, both are 'IIWA_STATUS'"),
        ("robot: !Sim {time_step: -0.001}", "robot.time_step: must be > 0, got -0.001"),
        ("robot: !Kuka {port: 30200}", "robot: unknown type !Kuka (types: !Sim, !Fri, !Lcm)"),
        ("robot: fri", "robot: must be one of !Sim, !Fri, !Lcm (e.g. !Sim {...}), got 'fri'"),
        ("robot: !Sim {}\nfri: {port: 99999}", "fri: unknown field"),
    ],
)
def test_bad_station_setting_exits_2_with_one_line(tmp_path, capsys, robot, message):
    bad = _with_robot(tmp_path, robot)
    line = _main_bad_input(capsys, "simulate", str(bad), "--out", str(tmp_path / "out"), "--quiet")
    assert line.startswith(f"error: {bad}: {message}"), line
    assert not (tmp_path / "out").exists()


def test_bad_station_setting_in_the_diagram_and_fri_sim_commands(tmp_path, capsys):
    bad = _with_robot(tmp_path, "robot: !Fri {port: 99999}")
    line = _main_bad_input(capsys, "diagram", str(bad), "--out", str(tmp_path / "d.dot"))
    assert line == f"error: {bad}: robot.port: must be in 0..65535 (0: any free port), got 99999"
    line = _main_bad_input(capsys, "fri-sim", "--scenario", str(bad))
    assert line == f"fri-sim: {bad}: robot.port: must be in 0..65535 (0: any free port), got 99999"


def test_invalid_utf8_exits_2_with_one_line(tmp_path, capsys):
    bad = tmp_path / "bad.yaml"
    bad.write_bytes(SCENARIO.read_bytes().replace(b"name: scenario1_multi_wall", b"name: sc\xe9nario"))
    line = _main_bad_input(capsys, "simulate", str(bad), "--out", str(tmp_path / "out"))
    assert line.startswith(f"error: {bad}: not UTF-8 text: byte 0xe9 at offset "), line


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


@pytest.mark.parametrize(
    "change, message",
    [
        ("Kt: [[2000, 0, 0], [0, 2000, 0], [0, 0, 2000]]", None),  # the shipped value: no error (control)
        ("Kt: [[1e308, 0, 0], [0, 1e308, 0], [0, 0, 1e308]]", "controller.Kt: its largest eigenvalue"),
        ("Kt: [[1e7, 0, 0], [0, 1e7, 0], [0, 0, 1e7]]", "controller.Kt: its largest eigenvalue 1e+07 N/m exceeds"),
        ("Kc: [[5000, 0, 0], [0, 5000, 0], [0, 0, 5000]]", "controller.Kc: its largest eigenvalue 5000 N m/rad exceeds"),
        ("Kt: [[10, 0, 0], [0, 10, 0], [0, 0, 10]]\n  Kr: [[1, 0, 0], [0, 1, 0], [0, 0, 1]]\n"
         "  Kc: [[1000, 0, 0], [0, 1000, 0], [0, 0, 1000]]", "controller.Kc: the spatial stiffness [[Kt, Kc], [Kc, Kr]] must be"),
        ("Kt: [[10, 0, 0], [0, 10, 0], [0, 0, 10]]\n  Kr: [[1, 0, 0], [0, 1, 0], [0, 0, 1]]\n"
         "  Kc: [[50, 0, 0], [0, 50, 0], [0, 0, 50]]", "controller.Kc: the spatial stiffness [[Kt, Kc], [Kc, Kr]] must be"),
        ("E_max: 1000.0", "controller.E_max: must be at most 20 J"),
        ("end_effector_frame: world", "controller.end_effector_frame: 'world' does not move with the arm"),
        ("end_effector_frame: iiwa_link_0", "controller.end_effector_frame: 'iiwa_link_0' does not move with the arm"),
    ],
)
def test_bad_controller_settings_exit_2_with_one_line(tmp_path, capsys, change, message):
    text = SCENARIO.read_text()
    assert "  Kt: [[2000, 0, 0], [0, 2000, 0], [0, 0, 2000]]" in text
    key = change.split(":")[0]
    bad = tmp_path / "bad.yaml"
    if key == "E_max":
        bad.write_text(text.replace("  E_max: 2.0", f"  {change}"))
    elif key == "end_effector_frame":
        bad.write_text(text.replace("  Kt: [[2000", f"  {change}\n  Kt: [[2000"))
    else:
        if "Kr:" in change:  # the change sets Kr too: drop the file's own Kr line (a key written twice is refused)
            text = "\n".join(line for line in text.splitlines() if not line.startswith("  Kr:")) + "\n"
        bad.write_text(text.replace("  Kt: [[2000, 0, 0], [0, 2000, 0], [0, 0, 2000]]", f"  {change}"))
    if message is None:
        from drake_energy_ctrl.scenario import load_scenario

        load_scenario(bad)
        return
    assert message in _one_line_error(capsys, ["simulate", str(bad), "--out", str(tmp_path / "out")])
    assert not (tmp_path / "out").exists()


def test_a_run_that_could_not_be_written_is_refused_before_it_runs(tmp_path, capsys):
    a_file = tmp_path / "a_file"
    a_file.write_text("")
    for out, message in ((a_file, "is a file, not a folder"), (a_file / "sub", "is a file, so")):
        line = _one_line_error(capsys, ["simulate", str(SCENARIO), "--out", str(out)])
        assert line.startswith("error: --out: ") and message in line
    line = _one_line_error(capsys, ["reproduce", "--out", str(a_file)])
    assert "--out:" in line


def test_durations_are_bounded(tmp_path, capsys):
    for value in ("inf", "nan", "1e9", "0"):
        line = _one_line_error(capsys, ["simulate", str(SCENARIO), "--out", str(tmp_path), "--duration", value])
        assert "--duration: must be > 0 and at most 3600 s" in line
    bad = tmp_path / "long.yaml"
    bad.write_text(SCENARIO.read_text().replace("duration: 20.0", "duration: 1e9"))
    assert "duration: must be at most 3600 s" in _one_line_error(capsys, ["simulate", str(bad), "--out", str(tmp_path)])


def test_a_hand_that_never_acts_is_refused(tmp_path, capsys):
    text = (ROOT / "diagrams" / "scenario2_multi_link.yaml").read_text()
    bad = tmp_path / "late_hand.yaml"
    bad.write_text(text.replace("duration: ", "duration: 0.5  # cut\n_old_duration: ", 1))
    # the cut file has an unknown field; write it properly instead
    import re

    bad.write_text(re.sub(r"^duration: .*$", "duration: 0.3", text, count=1, flags=re.M))
    line = _one_line_error(capsys, ["simulate", str(bad), "--out", str(tmp_path / "o")])
    assert re.search(r"hands\[0\]\.contact: .* s is not before the end of the run \(duration 0.3 s\)", line), line


@pytest.mark.parametrize("argv", [["simulat", "x"], ["simulate"], ["reproduce", "--jobs", "two", "--out", "x"]])
def test_argument_errors_are_one_line_with_a_help_hint(capsys, argv):
    line = _one_line_error(capsys, argv)
    assert line.startswith("error: drake-energy-ctrl") and "--help)" in line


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
    from drake_energy_ctrl.scenario import load_scenario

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


def test_a_push_no_person_could_apply_is_refused(tmp_path, capsys):
    text = (ROOT / "diagrams" / "scenario1_multi_wall.yaml").read_text()
    bad = tmp_path / "push.yaml"
    bad.write_text(text + "pushes:\n  - !CartesianPush {name: p, link: iiwa_link_4, force: [0, 0, -1e9], start: 1.0}\n")
    line = _one_line_error(capsys, ["simulate", str(bad), "--out", str(tmp_path / "o")])
    assert "pushes[0].force: 1e+09 N is more than a scripted push may apply (1000 N)" in line
    bad.write_text(text + "pushes:\n  - !JointPush {name: p, joint: iiwa_joint_2, torque: 1e6, start: 1.0}\n")
    line = _one_line_error(capsys, ["simulate", str(bad), "--out", str(tmp_path / "o")])
    assert "pushes[0].torque: 1000000.0 N m is more than a scripted push may apply (200 N m)" in line


def test_a_key_written_twice_is_refused_not_silently_overwritten(tmp_path, capsys):
    bad = tmp_path / "dup.yaml"
    bad.write_text(SCENARIO.read_text().replace("  E_max: 2.0", "  E_max: 2.0\n  E_max: 20.0"))
    line = _one_line_error(capsys, ["simulate", str(bad), "--out", str(tmp_path / "o")])
    assert "controller.E_max: written twice (lines" in line and "keep one" in line


def test_a_nan_allowed_point_is_named_as_such(tmp_path, capsys):
    bad = tmp_path / "nan.yaml"
    bad.write_text(SCENARIO.read_text().replace("allowed_point: [0.0, 0.0, 0.5]", "allowed_point: [.nan, 0.0, 0.5]", 1))
    line = _one_line_error(capsys, ["simulate", str(bad), "--out", str(tmp_path / "o")])
    assert "walls[0].shape.allowed_point: wall 'C1': allowed_point must be 3 finite numbers" in line
