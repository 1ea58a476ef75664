"""Scenario files: loading, defaults, and a clear one-line error for every bad input."""

from pathlib import Path

import numpy as np
import pytest

from drake_energy_ctrl.config import Fri, Lcm, ScenarioError, Sim, load_scenario, loads_scenario

ROOT = Path(__file__).resolve().parents[1]
SCENARIOS = sorted((ROOT / "diagrams").glob("*.yaml"))

GOOD = """
name: t
duration: 1.0
q0: [0.0, -0.15, 0.0, -1.7, 0.0, 0.35, 0.0]
walls:
  - name: C1
    shape: !Rectangle
      corners: [[0.5, -1.0, 0.0], [0.5, -1.0, 0.9], [0.5, 1.0, 0.9], [0.5, 1.0, 0.0]]
    contact: origins
"""


def test_shipped_scenarios_load():
    assert SCENARIOS, "no scenario files shipped in diagrams/"
    for path in SCENARIOS:
        s = load_scenario(path)
        assert s.name and s.description and s.duration > 0


def test_defaults_are_table_one():
    s = loads_scenario(GOOD)
    np.testing.assert_array_equal(s.controller.Kt, 2000 * np.eye(3))
    np.testing.assert_array_equal(s.controller.Kr, 100 * np.eye(3))
    np.testing.assert_array_equal(s.controller.Kc, np.zeros((3, 3)))
    np.testing.assert_array_equal(s.controller.B, 5 * np.eye(7))
    assert (s.controller.E_max, s.controller.P_max) == (2.0, 0.5)
    assert (s.wall_field.stiffness, s.wall_field.activation_distance, s.wall_field.gamma) == (10.0, 0.05, 2.0)
    assert (s.joint_limits.activation_lower, s.joint_limits.activation_upper, s.joint_limits.omega) == (0.2, 0.2, 0.025)
    assert s.wall_field.zone_damping == 0.0 and s.joint_limits.zone_damping == 0.0
    assert s.robot == Sim(time_step=0.001, target_realtime_rate=0.0) and s.simulated
    assert len(s.walls[0].links) == 7


def _with(extra: str) -> str:
    return GOOD + extra


@pytest.mark.parametrize(
    "text, message",
    [
        (GOOD + "durration: 3\n", r"durration: unknown field \(did you mean 'duration'\?\)"),
        (GOOD.replace("name: C1", "name: C1\n    cornrs: []"), r"walls\[0\]\.cornrs: unknown field"),
        (GOOD.replace("corners:", "cornrs:"), r"walls\[0\]\.shape\.cornrs: unknown field \(did you mean 'corners'\?\)"),
        (GOOD.replace("!Rectangle", "!Cone"), r"walls\[0\]\.shape: unknown type !Cone \(types: !Rectangle, !Plane, !Sphere, !Box, !Cylinder, !KeepInBox\)"),
        (GOOD.replace("name: C1", "name: C1\n    corners: []"), r"walls\[0\]\.corners: unknown field"),
        (GOOD.replace("shape: !Rectangle", "shape: !Plane"), r"walls\[0\]\.shape\.corners: unknown field \(known: point, normal\)"),
        (GOOD + "controller: {E_max: 0}\n", r"controller\.E_max: must be > 0, got 0"),
        (GOOD + "controller: {E_max: -2}\n", r"controller\.E_max: must be > 0"),
        (GOOD + "controller: {P_max: abc}\n", r"controller\.P_max: must be a number, got 'abc'"),
        (GOOD + "wall_field: {activation_distance: 0}\n", r"wall_field\.activation_distance: must be > 0"),
        (GOOD.replace("name: C1", "name: C1\n    activation_distance: -0.1"), r"walls\[0\]\.activation_distance: must be > 0"),
        (GOOD + "controller: {Kt: [[2000, 5, 0], [0, 2000, 0], [0, 0, 2000]]}\n", r"controller\.Kt: must be symmetric"),
        (GOOD + "controller: {Kr: [[100, 0, 0], [0, -1, 0], [0, 0, 100]]}\n", r"controller\.Kr: must be positive semi-definite"),
        (GOOD + "controller: {Kt: [2000, 2000, 2000]}\n", r"controller\.Kt\[0\]: must be a list"),
        (GOOD + "controller: {B: [[5]]}\n", r"controller\.B: must be 7x7"),
        (GOOD.replace("[0.0, -0.15, 0.0, -1.7, 0.0, 0.35, 0.0]", "[0.0, 0.1]"), r"q0: must be 7 values, got shape \(2,\)"),
        (GOOD.replace("[0.5, 1.0, 0.0]]", "[0.5, 1.0, 0.2]]"), r"walls\[0\]\.shape\.corners: wall 'C1': corners are not a rectangle"),
        (GOOD.replace("[0.5, 1.0, 0.0]]", "[0.6, 1.0, 0.0]]"), r"walls\[0\]\.shape\.corners: wall 'C1': corners are not a planar rectangle"),
        (GOOD.replace("[0.5, 1.0, 0.0]]", "]"), r"walls\[0\]\.shape\.corners: wall 'C1': corners must be 4 points"),
        (GOOD.replace("0.0]]\n", "0.0]]\n      allowed_point: [0.5, 0, 0.3]\n"),
         r"walls\[0\]\.shape\.allowed_point: wall 'C1': allowed_point \[0\.5, 0\.0, 0\.3\] lies in the plane"),
        (GOOD.replace("corners: [[0.5, -1.0, 0.0], [0.5, -1.0, 0.9], [0.5, 1.0, 0.9], [0.5, 1.0, 0.0]]", "{}"),
         r"walls\[0\]\.shape\.corners: wall 'C1': corners must be 4 points"),
        ("name: t\nwalls:\n  - {name: C1, shape: [0, 0, 1]}\n", r"walls\[0\]\.shape: must be one of !Rectangle, !Plane"),
        (GOOD + "  - name: C1\n    shape: !Plane {point: [0, 0, 0], normal: [0, 0, 1]}\n", r"walls\[1\]\.name: duplicate wall name 'C1'"),
        (GOOD + "  - name: F\n    shape: !Plane {point: [0, 0, 0], normal: [0, 0, 0]}\n",
         r"walls\[1\]\.shape\.normal: wall 'F': the plane's normal must be nonzero"),
        (GOOD + "  - name: F\n    shape: !Plane {normal: [0, 0, 1]}\n", r"walls\[1\]\.shape\.point: wall 'F': the plane's point must be 3"),
        (GOOD.replace("name: C1", "name: C1\n    links: [iiwa_link_77]"), r"walls\[0\]\.links\[0\]: unknown link 'iiwa_link_77'"),
        (GOOD + "robot: kuka\n", r"robot: must be one of !Sim, !Fri, !Lcm \(e\.g\. !Sim \{\.\.\.\}\), got 'kuka'"),
        (GOOD + "robot: !Kuka {}\n", r"robot: unknown type !Kuka \(types: !Sim, !Fri, !Lcm\)"),
        (GOOD + "robot: {port: 30200}\n", r"robot\.port: unknown field of !Sim \(an untagged entry\); tag it !Fri"),
        (GOOD + "sim: {time_step: 0.001}\n", r"sim: unknown field"),
        (GOOD + "controller: {mode: auto}\n", r"controller\.mode: must be one of automatic, manual_guidance"),
        (GOOD + "controller: {end_effector_frame: tool0}\n", r"controller\.end_effector_frame: unknown frame 'tool0'"),
        (GOOD + "trajectory: {waypoints: [{time: 1, position: [0.4, 0, 0.7]}, {time: 0.5, position: [0.4, 0, 0.7]}]}\n",
         r"trajectory\.waypoints\[1\]\.time: waypoint times must increase"),
        (GOOD + "trajectory: {waypoints: [{time: 0, position: [0.4, 0.7]}]}\n", r"trajectory\.waypoints\[0\]\.position: must be 3 values"),
        (GOOD + "pushes: [{name: p, link: iiwa_link_4, joint: iiwa_joint_2}]\n", r"pushes\[0\]\.joint: unknown field"),
        (GOOD + "pushes: [!JointPush {name: p, joint: iiwa_joint_9, torque: 1}]\n", r"pushes\[0\]\.joint: unknown joint 'iiwa_joint_9'"),
        (GOOD + "pushes: [{name: p, link: iiwa_link_44}]\n", r"pushes\[0\]\.link: unknown link 'iiwa_link_44' \(did you mean"),
        (GOOD + "pushes: [{name: p, link: iiwa_link_4, force: [0, 1]}]\n", r"pushes\[0\]\.force: must be 3 values"),
        (GOOD + "pushes: [!JointPush {name: p, joint: iiwa_joint_2, ramp: -1}]\n", r"pushes\[0\]\.ramp: must be >= 0"),
        (GOOD + "robot: !Fri {}\npushes: [{name: p, link: iiwa_link_4}]\n",
         r"pushes: scripted pushes act on the simulated robot only \(robot: !Sim\), got robot !Fri"),
        (GOOD + "joint_limits: {activation_lower: 0}\n", r"joint_limits\.activation_lower: must be > 0"),
        (GOOD + "joint_limits: {lower: [0, 0, 0]}\n", r"joint_limits\.lower: must be 7 values"),
        (GOOD + "claims: [!NoSuchClaim {}]\n", r"claims\[0\]: unknown type !NoSuchClaim"),
        (GOOD + "claims: [!EnergyBound {slak: 0.01}]\n", r"claims\[0\]\.slak: unknown field \(did you mean 'slack'\?\)"),
        (GOOD + "claims: [{kind: energy_bound}]\n", r"claims\[0\]: write the claim kind as a tag, e\.g\. !EnergyBound"),
        (GOOD + "claims: [!EnergyBound {slack: 2.0}]\n", r"claims: .*slack is a fraction of E_max"),
        (GOOD.replace("-0.15, 0.0, -1.7, 0.0, 0.35", "0.5, 0.0, -1.2, 0.0, 0.8"), r"q0: the origin of iiwa_link_\d starts 0\.\d+ m behind wall 'C1'"),
        (GOOD + "robot: !Sim {time_step: 0}\n", r"robot\.time_step: must be > 0"),
        (GOOD + "robot: !Sim {time_step: 0.02}\n", r"robot\.time_step: must be <= 0\.01 s"),
        (GOOD + "robot: !Sim {time_step: fast}\n", r"robot\.time_step: must be a number, got 'fast'"),
        (GOOD + "logging: {period: true}\n", r"logging\.period: must be a number, got True"),
        (GOOD + "joint_limits: {enabled: 1}\n", r"joint_limits\.enabled: must be true or false, got 1"),
        (GOOD + "controller: {mode: [automatic]}\n", r"controller\.mode: must be a string, got \['automatic'\]"),
        (GOOD + "controller: 3\n", r"controller: must be a mapping of fields, got 3"),
        (GOOD + "controller: !Sim {}\n", r"controller: takes no type tag, got !Sim"),
        (GOOD.replace("name: C1", "name: C1\n    links: iiwa_link_7"), r"walls\[0\]\.links: must be a list, got 'iiwa_link_7'"),
        (GOOD + "wall_field: {extra_points: {iiwa_link_9: [[0, 0, 0]]}}\n", r"wall_field\.extra_points\.iiwa_link_9: unknown link"),
        (GOOD + "wall_field: {extra_points: [[0, 0, 0]]}\n", r"wall_field\.extra_points: must be a mapping"),
        ("- just a list\n", r"must be a mapping of fields"),
        ("name: [unclosed\n", r"not valid YAML"),
    ],
)
def test_bad_input_fails_with_one_line_naming_the_field(text, message):
    with pytest.raises(ScenarioError, match=message) as info:
        loads_scenario(text, source="bad.yaml")
    text_of_error = str(info.value)
    assert text_of_error.startswith("bad.yaml: ")
    assert "\n" not in text_of_error


def test_missing_file_is_a_scenario_error(tmp_path):
    with pytest.raises(ScenarioError, match="no such scenario file"):
        load_scenario(tmp_path / "nope.yaml")


def test_plane_wall_keeps_its_normal_and_a_rectangle_is_oriented_by_allowed_point():
    from drake_energy_ctrl.constraints import PlaneWall, RectangleWall
    from drake_energy_ctrl.config import wall_shapes

    s = loads_scenario(GOOD.replace(
        "      corners: [[0.5, -1.0, 0.0], [0.5, -1.0, 0.9], [0.5, 1.0, 0.9], [0.5, 1.0, 0.0]]\n",
        "      corners: [[0.5, -1.0, 0.0], [0.5, 1.0, 0.0], [0.5, 1.0, 0.9], [0.5, -1.0, 0.9]]\n"
        "      allowed_point: [0, 0, 0.5]\n",
    ) + "  - name: floor\n    shape: !Plane {point: [0, 0, 0.05], normal: [0, 0, 2]}\n    links: [iiwa_link_7]\n")
    (c1, links1), (floor, links2) = wall_shapes(s)
    assert type(c1) is RectangleWall and type(floor) is PlaneWall
    np.testing.assert_allclose(c1.normal, [-1, 0, 0])  # the corners run the other way; allowed_point turns it
    np.testing.assert_allclose(floor.normal, [0, 0, 1])
    assert (c1.name, floor.name, links1, links2) == ("C1", "floor", list(s.walls[0].links), ["iiwa_link_7"])


def test_the_wall_shape_type_is_the_union_of_the_registry():
    import typing

    from drake_energy_ctrl.constraints.box import Box
    from drake_energy_ctrl.constraints.cylinder import Cylinder
    from drake_energy_ctrl.constraints.keep_in_box import KeepInBox
    from drake_energy_ctrl.constraints.plane import Plane
    from drake_energy_ctrl.constraints.rectangle import Rectangle
    from drake_energy_ctrl.constraints.shapes import SHAPES
    from drake_energy_ctrl.constraints.sphere import Sphere
    from drake_energy_ctrl.config import WallConfig

    assert SHAPES == (Rectangle, Plane, Sphere, Box, Cylinder, KeepInBox)
    assert typing.get_args(typing.get_type_hints(WallConfig)["shape"]) == SHAPES
    for shape in SHAPES:  # every registered shape validates and builds a named wall
        assert callable(shape.validate) and callable(shape.build)
    assert isinstance(WallConfig().shape, SHAPES[0])  # an untagged shape: the first one


def test_untagged_mappings_are_the_first_member_as_yaml_dump_typed_writes_them():
    from pydrake.common.yaml import yaml_dump_typed

    s = load_scenario(ROOT / "diagrams" / "scenario4_manual_guidance.yaml")
    text = yaml_dump_typed(s)
    assert "!JointHand" in text and "!CartesianHand" not in text and "!Rectangle" not in text
    assert "!FreelyMovable" in text and "!MinWallDistance" not in text  # claims too: tagged, the first untagged
    again = loads_scenario(text, source="dumped.yaml")
    assert again == s
    s = load_scenario(ROOT / "diagrams" / "scenario1_multi_wall_fri.yaml")
    text = yaml_dump_typed(s)
    assert "robot: !Fri" in text
    again = loads_scenario(text, source="dumped.yaml")
    assert again == s and type(again.robot) is Fri


def test_station_sections_are_typed_by_their_tag():
    s = loads_scenario(GOOD + "robot: !Fri {host: 192.170.10.2, port: 30201, send_period: 0.002, protocol: fri2.7}\n")
    assert type(s.robot) is Fri and not s.simulated
    assert (s.robot.host, s.robot.port, s.robot.send_period, s.robot.protocol) == ("192.170.10.2", 30201, 0.002, "fri2.7")
    assert s.robot.receive_timeout == 0.05  # not written: FriConfig's default
    s = loads_scenario(GOOD + "robot: !Lcm {url: 'udpm://239.255.76.67:7667?ttl=0', period: 0.002}\n")
    assert type(s.robot) is Lcm and (s.robot.url, s.robot.period, s.robot.status_channel) == (
        "udpm://239.255.76.67:7667?ttl=0", 0.002, "IIWA_STATUS")
    from drake_energy_ctrl.wiring.builder import control_period

    assert control_period(s) == 0.002


def test_a_simulated_controller_period_is_a_whole_number_of_plant_steps():
    from drake_energy_ctrl.wiring.builder import control_period

    s = loads_scenario(GOOD + "robot: !Sim {time_step: 0.001, controller_period: 0.005}\n")
    assert s.robot.controller_period == 0.005 and s.robot.controller_steps == 5
    assert control_period(s) == 0.001  # the station (the plant) still steps, and logs, at 1 ms
    assert loads_scenario(GOOD).robot.controller_steps == 1  # no field: every plant step
    assert loads_scenario(GOOD + "robot: !Sim {time_step: 0.002, controller_period: 0.01}\n").robot.controller_steps == 5
    with pytest.raises(ScenarioError, match=r"robot\.controller_period: must be a whole number of plant steps"):
        loads_scenario(GOOD + "robot: !Sim {time_step: 0.002, controller_period: 0.005}\n")


def test_a_station_set_in_code_is_checked_when_the_diagram_is_built():
    from drake_energy_ctrl.wiring.builder import build_diagram
    from drake_energy_ctrl.common.validation import ConfigError

    s = loads_scenario(GOOD)
    s.robot = Fri()
    s.robot.port = 99999  # FriConfig checks itself when made, not when a field is set later
    with pytest.raises(ConfigError, match=r"^robot\.port: must be in 0\.\.65535"):
        build_diagram(s)


def test_invalid_utf8_is_one_line(tmp_path):
    bad = tmp_path / "latin1.yaml"
    bad.write_bytes(b"name: t\ndescription: caf\xe9\n")
    with pytest.raises(ScenarioError, match=r"latin1\.yaml: not UTF-8 text: byte 0xe9 at offset 24$") as info:
        load_scenario(bad)
    assert "\n" not in str(info.value)


def _readme_section() -> str:
    """The user guide's scenario page and its people page (the hands' error lines), as a reader sees them."""
    return "\n".join((ROOT / "docs" / "user" / page).read_text() for page in ("scenarios.md", "people.md"))


def test_the_readme_example_loads_and_its_error_lines_are_what_the_loader_says():
    import re

    section = _readme_section()
    example = re.search(r"```yaml\n(.*?)```", section, re.S).group(1)
    example = "\n".join(line for line in example.splitlines() if "B: ..." not in line)  # elided in the docs
    s = loads_scenario(example, source="my.yaml")
    assert [type(w.shape).__name__ for w in s.walls] == ["Rectangle", "Plane", "Box", "Cylinder", "KeepInBox"]
    assert [type(h).__name__ for h in s.hands] == ["CartesianHand", "JointHand"]
    assert [type(p).__name__ for p in s.pushes] == ["CartesianPush", "JointPush"]
    assert s.walls[0].stiffness == 20.0 and s.walls[0].links == ["iiwa_link_7"] and len(s.walls[1].links) == 7

    shown = {line.strip()[len("error: "):] for line in section.splitlines() if line.strip().startswith("error: my.yaml: ")}
    c2 = "  - name: C2\n    shape: !Rectangle {corners: [[0.5, -1, 0.9], [-1, -1, 0.9], [-1, 1, 0.9], [0.5, 1, 0.93]]}\n"
    bad = {
        "controller.Kt": example.replace("Kt: [[2000, 0, 0]", "Kt: [[2000, 5, 0]"),
        "walls[1]": example.replace("  - name: floor\n", c2 + "  - name: floor\n"),
        "duraton": example.replace("duration:", "duraton:"),
        "q0": example.replace("q0: [0.0, -0.15, 0.0, -1.7, 0.0, 0.35, 0.0]", "q0: [0.0, 0.5, 0.0, -1.2, 0.0, 0.8, 0.0]"),
        "robot.port": example.replace("robot: !Sim {time_step: 0.001}", "robot: !Fri {port: 99999}"),
        "robot.friction.coulomb": example.replace(
            "robot: !Sim {time_step: 0.001}",
            "robot: !Sim {time_step: 0.001, friction: !CustomFriction {coulomb: [0.3, 0.2, 0.1, 0.2, 0.05, 0.1, -0.1]}}"),
        "hands[1].joint": example.replace("!JointHand {", "{"),
        "hands[0].speed": example.replace("relative: true, speed: 0.1", "relative: true, speed: 5.0"),
        "hands[1].path": example.replace("path: [-2.3]", "path: []"),
    }
    said = set()
    for field_path, text in bad.items():
        with pytest.raises(ScenarioError) as info:
            loads_scenario(text, source="my.yaml")
        assert str(info.value).startswith(f"my.yaml: {field_path}"), str(info.value)
        said.add(str(info.value))
    assert shown == said
