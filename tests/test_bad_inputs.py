"""The bad-input catalogue: every wrong input a user can give ``drake-energy-ctrl`` is answered alike.

Each case is a scenario file, a byte sequence or a command line that is
wrong in one place.  The command line runs in this process (``cli.main``)
and must exit 2 with exactly one line on stderr that names the field (or the
option) and says what is allowed: no traceback, nothing run, no output
folder made.  The loader's own field-by-field cases (``ScenarioError``) are
in ``tests/test_scenario.py``; this file holds the command-line catalogue,
one parametrised test per case.

Each case is ``(id, edit, line)``: ``edit`` turns scenario 1
(``diagrams/scenario1_multi_wall.yaml``) into the bad input, or is a command
line; ``line`` is the start of what stderr must say after ``error: ``
(``{bad}`` is the bad file's path, ``{tmp}`` the test's folder).
"""

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SCENARIO = ROOT / "diagrams" / "scenario1_multi_wall.yaml"
SCENARIO2 = ROOT / "diagrams" / "scenario2_multi_link.yaml"
KT = "  Kt: [[2000, 0, 0], [0, 2000, 0], [0, 0, 2000]]"


def robot(section: str):
    """Scenario 1 with its ``robot:`` section (``!Sim`` and its time step) replaced."""
    def edit(text):
        start = text.index("robot: !Sim")
        end = text.index("\n", text.index("time_step:", start)) + 1
        return text[:start] + section + "\n" + text[end:]
    return edit


def controller(line: str):
    """Scenario 1 with its Kt line replaced by ``line`` (which may set Kt, Kr, Kc, B ...)."""
    def edit(text):
        if "Kr:" in line:  # written once only: a key written twice is refused
            text = "\n".join(x for x in text.splitlines() if not x.startswith("  Kr:")) + "\n"
        assert KT in text
        return text.replace(KT, line)
    return edit


def replace(old: str, new: str, source: Path = SCENARIO):
    def edit(text):
        text = source.read_text() if source != SCENARIO else text
        assert old in text, old
        return text.replace(old, new, 1)
    return edit


def append(extra: str):
    return lambda text: text + extra


def plane_in_front(gap_mm: float):
    """Link 7's origin (at x = 0.416 m) in front of a plane ``gap_mm`` away: its field alone holds V(gap).

    The plane acts on the link origin (``contact: origins``); the body of link 7 reaches
    through it (a start pose the body check refuses, ``test_body_contact.py``).
    """
    def edit(text):
        start, end = text.index("walls:"), text.index("joint_limits:")
        plane = (f"walls:\n  - {{name: P, links: [iiwa_link_7], shape: !Plane {{point: [{0.416 + gap_mm / 1000}, 0, 0],"
                 f" normal: [-1, 0, 0]}}, contact: origins}}\n\n")
        return text[:start] + plane + text[end:]
    return edit


def diag(n: int, value: float) -> str:
    return "[" + ", ".join("[" + ", ".join(str(value if i == j else 0) for j in range(n)) + "]" for i in range(n)) + "]"


FRI = "robot: !Fri {%s}"
SIM = "robot: !Sim {time_step: 0.001, %s}"
OUT_ARGS = ["--quiet", "--no-plots"]

CASES = [
    # --- text that is not a scenario
    ("invalid_utf8", b"name: sc\xe9nario", "{bad}: not UTF-8 text: byte 0xe9 at offset "),
    ("duplicate_key", replace("  E_max: 2.0", "  E_max: 2.0\n  E_max: 20.0"),
     "{bad}: controller.E_max: written twice (lines"),
    ("unknown_key", replace("duration: 20.0", "duraton: 20.0"), "{bad}: duraton: unknown field (did you mean 'duration'?)"),
    # --- the controller's gains: bounded, and the spatial spring positive semi-definite as a whole
    ("Kt_1e308", controller(f"  Kt: {diag(3, 1e308)}"), "{bad}: controller.Kt: its largest eigenvalue"),
    ("Kt_1e7", controller(f"  Kt: {diag(3, 1e7)}"), "{bad}: controller.Kt: its largest eigenvalue 1e+07 N/m exceeds"),
    ("Kc_5000", controller(f"  Kc: {diag(3, 5000)}"), "{bad}: controller.Kc: its largest eigenvalue 5000 N m/rad exceeds"),
    ("B_1e6", controller(f"  B: {diag(7, 1e6)}\n{KT}"), "{bad}: controller.B: its largest eigenvalue 1e+06 N m s/rad exceeds"),
    ("B_negative", controller(f"  B: {diag(7, -1)}\n{KT}"), "{bad}: controller.B: must be positive semi-definite"),
    ("spring_indefinite_1000", controller(f"  Kt: {diag(3, 10)}\n  Kr: {diag(3, 1)}\n  Kc: {diag(3, 1000)}"),
     "{bad}: controller.Kc: the spatial stiffness [[Kt, Kc], [Kc, Kr]] must be"),
    ("spring_indefinite_50", controller(f"  Kt: {diag(3, 10)}\n  Kr: {diag(3, 1)}\n  Kc: {diag(3, 50)}"),
     "{bad}: controller.Kc: the spatial stiffness [[Kt, Kc], [Kc, Kr]] must be"),
    ("E_max_1000", replace("  E_max: 2.0", "  E_max: 1000.0"), "{bad}: controller.E_max: must be at most 20 J"),
    ("E_max_negative", replace("  E_max: 2.0", "  E_max: -1.0"), "{bad}: controller.E_max: must be > 0, got -1.0"),
    ("ee_frame_world", controller(f"  end_effector_frame: world\n{KT}"),
     "{bad}: controller.end_effector_frame: 'world' does not move with the arm"),
    ("ee_frame_link_0", controller(f"  end_effector_frame: iiwa_link_0\n{KT}"),
     "{bad}: controller.end_effector_frame: 'iiwa_link_0' does not move with the arm"),
    # --- durations and rates
    ("duration_1e9", replace("duration: 20.0", "duration: 1e9"), "{bad}: duration: must be at most 3600 s"),
    ("realtime_rate_1e-6", robot(SIM % "target_realtime_rate: 1e-6"), "{bad}: robot.target_realtime_rate: must be 0 (as fast as possible) or 0.01 to 100 x real time"),
    ("realtime_rate_negative", robot(SIM % "target_realtime_rate: -1"), "{bad}: robot.target_realtime_rate: must be 0 (as fast as possible) or 0.01 to 100 x real time"),
    # --- the FRI station, checked when the file is read
    ("fri_port_99999", robot(FRI % "port: 99999"), "{bad}: robot.port: must be in 0..65535 (0: any free port), got 99999"),
    ("fri_port_text", robot(FRI % "port: thirty"), "{bad}: robot.port: must be an integer, got 'thirty'"),
    ("fri_host_name", robot(FRI % "host: robot.local"), "{bad}: robot.host: must be an IPv4 address or empty, got 'robot.local'"),
    ("fri_bind_host", robot(FRI % "bind_host: '300.1.1.1'"), "{bad}: robot.bind_host: must be an IPv4 address or empty"),
    ("fri_send_period_0", robot(FRI % "send_period: 0"), "{bad}: robot.send_period: must be 0.001 to 0.1 s (1 to 100 ms), got 0.0"),
    ("fri_send_period_negative", robot(FRI % "send_period: -0.001"), "{bad}: robot.send_period: must be 0.001 to 0.1 s"),
    ("fri_send_period_fraction", robot(FRI % "send_period: 0.0015"),
     "{bad}: robot.send_period: must be a whole number of ms, got 0.0015 s"),
    ("fri_protocol", robot(FRI % "protocol: fri3"), "{bad}: robot.protocol: must be one of fri1, fri2.5, fri2.7, got 'fri3'"),
    ("fri_max_torque_short", robot(FRI % "max_torque: [1, 2]"),
     "{bad}: robot.max_torque: must be empty or 7 positive values (N m), got [1.0, 2.0]"),
    ("fri_max_torque_negative", robot(FRI % "max_torque: [1, 1, 1, 1, 1, 1, -1]"),
     "{bad}: robot.max_torque: must be empty or 7 positive values (N m)"),
    ("fri_receive_timeout_0", robot(FRI % "receive_timeout: 0"), "{bad}: robot.receive_timeout: must be > 0 s and finite, got 0.0"),
    ("fri_receive_timeout_inf", robot(FRI % "receive_timeout: .inf"), "{bad}: robot.receive_timeout: must be > 0 s and finite"),
    ("fri_startup_timeout", robot(FRI % "startup_timeout: -1"), "{bad}: robot.startup_timeout: must be > 0 s and finite"),
    ("fri_late_factor", robot(FRI % "late_factor: 0.5"), "{bad}: robot.late_factor: must be >= 1, got 0.5"),
    ("fri_torque_ramp_time", robot(FRI % "torque_ramp_time: -0.1"), "{bad}: robot.torque_ramp_time: must be >= 0 s"),
    ("fri_min_quality", robot(FRI % "min_quality: 4"), "{bad}: robot.min_quality: must be 0 (POOR) to 3 (EXCELLENT), got 4"),
    ("fri_joint_position_command", robot(FRI % "joint_position_command: target"),
     "{bad}: robot.joint_position_command: must be one of ipo, measured"),
    ("fri_measured_torque_sign", robot(FRI % "measured_torque_sign: 2"), "{bad}: robot.measured_torque_sign: must be +1 or -1"),
    ("fri_max_torque_step", robot(FRI % "max_torque_step: 0"), "{bad}: robot.max_torque_step: must be > 0 N m per cycle"),
    ("fri_speed_limit_factor", robot(FRI % "speed_limit_factor: 0.5"), "{bad}: robot.speed_limit_factor: must be >= 1"),
    ("fri_fade_out_cycles", robot(FRI % "fade_out_cycles: -1"), "{bad}: robot.fade_out_cycles: must be a whole number"),
    ("fri_max_lost_share", robot(FRI % "max_lost_share: 2"), "{bad}: robot.max_lost_share: must be a share 0 to 1, got 2.0"),
    ("fri_max_silence", robot(FRI % "max_silence: 0"), "{bad}: robot.max_silence: must be > 0 s and finite, got 0.0"),
    ("fri_unknown_field", robot(FRI % "prot: fri1"), "{bad}: robot.prot: unknown field (did you mean 'port'?)"),
    ("fri_section_untagged", append("fri: {port: 99999}\n"), "{bad}: fri: unknown field"),
    # --- the LCM station
    ("lcm_period_0", robot("robot: !Lcm {period: 0}"), "{bad}: robot.period: must be > 0 s, got 0.0"),
    ("lcm_period_negative", robot("robot: !Lcm {period: -0.005}"), "{bad}: robot.period: must be > 0 s, got -0.005"),
    ("lcm_url_nonsense", robot("robot: !Lcm {url: 'nonsense://'}"),
     "{bad}: robot.url: must be an LCM URL udpm://... | memq://... | tcpq://... | file://..., got 'nonsense://'"),
    ("lcm_url_http", robot("robot: !Lcm {url: 'http://robot'}"), "{bad}: robot.url: must be an LCM URL"),
    ("lcm_url_port_0", robot("robot: !Lcm {url: 'udpm://239.255.76.67:0'}"),
     "{bad}: robot.url: udpm:// needs a port in 1..65535 (udpm://ADDRESS:PORT), got '0'"),
    ("lcm_url_unicast", robot("robot: !Lcm {url: 'udpm://192.168.1.2:7667'}"),
     "{bad}: robot.url: udpm:// needs a multicast IPv4 address (224.0.0.0/4), got '192.168.1.2'"),
    ("lcm_channel_space", robot("robot: !Lcm {status_channel: 'IIWA STATUS'}"),
     "{bad}: robot.status_channel: must be a channel name of letters, digits"),
    ("lcm_channels_equal", robot("robot: !Lcm {command_channel: IIWA_STATUS}"),
     "{bad}: robot.command_channel: must differ from status_channel, both are 'IIWA_STATUS'"),
    # --- the simulated station and the station's type
    ("sim_time_step", robot("robot: !Sim {time_step: -0.001}"), "{bad}: robot.time_step: must be > 0, got -0.001"),
    ("sim_controller_period_not_a_step_multiple", robot("robot: !Sim {time_step: 0.001, controller_period: 0.0015}"),
     "{bad}: robot.controller_period: must be a whole number of plant steps (time_step 0.001 s: 0.001, 0.002, ... s), "
     "got 0.0015"),
    ("sim_controller_period_below_the_step", robot("robot: !Sim {time_step: 0.002, controller_period: 0.001}"),
     "{bad}: robot.controller_period: must be a whole number of plant steps"),
    ("sim_controller_period_0", robot("robot: !Sim {controller_period: 0}"),
     "{bad}: robot.controller_period: must be > 0, got 0.0"),
    ("sim_controller_period_1s", robot("robot: !Sim {controller_period: 1.0}"),
     "{bad}: robot.controller_period: must be at most 0.1 s, got 1.0"),
    ("sim_controller_period_text", robot("robot: !Sim {controller_period: slow}"),
     "{bad}: robot.controller_period: must be a number"),
    ("robot_unknown_tag", robot("robot: !Kuka {port: 30200}"), "{bad}: robot: unknown type !Kuka (types: !Sim, !Fri, !Lcm)"),
    ("robot_untagged_text", robot("robot: fri"), "{bad}: robot: must be one of !Sim, !Fri, !Lcm (e.g. !Sim {...}), got 'fri'"),
    # --- walls, people and the start pose
    ("allowed_point_nan", replace("allowed_point: [0.0, 0.0, 0.5]", "allowed_point: [.nan, 0.0, 0.5]"),
     "{bad}: walls[0].shape.allowed_point: wall 'C1': allowed_point must be 3 finite numbers"),
    ("push_1e9_N", append("pushes:\n  - !CartesianPush {name: p, link: iiwa_link_4, force: [0, 0, -1e9], start: 1.0}\n"),
     "{bad}: pushes[0].force: 1e+09 N is more than a scripted push may apply (1000 N)"),
    ("push_1e6_Nm", append("pushes:\n  - !JointPush {name: p, joint: iiwa_joint_2, torque: 1e6, start: 1.0}\n"),
     "{bad}: pushes[0].torque: 1000000.0 N m is more than a scripted push may apply (200 N m)"),
    ("hand_after_the_end", replace("duration: 15.0", "duration: 0.3", SCENARIO2),
     re.compile(r"\{bad\}: hands\[0\]\.contact: .* s is not before the end of the run \(duration 0.3 s\)")),
    ("start_5mm_from_a_wall", plane_in_front(5.0), "{bad}: q0: the wall fields hold"),
    ("start_11mm_from_a_wall", plane_in_front(11.0), "{bad}: q0: the wall fields hold"),
    ("start_behind_a_wall", replace("q0: [0.0, -0.15, 0.0, -1.7, 0.0, 0.35, 0.0]", "q0: [0.0, 0.5, 0.0, -1.2, 0.0, 0.8, 0.0]"),
     re.compile(r"\{bad\}: q0: the origin of iiwa_link_\d starts 0\.\d+ m behind wall 'C1'")),
    # --- options
    ("duration_inf", ["simulate", "{scenario}", "--out", "{tmp}/o", "--duration", "inf"],
     "--duration: must be > 0 and at most 3600 s"),
    ("duration_nan", ["simulate", "{scenario}", "--out", "{tmp}/o", "--duration", "nan"], "--duration: must be > 0"),
    ("duration_1e9_option", ["simulate", "{scenario}", "--out", "{tmp}/o", "--duration", "1e9"], "--duration: must be > 0"),
    ("duration_0", ["simulate", "{scenario}", "--out", "{tmp}/o", "--duration", "0"], "--duration: must be > 0"),
    ("controller_period_option_not_a_step_multiple",
     ["simulate", "{scenario}", "--out", "{tmp}/o", "--controller-period", "0.0025"],
     "--controller-period: must be a whole number of plant steps (time_step 0.001 s"),
    ("controller_period_option_nan", ["simulate", "{scenario}", "--out", "{tmp}/o", "--controller-period", "nan"],
     "--controller-period: must be finite, got nan"),
    ("controller_period_option_0.5", ["simulate", "{scenario}", "--out", "{tmp}/o", "--controller-period", "0.5"],
     "--controller-period: must be at most 0.1 s, got 0.5"),
    ("controller_period_option_on_fri",
     ["simulate", str(ROOT / "diagrams" / "scenario1_multi_wall_fri.yaml"), "--out", "{tmp}/o", "--controller-period", "0.005"],
     "--controller-period: sets the simulated robot's controller period (robot: !Sim); this scenario's robot is !Fri"),
    ("out_is_a_file", ["simulate", "{scenario}", "--out", "{tmp}/a_file"], "--out: {tmp}/a_file is a file, not a folder"),
    ("out_under_a_file", ["simulate", "{scenario}", "--out", "{tmp}/a_file/sub"],
     "--out: {tmp}/a_file is a file, so {tmp}/a_file/sub cannot be made"),
    ("out_unwritable", ["simulate", "{scenario}", "--out", "{unwritable}/run"], "--out: cannot write in {unwritable}"),
    ("reproduce_out_is_a_file", ["reproduce", "--out", "{tmp}/a_file"], "--out: {tmp}/a_file is a file, not a folder"),
    ("diagram_out_suffix", ["diagram", "{scenario}", "--out", "{tmp}/d.txt"], "--out: must end in .dot, .svg or .png"),
    ("reproduce_jobs_0", ["reproduce", "--out", "{tmp}/r", "--jobs", "0"], "--jobs: must be >= 1, got 0"),
    ("reproduce_unknown_scenario", ["reproduce", "--out", "{tmp}/r", "--scenarios", "1,9"],
     "--scenarios: unknown scenario '9'"),
    ("argparse_unknown_command", ["simulat", "x"], re.compile(r"drake-energy-ctrl: argument command: invalid choice.*--help\)$")),
    ("argparse_missing_argument", ["simulate"], re.compile(r"drake-energy-ctrl simulate: the following arguments are required.*--help\)$")),
    ("argparse_bad_type", ["reproduce", "--jobs", "two", "--out", "x"],
     re.compile(r"drake-energy-ctrl reproduce: argument --jobs: invalid int value: 'two' \(see .*--help\)$")),
    ("missing_file", ["simulate", "{tmp}/nope.yaml", "--out", "{tmp}/o"], "{tmp}/nope.yaml: no such scenario file"),
]


def _unwritable(tmp_path) -> Path:
    """A folder this process cannot write in: a read-only one, or for root /sys (the kernel refuses)."""
    import os

    if os.geteuid() == 0:
        return Path("/sys")
    folder = tmp_path / "read_only"
    folder.mkdir()
    folder.chmod(0o500)
    return folder


def _argv(edit, tmp_path, unwritable):
    """(argv, bad file or None, folder that must not appear)."""
    (tmp_path / "a_file").write_text("")
    fill = {"scenario": str(SCENARIO), "tmp": str(tmp_path), "unwritable": str(unwritable)}
    if isinstance(edit, list):
        argv = list(edit)
        for key, value in fill.items():
            argv = [a.replace("{" + key + "}", value) for a in argv]
        return argv, None, None
    bad = tmp_path / "bad.yaml"
    if isinstance(edit, bytes):
        bad.write_bytes(SCENARIO.read_bytes().replace(b"name: scenario1_multi_wall", edit))
    else:
        bad.write_text(edit(SCENARIO.read_text()))
    out = tmp_path / "out"
    return ["simulate", str(bad), "--out", str(out), *OUT_ARGS], bad, out


@pytest.mark.parametrize("edit, expected", [pytest.param(e, x, id=i) for i, e, x in CASES])
def test_bad_input_exits_2_with_one_line_naming_it(tmp_path, capsys, edit, expected):
    from drake_energy_ctrl.cli import main

    unwritable = _unwritable(tmp_path)
    argv, bad, out = _argv(edit, tmp_path, unwritable)
    code = main(argv)
    err = capsys.readouterr().err
    assert code == 2, err
    assert "Traceback" not in err
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1, err
    line = lines[0]
    fill = {"bad": str(bad), "tmp": str(tmp_path), "unwritable": str(unwritable)}
    if isinstance(expected, re.Pattern):
        pattern = expected.pattern
        for key, value in fill.items():
            pattern = pattern.replace(re.escape("{" + key + "}"), re.escape(value))
        assert re.search(pattern, line), line
    else:
        for key, value in fill.items():
            expected = expected.replace("{" + key + "}", value)
        assert line.startswith("error: " + expected), line
    if out is not None:
        assert not out.exists()  # refused before anything ran


def test_the_catalogue_covers_every_case_of_the_list_and_has_at_least_60():
    ids = {i for i, _, _ in CASES}
    assert len(ids) == len(CASES) >= 60
    required = {"invalid_utf8", "Kt_1e308", "ee_frame_world", "ee_frame_link_0", "fri_port_99999", "fri_host_name",
                "fri_send_period_0", "fri_protocol", "fri_max_torque_short", "fri_receive_timeout_0", "lcm_period_0",
                "lcm_url_nonsense", "out_is_a_file", "out_under_a_file", "out_unwritable", "duration_inf",
                "duration_1e9", "realtime_rate_1e-6", "spring_indefinite_1000", "Kt_1e7", "B_1e6", "push_1e9_N",
                "duplicate_key", "hand_after_the_end", "allowed_point_nan", "argparse_unknown_command",
                "start_5mm_from_a_wall"}
    assert required <= ids, required - ids
