"""The speed-aware wall brake (terms/wall_fields.py, kernels/walls.py ``_pair_brake``)."""

import numpy as np
import pytest

from drake_energy_ctrl.constraints import PlaneWall, WallSet
from drake_energy_ctrl.control.terms.wall_fields import ConstrainedPoint, WallFields
from drake_energy_ctrl.robot.model import LINK_NAMES, joint_limits
from drake_energy_ctrl.common.validation import ConfigError

from conftest import Q1

RHO = 0.5
POINTS = [ConstrainedPoint(n, i) for i, n in enumerate(LINK_NAMES)]


def _plane_facing(p, gap):
    """A plane ``gap`` metres beyond point p along +x, repelling towards -x."""
    return PlaneWall(np.array([p[0] + gap, 0.0, 0.0]), np.array([-1.0, 0.0, 0.0]), "P")


@pytest.fixture(scope="module")
def effort(controller_plant):
    return joint_limits(controller_plant).effort


def _fields(wall, braking, effort, **kw):
    acts = np.zeros((7, 1), bool)
    acts[6] = True  # link 7's origin only
    return WallFields(WallSet([wall]), POINTS, acts, braking=braking, effort_limits=effort, **kw)


def _brake(kinematics, wall, q, v, effort):
    kin = kinematics.compute(q, v)
    return _fields(wall, RHO, effort).evaluate(kin).torque - _fields(wall, 0.0, None).evaluate(kin).torque, kin


def _towards_x(kinematics, q, speed):
    """Joint velocities that move link 7's origin along +x at ``speed`` m/s (least squares)."""
    kin = kinematics.compute(q, np.zeros(7))
    J = kin.translational_jacobians(np.array([6]), kin.p_WL[[6]])[0]
    return np.linalg.pinv(J) @ np.array([speed, 0.0, 0.0])


def test_the_brake_is_zero_for_motions_the_field_handles(kinematics, effort):
    p7 = kinematics.compute(Q1, np.zeros(7)).p_WL[6]
    for gap in (0.05, 0.02, 0.005):
        wall = _plane_facing(p7, gap)
        for speed in (0.05, -0.05, -1.0):  # the scenarios' approach speed, and moving away
            tau, _ = _brake(kinematics, wall, Q1, _towards_x(kinematics, Q1, speed), effort)
            assert np.all(tau == 0.0)


def test_the_brake_opposes_a_fast_approach_only_and_stays_within_the_drives(rng, kinematics, effort):
    p7 = kinematics.compute(Q1, np.zeros(7)).p_WL[6]
    active = 0
    for _ in range(300):
        gap = rng.uniform(-0.005, 0.12)
        v = _towards_x(kinematics, Q1, rng.uniform(-0.5, 3.0)) + rng.normal(scale=0.05, size=7)
        tau, kin = _brake(kinematics, _plane_facing(p7, gap), Q1, v, effort)
        assert float(tau @ v) <= 1e-12  # dissipative
        J = kin.translational_jacobians(np.array([6]), kin.p_WL[[6]])[0]
        g = J.T @ np.array([-1.0, 0.0, 0.0])
        F_drive = np.min(effort[np.abs(g) > 0] / np.abs(g[np.abs(g) > 0]))
        np.testing.assert_allclose(tau, g * (tau @ g) / (g @ g), atol=1e-9)  # a force along the normal
        assert float(tau @ g) / float(g @ g) <= F_drive * (1 + 1e-12)
        active += bool(np.any(tau))
    assert active > 50


def test_points_the_joints_barely_move_along_the_normal_get_no_runaway_brake(rng, kinematics, effort):
    """Link 1's and 2's origins lie on joint 1's axis: J^T u is round-off, F_drive = tau_max / |J^T u| huge.

    A randomized trial (seed 0, trial 65) once had the brake command 4.6e18 N m there: the approach
    speed came from the link twist while the lever came from J^T u, and their round-offs did not cancel.
    """
    acts = np.ones((7, 1), bool)
    for _ in range(200):
        q = Q1 + rng.normal(scale=0.3, size=7)
        v = rng.normal(scale=2.0, size=7)
        kin = kinematics.compute(q, v)
        normal = rng.normal(size=3)
        wall = PlaneWall(kin.p_WL[1] + 0.05 * normal / np.linalg.norm(normal), -normal, "P")
        fields = WallFields(WallSet([wall]), POINTS, acts, braking=RHO, effort_limits=effort)
        plain = WallFields(WallSet([wall]), POINTS, acts)
        tau_b = fields.evaluate(kin).torque - plain.evaluate(kin).torque
        assert np.all(np.isfinite(tau_b)) and float(tau_b @ v) <= 1e-9
        assert np.all(np.abs(tau_b) <= 7 * effort)  # at most the drives' force per point, seven points


def test_the_brake_is_continuous_in_the_velocity_behind_d_min(kinematics, effort):
    """v swept through zero with link 7 past d_min: Lipschitz, no step (s is held at d_min, module docstring).

    A jump keeps its size however fine the sweep; a Lipschitz function's largest change shrinks with the spacing.
    """
    p7 = kinematics.compute(Q1, np.zeros(7)).p_WL[6]
    wall = _plane_facing(p7, -0.002)  # 2 mm behind the wall
    direction = _towards_x(kinematics, Q1, 1.0)

    def largest_change(spacing):
        speeds = np.arange(0.4, -0.4, -spacing)
        taus = np.array([_brake(kinematics, wall, Q1, s * direction, effort)[0] for s in speeds])
        return np.abs(taus).max(), np.abs(np.diff(taus, axis=0)).max()

    top, coarse = largest_change(4e-3)
    _, fine = largest_change(1e-3)
    assert top > 100.0  # it brakes hard at the fast end (joint 2's share, N m)
    assert fine < 0.35 * coarse  # shrinks with the spacing (0.25 for a smooth function)


def test_a_broken_state_reaches_the_torque(kinematics, effort):
    p7 = kinematics.compute(Q1, np.zeros(7)).p_WL[6]
    kin = kinematics.compute(Q1, np.full(7, np.nan))
    assert np.all(np.isnan(_fields(_plane_facing(p7, 0.01), RHO, effort).evaluate(kin).torque))


@pytest.mark.parametrize("braking, effort_limits, line", [
    (1.0, None, "wall_field.braking: a share of the drives' force below 1"),
    (-0.1, None, "wall_field.braking: must be >= 0"),
    (0.5, None, "wall_field.braking: the brake needs the effort limits"),
    (0.5, np.zeros(7), "wall_field.braking: effort limits must be finite and > 0"),
])
def test_bad_brakes_are_refused_in_one_line(braking, effort_limits, line):
    wall = PlaneWall(np.array([1.0, 0.0, 0.0]), np.array([-1.0, 0.0, 0.0]), "P")
    with pytest.raises(ConfigError) as e:
        _fields(wall, braking, effort_limits)
    assert str(e.value).startswith(line) and "\n" not in str(e.value)


THROW = """
name: wall_throw
duration: 1.2
robot: !Sim {friction: !NoFriction {}}
q0: [0.0, -0.15, 0.0, -1.7, 0.0, 0.35, 0.0]
controller: {mode: manual_guidance}
wall_field: {braking: %s}
walls:
  - name: P
    shape: !Plane {point: [0.7, 0, 0], normal: [-1, 0, 0]}
pushes:
  - !CartesianPush {name: throw, link: iiwa_link_7, force: [200, 0, 0], start: 0.1, ramp: 0.05, hold: 0.3, release: 0.05}
figures: []
"""


def _throw(braking):
    from drake_energy_ctrl.studies.run import run_scenario
    from drake_energy_ctrl.config import loads_scenario

    log, _, _ = run_scenario(loads_scenario(THROW % braking), None, progress=False, plots=False)
    return np.asarray(log["wall_distance"]).min(), np.abs(np.diff(np.asarray(log["tau_commanded"]), axis=0)).max()


def test_a_link_thrown_at_a_wall_stops_before_it_with_the_brake():
    """A 200 N push on link 7 for 0.3 s (frictionless, no spring) throws its body at a plane 28 cm away."""
    distance, _ = _throw(0.0)
    assert distance < 0.0  # the field alone (eqs. 16-22) lets the body through
    distance, step = _throw(RHO)
    assert distance > 0.005
    assert step < 10.0


def _scenario1_push(braking):
    """Shipped scenario 1 (body contact, published friction) with a person pushing link 7 up, at C2, with 80 N."""
    from drake_energy_ctrl.config import load_scenario
    from drake_energy_ctrl.config.people import CartesianPush
    from drake_energy_ctrl.studies.reproduce import scenario_file

    s = load_scenario(scenario_file("scenario1_multi_wall.yaml"))
    s.duration, s.figures = 3.0, []
    s.pushes = [CartesianPush(name="up", link="iiwa_link_7", force=[0.0, 0.0, 80.0], start=1.0, ramp=0.05,
                              hold=0.69, release=0.05)]
    s.wall_field.braking = braking
    return s


def test_a_push_far_outside_the_envelope_is_reported_so_and_the_brake_still_holds_c2():
    from drake_energy_ctrl.config.model_checks import scenario_envelope
    from drake_energy_ctrl.studies.run import run_scenario
    from drake_energy_ctrl.studies.trials_draw import _Model, people_work_estimate

    s = _scenario1_push(0.0)
    assert people_work_estimate(s, _Model.get()) > 50 * scenario_envelope(s).W_people_J  # far outside
    bodies = {}
    for braking in (0.0, RHO):
        log, _, _ = run_scenario(_scenario1_push(braking), None, progress=False, plots=False)
        bodies[braking] = np.asarray(log["body_distance"]).min()
    assert bodies[0.0] < 0.0  # the field alone: link 7's body through C2
    assert bodies[RHO] > 0.005
