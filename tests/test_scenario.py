"""Scenario files: loading, defaults, and a clear one-line error for every bad input."""

from pathlib import Path

import numpy as np
import pytest

from drake_energy_ctrl.scenario import Scenario, ScenarioError, load_scenario, loads_scenario

ROOT = Path(__file__).resolve().parents[1]
SCENARIOS = sorted((ROOT / "diagrams").glob("*.yaml"))

GOOD = """
name: t
duration: 1.0
q0: [0.0, -0.15, 0.0, -1.7, 0.0, 0.35, 0.0]
walls:
  - name: C1
    corners: [[0.5, -1.0, 0.0], [0.5, -1.0, 0.9], [0.5, 1.0, 0.9], [0.5, 1.0, 0.0]]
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
    assert s.robot == "sim" and s.sim.time_step == 0.001
    assert len(s.walls[0].links) == 7


def _with(extra: str) -> str:
    return GOOD + extra


@pytest.mark.parametrize(
    "text, message",
    [
        (GOOD + "durration: 3\n", r"durration: unknown field \(did you mean 'duration'\?\)"),
        (GOOD.replace("name: C1", "name: C1\n    cornrs: []"), r"walls\[0\]\.cornrs: unknown field"),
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
        (GOOD.replace("[0.5, 1.0, 0.0]]", "[0.5, 1.0, 0.2]]"), r"walls\[0\]\.corners: wall 'C1': corners are not a planar rectangle|walls\[0\]\.corners: .*not a rectangle"),
        (GOOD.replace("[0.5, 1.0, 0.0]]", "[0.6, 1.0, 0.0]]"), r"walls\[0\]\.corners: wall 'C1': corners are not a planar rectangle"),
        (GOOD.replace("[0.5, 1.0, 0.0]]", "]"), r"walls\[0\]\.corners: wall 'C1': corners must be 4 points"),
        (GOOD.replace("name: C1", "name: C1\n    links: [iiwa_link_77]"), r"walls\[0\]\.links\[0\]: unknown link 'iiwa_link_77'"),
        (GOOD + "robot: kuka\n", r"robot: must be one of sim, fri, lcm, got 'kuka'"),
        (GOOD + "controller: {mode: auto}\n", r"controller\.mode: must be one of automatic, manual_guidance"),
        (GOOD + "controller: {end_effector_frame: tool0}\n", r"controller\.end_effector_frame: unknown frame 'tool0'"),
        (GOOD + "trajectory: {waypoints: [{time: 1, position: [0.4, 0, 0.7]}, {time: 0.5, position: [0.4, 0, 0.7]}]}\n",
         r"trajectory\.waypoints\[1\]\.time: waypoint times must increase"),
        (GOOD + "trajectory: {waypoints: [{time: 0, position: [0.4, 0.7]}]}\n", r"trajectory\.waypoints\[0\]\.position: must be 3 values"),
        (GOOD + "pushes: [{name: p, link: iiwa_link_4, joint: iiwa_joint_2}]\n", r"pushes\[0\]: give either link"),
        (GOOD + "pushes: [{name: p, joint: iiwa_joint_9, torque: 1}]\n", r"pushes\[0\]\.joint: unknown joint 'iiwa_joint_9'"),
        (GOOD + "joint_limits: {activation_lower: 0}\n", r"joint_limits\.activation_lower: must be > 0"),
        (GOOD + "joint_limits: {lower: [0, 0, 0]}\n", r"joint_limits\.lower: must be 7 values"),
        (GOOD + "claims: [{kind: no_such_claim}]\n", r"claims: .*unknown kind 'no_such_claim'"),
        (GOOD + "claims: [{kind: energy_bound, slak: 0.01}]\n", r"claims: .*unknown parameter"),
        (GOOD.replace("-0.15, 0.0, -1.7, 0.0, 0.35", "0.5, 0.0, -1.2, 0.0, 0.8"), r"q0: the origin of iiwa_link_\d starts 0\.\d+ m behind wall 'C1'"),
        (GOOD + "sim: {time_step: 0}\n", r"sim\.time_step: must be > 0"),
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


def test_plane_wall_and_allowed_point_orient_the_normal():
    from drake_energy_ctrl.scenario import wall_shapes

    s = loads_scenario(GOOD.replace(
        "corners: [[0.5, -1.0, 0.0], [0.5, -1.0, 0.9], [0.5, 1.0, 0.9], [0.5, 1.0, 0.0]]",
        "point: [0.5, 0, 0]\n    normal: [1, 0, 0]\n    allowed_point: [0, 0, 0.5]",
    ))
    (shape, links), = wall_shapes(s)
    np.testing.assert_allclose(shape.normal, [-1, 0, 0])
