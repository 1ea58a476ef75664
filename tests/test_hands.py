"""The simulated hands: bounded target speed, capped force, contact and release, direction.

Every test drives the real simulated station (a discrete MultibodyPlant whose
drives compensate gravity) with the hands of ``drake_energy_ctrl.people.hands``; with
a zero torque command the robot is free, so what moves it is the hand.
"""

import numpy as np
import pytest

from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource, LogVectorOutput

from drake_energy_ctrl.people.hands import AppliedForceAdder, HumanHands, TargetPath, cap_norm, release_scale
from drake_energy_ctrl.config import CartesianHand, JointHand, ScenarioError, loads_scenario
from drake_energy_ctrl.stations.sim_station import add_simulated_iiwa_station

Q0 = np.array([0.0, -0.15, 0.0, -1.7, 0.0, 0.35, 0.0])


def run_hands(hands, duration, q0=Q0):
    """Station (zero command) + hands; returns the logged time, forces, torques, targets, state."""
    builder = DiagramBuilder()
    station = add_simulated_iiwa_station(builder, q0=q0)
    zero = builder.AddSystem(ConstantVectorSource(np.zeros(7)))
    builder.Connect(zero.get_output_port(), station.GetInputPort("torque_commanded"))
    system = builder.AddSystem(HumanHands(station.plant, hands, 1e-3))
    for port in ("body_poses", "body_spatial_velocities", "state"):
        builder.Connect(station.GetOutputPort(port), system.GetInputPort(port))
    builder.Connect(system.GetOutputPort("applied_spatial_force"), station.GetInputPort("applied_spatial_force"))
    builder.Connect(system.GetOutputPort("applied_generalized_force"), station.GetInputPort("applied_generalized_force"))
    logs = {name: LogVectorOutput(system.GetOutputPort(name), builder, 1e-3)
            for name in ("hand_force", "hand_torque", "hand_target", "applied_generalized_force")}
    logs["state"] = LogVectorOutput(station.GetOutputPort("state"), builder, 1e-3)
    diagram = builder.Build()
    sim = Simulator(diagram)
    sim.AdvanceTo(duration)
    ctx = sim.get_context()
    out = {name: log.FindLog(ctx).data().T for name, log in logs.items()}
    out["time"] = logs["state"].FindLog(ctx).sample_times()
    H = len(hands)
    out["hand_force"] = out["hand_force"].reshape(-1, H, 3)
    out["hand_target"] = out["hand_target"].reshape(-1, H, 3)
    return out, station, system


def test_target_walks_the_path_at_the_given_speed_and_stays_at_the_end():
    path = TargetPath([0, 0, 0], [[0.1, 0, 0], [0.1, 0.2, 0]], speed=0.05)
    assert path.length == pytest.approx(0.3)
    taus = np.linspace(-1.0, 8.0, 901)
    pts = np.array([path.at(tau)[0] for tau in taus])
    step = np.linalg.norm(np.diff(pts, axis=0), axis=1)
    assert step.max() <= 0.05 * (taus[1] - taus[0]) + 1e-12
    np.testing.assert_allclose(path.at(2.0)[0], [0.1, 0, 0], atol=1e-12)  # the corner after 0.1 m
    np.testing.assert_allclose(path.at(4.0)[0], [0.1, 0.1, 0], atol=1e-12)
    np.testing.assert_allclose(path.at(7.0)[0], [0.1, 0.2, 0])  # held at the last waypoint
    np.testing.assert_allclose(path.at(3.0)[1], [0, 0.05, 0])  # velocity along the second segment
    np.testing.assert_allclose(path.at(7.0)[1], 0.0)
    np.testing.assert_allclose(path.at(-0.5)[0], 0.0)


def test_cap_and_release_scale():
    np.testing.assert_allclose(cap_norm(np.array([30.0, 40.0, 0.0]), 10.0), [6.0, 8.0, 0.0])
    np.testing.assert_allclose(cap_norm(np.array([3.0, 4.0, 0.0]), 10.0), [3.0, 4.0, 0.0])
    assert release_scale(1.0, 2.0, 0.5) == 1.0
    assert release_scale(2.25, 2.0, 0.5) == pytest.approx(0.5)
    assert release_scale(2.6, 2.0, 0.5) == 0.0
    assert release_scale(99.0, None, 0.5) == 1.0


@pytest.fixture(scope="module")
def drag():
    """A hand drags the free end effector 0.1 m along +y at 0.05 m/s, lets go at 3 s."""
    hands = [CartesianHand(name="ee", link="iiwa_link_7", path=[[0.0, 0.1, 0.0]], relative=True, speed=0.05,
                        contact=0.5, release=3.0, release_ramp=0.2)]
    return run_hands(hands, 3.5)


def test_no_force_before_contact_and_none_after_the_release(drag):
    out, _, _ = drag
    t, f = out["time"], np.linalg.norm(out["hand_force"][:, 0], axis=1)
    assert np.all(f[t < 0.5] == 0.0)
    assert np.all(f[t >= 3.2] == 0.0)
    assert f[(t > 0.6) & (t < 2.9)].min() > 0.0  # in contact while it drags and holds


def test_target_speed_is_bounded_and_the_robot_follows_the_hand(drag):
    out, _, _ = drag
    t, target = out["time"], out["hand_target"][:, 0]
    held = t > 0.51
    speed = np.linalg.norm(np.diff(target[held], axis=0), axis=1) / np.diff(t[held])
    assert speed.max() <= 0.05 + 1e-9
    # The target went 0.1 m along +y from where the end effector was at contact, and stopped there.
    first = int(np.argmax(np.linalg.norm(out["hand_force"][:, 0], axis=1) > 0))
    assert t[first] == pytest.approx(0.501)  # gripped at the tick at 0.5 s, pulling from the next one
    np.testing.assert_allclose(target[-1] - target[first], [0.0, 0.1, 0.0], atol=1e-9)
    # The free robot followed: its end effector ends about 0.1 m along +y.
    _, station, _ = drag
    ee = _link_state(station, out["state"], "iiwa_link_7", [0, np.searchsorted(t, 3.0)])[0]
    moved = ee[1] - ee[0]
    assert moved[1] == pytest.approx(0.1, abs=0.01)
    assert abs(moved[0]) < 0.01 and abs(moved[2]) < 0.01


def _link_state(station, states, link, rows):
    """Positions and velocities of a link origin at the given rows of the logged station state."""
    plant = station.plant
    ctx = plant.CreateDefaultContext()
    body = plant.GetBodyByName(link)
    p, v = [], []
    for i in rows:
        plant.SetPositionsAndVelocities(ctx, states[i])
        p.append(plant.EvalBodyPoseInWorld(ctx, body).translation())
        v.append(plant.EvalBodySpatialVelocityInWorld(ctx, body).translational())
    return np.array(p), np.array(v)


def test_force_is_the_spring_damper_from_the_link_to_the_target(drag):
    out, station, _ = drag
    t, f, target = out["time"], out["hand_force"][:, 0], out["hand_target"][:, 0]
    rows = [np.searchsorted(t, x) for x in (0.8, 1.3, 2.2)]  # walking, below the cap
    p, v = _link_state(station, out["state"], "iiwa_link_7", rows)
    expected = 1000.0 * (target[rows] - p) + 50.0 * (np.array([0.0, 0.05, 0.0]) - v)  # the defaults K, D
    np.testing.assert_allclose(f[rows], expected, atol=1e-6)


def test_force_points_to_the_target_when_the_link_cannot_follow():
    hands = [CartesianHand(name="lift", link="iiwa_link_1", path=[[0.0, 0.0, 0.5]], relative=True, speed=0.2,
                        max_force=40.0, contact=0.1)]
    out, _, _ = run_hands(hands, 0.6)
    f = out["hand_force"][-1, 0]
    np.testing.assert_allclose(f / np.linalg.norm(f), [0.0, 0.0, 1.0], atol=1e-6)


def test_a_blocked_hand_presses_with_the_capped_force_and_waits():
    """A vertical pull on link 1's origin cannot move it (joint 1 turns about z): the force caps."""
    hands = [CartesianHand(name="lift", link="iiwa_link_1", path=[[0.0, 0.0, 0.5]], relative=True, speed=0.2,
                        stiffness=1000.0, damping=50.0, max_force=40.0, contact=0.1)]
    out, _, _ = run_hands(hands, 1.5)
    t, f = out["time"], np.linalg.norm(out["hand_force"][:, 0], axis=1)
    assert f.max() == pytest.approx(40.0, rel=1e-9)
    assert f.max() <= 40.0 + 1e-9
    # The target waits about max_force / K = 40 mm ahead instead of walking the whole 0.5 m.
    lead = out["hand_target"][-1, 0, 2] - out["hand_target"][np.searchsorted(t, 0.102), 0, 2]
    assert lead == pytest.approx(0.04, abs=0.001)
    assert f[t > 0.6].min() == pytest.approx(40.0, rel=1e-3)


def test_joint_hand_turns_its_joint_only_and_towards_its_goal():
    hands = [JointHand(name="j4", joint="iiwa_joint_4", path=[-1.5], speed=0.25, stiffness=100.0,
                        damping=5.0, max_force=10.0, contact=0.2, release=1.5)]
    out, station, _ = run_hands(hands, 1.6)
    t, tau = out["time"], out["applied_generalized_force"]
    assert np.all(tau[:, [0, 1, 2, 4, 5, 6]] == 0.0)
    np.testing.assert_allclose(tau[:, 3], out["hand_torque"][:, 0])
    assert np.abs(tau[:, 3]).max() <= 10.0 + 1e-9
    assert tau[(t > 0.2) & (t < 0.4), 3].min() > 0.0  # from -1.7 towards -1.5: a positive torque
    q4 = out["state"][:, 3]
    assert q4[np.searchsorted(t, 1.0)] == pytest.approx(-1.5, abs=0.05)  # the free joint followed the hand
    np.testing.assert_allclose(out["hand_force"], 0.0)  # a joint hand has no Cartesian force


def test_adder_merges_the_forces_of_hands_and_pushes_in_a_scenario():
    from drake_energy_ctrl.wiring.builder import build_diagram
    from drake_energy_ctrl.wiring.logs import collect_log

    text = """
name: both
duration: 0.6
q0: [0.0, -0.15, 0.0, -1.7, 0.0, 0.35, 0.0]
controller: {mode: manual_guidance}
pushes:
  - !CartesianPush {name: p4, link: iiwa_link_4, force: [0, 0, -10], start: 0.0, ramp: 0.0, hold: 1.0}
hands:
  - !CartesianHand {name: h7, link: iiwa_link_7, path: [[0, 0.2, 0]], relative: true, speed: 0.1, contact: 0.1}
  - !JointHand {name: h2, joint: iiwa_joint_2, path: [0.5], speed: 0.25, contact: 0.1}
"""
    built = build_diagram(loads_scenario(text))
    assert isinstance(built.hands, HumanHands)
    assert any(isinstance(s, AppliedForceAdder) for s in built.diagram.GetSystems())
    sim = Simulator(built.diagram)
    sim.AdvanceTo(0.6)
    log = collect_log(built, sim.get_context())
    assert log["hand_force"].shape == (len(log["time"]), 2, 3)
    assert list(log["hand_names"]) == ["h7", "h2"]
    # The station sees the push, the Cartesian hand and the joint hand at once: its external torque
    # is J4^T F_push + J7^T F_hand + the joint hand's torque (all three nonzero).
    from drake_energy_ctrl.robot.kinematics import RobotKinematics
    from drake_energy_ctrl.robot.model import LINK_NAMES, make_controller_plant

    kin = RobotKinematics(make_controller_plant(), LINK_NAMES, "iiwa_link_7")
    for i in (300, len(log["time"]) - 1):
        k = kin.compute(log["q"][i], log["v"][i])
        J = k.translational_jacobians(np.array([3, 6]), k.p_WL[[3, 6]])
        expected = J[0].T @ log["push_force"][i, 0] + J[1].T @ log["hand_force"][i, 0]
        expected[1] += log["hand_torque"][i, 1]
        assert np.linalg.norm(log["hand_force"][i, 0]) > 0 and log["hand_torque"][i, 1] != 0
        np.testing.assert_allclose(log["tau_external"][i], expected, atol=1e-6)


@pytest.mark.parametrize(
    "hand, message",
    [
        ("{name: h, path: [[0, 0, 0]]}", r"hands\[0\]\.link: unknown link '' \(links: iiwa_link_1,"),
        ("!JointHand {name: h, path: [1.0]}", r"hands\[0\]\.joint: unknown joint '' \(joints: iiwa_joint_1,"),
        ("!JointHand {name: h, joint: iiwa_jiont_2, path: [1.0]}",
         r"hands\[0\]\.joint: unknown joint 'iiwa_jiont_2' \(did you mean 'iiwa_joint_2'\?\)"),
        ("{name: h, joint: iiwa_joint_2, path: [1.0]}",
         r"hands\[0\]\.joint: unknown field of !CartesianHand \(an untagged entry\); tag it !JointHand"),
        ("!Person {name: h, link: iiwa_link_7, path: [[0, 0, 0]]}",
         r"hands\[0\]: unknown type !Person \(types: !CartesianHand, !JointHand\)"),
        ("{name: h, link: iiwa_link_9, path: [[0, 0, 0]]}", r"hands\[0\]\.link: unknown link 'iiwa_link_9'"),
        ("{name: h, link: iiwa_link_7}", r"hands\[0\]\.path: must list at least one waypoint"),
        ("{name: h, link: iiwa_link_7, path: [[0, 0]]}", r"hands\[0\]\.path\[0\]: must be 3 values"),
        ("{name: h, link: iiwa_link_7, path: [[0, 0, 0]], speed: 0}", r"hands\[0\]\.speed: must be > 0"),
        ("{name: h, link: iiwa_link_7, path: [[0, 0, 0]], speed: 5}", r"hands\[0\]\.speed: a hand moves at most"),
        ("{name: h, link: iiwa_link_7, path: [[0, 0, 0]], max_force: -1}", r"hands\[0\]\.max_force: must be > 0"),
        ("{name: h, link: iiwa_link_7, path: [[0, 0, 0]], stiffness: -1}", r"hands\[0\]\.stiffness: must be >= 0"),
        ("{name: h, link: iiwa_link_7, path: [[0, 0, 0]], contact: 2, release: 1}", r"hands\[0\]\.release: must be after"),
        ("{name: h, link: iiwa_link_7, path: [[0, 0, 0]], contact: 50}", r"hands\[0\]\.contact: 50.0 s is not before"),
        ("!JointHand {name: h, joint: iiwa_joint_2}", r"hands\[0\]\.path: must list at least one angle"),
        ("!JointHand {name: h, joint: iiwa_joint_2, path: [[0, 0, 0]]}",
         r"hands\[0\]\.path\[0\]: must be a number, got \[0, 0, 0\]"),
        ("!JointHand {name: h, joint: iiwa_joint_2, path: [1.0], speed: 3}",
         r"hands\[0\]\.speed: a hand moves at most 2 rad/s, got 3\.0"),
        ("{name: h, link: iiwa_link_7, path: [[0, 0, 0]], stiffness: 0, damping: 0}",
         r"hands\[0\]\.stiffness: stiffness and damping are both 0"),
        ("{name: h, link: iiwa_link_7, path: [[0, 0, 0]], poin: [0, 0, 0]}", r"hands\[0\]\.poin: unknown field"),
        ("{name: '', link: iiwa_link_7, path: [[0, 0, 0]]}", r"hands\[0\]\.name: must not be empty"),
    ],
)
def test_bad_hand_is_refused_with_one_line_naming_the_field(hand, message):
    with pytest.raises(ScenarioError, match=message) as err:
        loads_scenario(f"name: s\nduration: 10\nhands:\n  - {hand}\n", source="s.yaml")
    assert "\n" not in str(err.value)


def test_duplicate_hand_names_and_hands_on_a_real_robot_are_refused():
    two = "  - {name: h, link: iiwa_link_7, path: [[0, 0, 0]]}\n" * 2
    with pytest.raises(ScenarioError, match=r"hands\[1\]\.name: duplicate hand name 'h'"):
        loads_scenario(f"name: s\nhands:\n{two}")
    with pytest.raises(ScenarioError, match=r"hands: simulated hands act on the simulated robot only"):
        loads_scenario("name: s\nrobot: !Fri {}\nhands:\n  - {name: h, link: iiwa_link_7, path: [[0, 0, 0]]}\n")
