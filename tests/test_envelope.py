"""The safety envelope (control/envelope.py) and the settings the loader refuses with it (config/model_checks.py)."""

import copy

import numpy as np
import pytest

from drake_energy_ctrl.cli import main
from drake_energy_ctrl.common.validation import ConfigError
from drake_energy_ctrl.config import load_scenario
from drake_energy_ctrl.config.model_checks import scenario_envelope
from drake_energy_ctrl.config.scenario import validate_scenario
from drake_energy_ctrl.constraints.potential import joint_limit_potential, wall_potential
from drake_energy_ctrl.control.envelope import absorbed_energy, joint_field_torque, wall_force
from drake_energy_ctrl.studies.reproduce import scenario_file

SCENARIO1 = scenario_file("scenario1_multi_wall.yaml")


@pytest.fixture(scope="module")
def scenario1():
    return load_scenario(SCENARIO1)


def test_the_integrals_match_the_fields_potentials():
    # Without a cap the energy taken out from x to d is the field's potential there (constraints/potential.py).
    for x, l, d_min in ((0.05, 10.0, 1e-3), (0.03, 5.0, 2e-3), (0.07, 40.0, 1e-3)):
        E, d_sat = absorbed_energy(lambda d: wall_force(d, x, l, 2.0, d_min), d_min, x, np.inf)
        assert E == pytest.approx(float(wall_potential(d_min, x, l, 2.0, d_min)), rel=1e-4) and d_sat == d_min
    E, _ = absorbed_energy(lambda d: joint_field_torque(d, 0.2, 0.025, 1e-3), 1e-3, 0.2, np.inf)
    assert E == pytest.approx(float(joint_limit_potential(1e-3, 0.2, 0.025, 1e-3)), rel=1e-4)
    # With a cap: the potential down to where the force reaches it, then the cap times the rest.
    E, d_sat = absorbed_energy(lambda d: joint_field_torque(d, 0.2, 0.025, 1e-3), 1e-3, 0.2, 40.0)
    assert float(joint_field_torque(d_sat, 0.2, 0.025, 1e-3)) == pytest.approx(40.0, rel=2e-3)
    expected = float(joint_limit_potential(d_sat, 0.2, 0.025, 1e-3)) + 40.0 * (d_sat - 1e-3)
    assert E == pytest.approx(expected, rel=2e-3)


def test_the_envelope_of_scenario1_names_its_walls_and_joints(scenario1, controller_plant, kinematics):
    env = scenario_envelope(scenario1)
    assert [w.name for w in env.walls] == ["C1", "C2"] and [j.joint for j in env.joints] == list(range(1, 8))
    kin = kinematics.compute(np.asarray(scenario1.q0), np.zeros(7))
    for w in env.walls:
        # The drives' force along the wall's direction: the joint torque it needs reaches an effort limit.
        i = scenario1.walls[[x.name for x in scenario1.walls].index(w.name)]
        assert i is not None
        assert 0 < w.F_drive_N < w.F_field_max_N and 1e-3 < w.d_sat_m < 0.025
        assert w.v_stop_m_s == pytest.approx(np.sqrt(2 * w.E_stop_J / w.m_eff_kg))
        # The wall brake (share 0.5) from the zone's edge, or the field alone where it stops more.
        assert w.E_stop_J == pytest.approx(max(w.E_field_J, 0.5 * w.F_drive_N * (0.05 - 1e-3)))
    for j in env.joints:  # the brake (share 0.5) stops more than the field alone
        assert j.E_stop_J >= j.E_field_J
        assert j.E_stop_J == pytest.approx(max(j.E_field_J, 0.5 * j.effort_Nm * 0.199))
        assert j.m_eff_kg_m2 == pytest.approx(1.0 / np.linalg.inv(kin.M)[j.joint - 1, j.joint - 1])
    assert env.E_stop_J == min([w.E_stop_J for w in env.walls] + [j.E_stop_J for j in env.joints])
    assert env.W_people_J == pytest.approx(env.E_stop_J - 2.0) and env.W_people_J > 0
    data = env.to_dict()
    assert data["weakest"] == env.weakest() and len(data["walls"]) == 2
    assert env.summary()[0].startswith("envelope: the fields stop")


def test_every_shipped_scenario_loads_inside_its_envelope():
    from drake_energy_ctrl.studies.reproduce import scenario_file as f

    for name in ("scenario1_multi_wall.yaml", "scenario2_multi_link.yaml", "scenario3_joint_limits.yaml",
                 "scenario4_manual_guidance.yaml", "scenario5_tool.yaml", "edge_wrap.yaml",
                 "paper/scenario1_multi_wall.yaml", "paper/scenario2_multi_link.yaml",
                 "paper/scenario4_manual_guidance.yaml"):
        env = scenario_envelope(load_scenario(f(name)))
        assert env.W_people_J > 1.5, name


def test_the_paper_files_credit_the_walls_field_alone():
    from drake_energy_ctrl.studies.reproduce import scenario_file as f

    env = scenario_envelope(load_scenario(f("paper/scenario1_multi_wall.yaml")))
    assert env.wall_braking == 0.0 and env.walls
    for w in env.walls:
        assert w.E_stop_J == w.E_field_J


def _refused(s) -> str:
    with pytest.raises(ConfigError) as e:
        validate_scenario(s)
    return str(e.value)


@pytest.mark.parametrize("E_max", (10.0, 20.0))
def test_an_E_max_the_fields_cannot_stop_is_refused(scenario1, E_max):
    s = copy.deepcopy(scenario1)
    s.controller.E_max, s.controller.P_max = E_max, 50.0
    assert _refused(s).startswith(f"controller.E_max: {E_max:g} J is more than wall 'C2' can stop (5.67 J at "
                                  "iiwa_link_7")


def test_a_stiffness_that_saturates_the_drives_at_the_zone_edge_is_refused(scenario1):
    s = copy.deepcopy(scenario1)
    s.wall_field.stiffness = 1e300
    assert _refused(s).startswith("wall_field.stiffness: wall 'C1''s force reaches the drives' 436 N at iiwa_link_6 "
                                  "already 50.0 mm from it")


def test_an_unreachable_waypoint_is_refused(scenario1):
    s = copy.deepcopy(scenario1)
    s.trajectory.waypoints[2].position = [5.0, 0.0, 0.5]
    assert _refused(s).startswith("trajectory.waypoints[2].position: 5.0")
    assert "beyond the arm's reach of 0.880 m" in _refused(s)


def test_a_hand_above_the_push_limit_is_refused():
    s = load_scenario(scenario_file("scenario2_multi_link.yaml"))
    s.hands[0].max_force = 1e6
    assert _refused(s) == "hands[0].max_force: 1e+06 N is more than a push may apply (1000 N)"


def test_the_cli_refuses_with_exit_2_and_one_line(tmp_path, capsys):
    text = SCENARIO1.read_text().replace("E_max: 2.0", "E_max: 12.0")
    assert "E_max: 12.0" in text
    path = tmp_path / "s.yaml"
    path.write_text(text)
    assert main(["simulate", str(path), "--out", str(tmp_path / "out"), "--quiet"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(f"error: {path}: controller.E_max: 12 J is more than wall")


def test_points_the_joints_cannot_move_along_a_wall_are_not_its_weakest_link(scenario1):
    """Link 1's and 2's origins lie on joint 1's axis: no joint moves them along C1's normal (J^T u = 0).

    With a soft wall (5 N/m: the field never saturates) their figure without the drives' cap once
    came out smallest and made the wall's F_drive inf, which no JSON file can hold.
    """
    import json

    s = copy.deepcopy(scenario1)
    s.wall_field.stiffness = 5.0
    env = scenario_envelope(s)
    assert all(np.isfinite(w.F_drive_N) and w.link not in ("iiwa_link_1", "iiwa_link_2") for w in env.walls)
    json.dumps(env.to_dict(), allow_nan=False)
    # A wall that acts on link 1 only: nothing reaches it from q0; its figures are None in the JSON.
    s.walls = s.walls[:1]
    s.walls[0].links = ["iiwa_link_1"]
    data = scenario_envelope(s).to_dict()
    assert data["walls"][0]["E_stop_J"] is None and data["walls"][0]["link"] == "none"
    json.dumps(data, allow_nan=False)
