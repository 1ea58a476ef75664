"""Body contact (``wall_field: {contact: body}``): the field on the link capsules.

- The torque of ``WallFields`` in body mode is ``-dV/dq`` of ``V = sum v(d)``
  over (capsule, wall) pairs, by central finite differences on random
  configurations placed near a rectangle's face, edge and corner, a plane and a
  sphere (the witness point slides over the capsule as q moves), with the force
  at the witness point (``spread_force=False``).
- The spread force (the default): a capsule turning through parallel to a plane
  or a rectangle's face moves its force continuously (at the witness point the
  torque jumps by the force times the capsule's length); where the axis is steep
  the spread point stays within two sample spacings of the witness point.
- A person's hand pushes the middle of the upper arm (between the link 3 and
  link 4 origins) against a wall's edge: with ``origins`` the arm's body goes
  through the wall (the origins pass beyond its edges), with ``body`` it does not.
- The mode reaches the controller from the scenario, per wall.
"""

import numpy as np
import pytest

from drake_energy_ctrl.constraints import PlaneWall, RectangleWall, SphereWall, WallSet
from drake_energy_ctrl.robot.model import LINK_NAMES
from drake_energy_ctrl.robot.body_geometry import link_capsules
from drake_energy_ctrl.control.terms.wall_fields import ConstrainedPoint, WallFields

from conftest import random_configuration

X, L, D_MIN = 0.05, 10.0, 1e-3


def potential(d):
    """v(d) of one pair for gamma = 2: the work of ``sigma l d`` from d out to x (closed form), J."""
    d = np.clip(d, D_MIN, X)
    return 0.5 * L * (np.log(X / d) - 2.0 * (X - d) / X + (X * X - d * d) / (2.0 * X * X))


def _field(wall, mask, spread_force=False):
    points = [ConstrainedPoint(n, i) for i, n in enumerate(LINK_NAMES)]
    return WallFields(WallSet([wall]), points, mask.reshape(7, 1), L, X, 2.0, D_MIN, 0.0, 7,
                      capsules=link_capsules(), body=[True], spread_force=spread_force)


def _distances(kinematics, wall, q):
    caps = link_capsules()
    kin = kinematics.compute(q, np.zeros(7))
    a, b = caps.in_world(kin.p_WL, kin.R_WL)
    return wall.capsule_distance(a, b, caps.radius)


def _moved(wall, shift):
    if isinstance(wall, SphereWall):
        return SphereWall(wall.center + shift, wall.radius, wall.name)
    if isinstance(wall, PlaneWall):
        return PlaneWall(wall.p_WC + shift, wall.normal, wall.name)
    return RectangleWall(wall.p_WC + shift, wall.R_WC, wall.half_extents, wall.name)


def _random_rotation(rng):
    q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    return q * np.sign(np.linalg.det(q))


def _feature(wall, point):
    """'face', 'edge' or 'corner': where on the rectangle its nearest point to ``point`` lies."""
    s, t = (wall.nearest_point(point) - wall.p_WC) @ wall.R_WC[:, :2]
    h1, h2 = wall.half_extents
    at = int(abs(abs(s) - h1) < 1e-9) + int(abs(abs(t) - h2) < 1e-9)
    return ("face", "edge", "corner")[int(at)]


def _near_wall(kinematics, controller_plant, rng, kind):
    """A configuration, a wall with one link capsule 5-45 mm from it, and the links it acts on.

    The wall acts on every link whose capsule is clear of d_min (so the potential is smooth
    there); a random wall is moved along the repelling direction of a random link until that
    link's capsule is d0 from it (translating convex shapes along u keeps their nearest points).
    """
    for _ in range(5000):
        q = random_configuration(rng, controller_plant)
        if kind == "corner":  # random walls rarely have a corner nearest to a segment: build one
            return _near_corner(kinematics, rng, q)
        R = _random_rotation(rng)
        center = rng.uniform([-0.6, -0.6, 0.0], [0.6, 0.6, 1.2])
        if kind == "plane":
            wall = PlaneWall(center, R[:, 2], "W")
        elif kind == "sphere":
            wall = SphereWall(center, rng.uniform(0.03, 0.2), "W")
        else:
            wall = RectangleWall(center, R, rng.uniform(0.03, 0.2, size=2), "W")
        d, p, u = _distances(kinematics, wall, q)[:3]
        k = int(rng.integers(7))
        if d[k] <= 0:
            continue
        d0 = rng.uniform(0.005, 0.045)
        wall = _moved(wall, (d[k] - d0) * u[k])
        d, p, u = _distances(kinematics, wall, q)[:3]
        if abs(d[k] - d0) > 1e-9:
            continue
        if kind in ("face", "edge", "corner") and _feature(wall, p[k]) != kind:
            continue
        return q, wall, d > 2 * D_MIN
    raise AssertionError(f"no configuration near a {kind} found")


def _near_corner(kinematics, rng, q):
    """A rectangle whose corner is d0 beyond the end of a link capsule's axis, the plate spreading away from it."""
    caps = link_capsules()
    k = int(rng.integers(7))
    kin = kinematics.compute(q, np.zeros(7))
    a, b = caps.in_world(kin.p_WL, kin.R_WL)
    w = (b[k] - a[k]) / np.linalg.norm(b[k] - a[k])
    m = np.cross(w, rng.normal(size=3))
    m /= np.linalg.norm(m)
    d0 = rng.uniform(0.005, 0.045)
    corner = b[k] + (caps.radius[k] + d0) * w
    e1, e2 = (w + m) / np.sqrt(2.0), (w - m) / np.sqrt(2.0)
    h = rng.uniform(0.03, 0.2, size=2)
    wall = RectangleWall(corner + h[0] * e1 + h[1] * e2, np.column_stack([e1, e2, np.cross(e1, e2)]), h, "W")
    d, p, _ = _distances(kinematics, wall, q)[:3]
    assert d[k] == pytest.approx(d0, abs=1e-9) and _feature(wall, p[k]) == "corner"
    return q, wall, d > 2 * D_MIN


@pytest.mark.parametrize("kind", ["face", "edge", "corner", "plane", "sphere"])
def test_torque_is_minus_the_gradient_of_the_body_potential(kind, kinematics, controller_plant, rng):
    h = 1e-6
    checked = 0
    while checked < 6:
        q, wall, mask = _near_wall(kinematics, controller_plant, rng, kind)
        field = _field(wall, mask)
        tau = field.evaluate(kinematics.compute(q, np.zeros(7))).torque
        if np.abs(tau).max() < 1e-3:  # e.g. a push along link 1's own axis: no torque to compare
            continue
        checked += 1
        grad = np.zeros(7)
        for j in range(7):
            e = np.zeros(7)
            e[j] = h
            vp = potential(_distances(kinematics, wall, q + e)[0][mask]).sum()
            vm = potential(_distances(kinematics, wall, q - e)[0][mask]).sum()
            grad[j] = (vp - vm) / (2 * h)
        np.testing.assert_allclose(tau, -grad, atol=1e-5 * max(1.0, np.abs(tau).max()))


def _flat_sweep(kinematics, shape, spread_force):
    """Link 4's capsule at Q, a wall 20 mm from it whose normal turns through perpendicular to the capsule's axis.

    Returns the tilt angles (rad), the torques (N, 7), the force application points (N, 3) and the
    capsule's sample spacing h (m).
    """
    q = np.array([0.0, 0.5, 0.0, -1.2, 0.0, 0.8, 0.0])
    kin = kinematics.compute(q, np.zeros(7))
    caps = link_capsules()
    a, b = caps.in_world(kin.p_WL, kin.R_WL)
    k = 3
    w = (b[k] - a[k]) / np.linalg.norm(b[k] - a[k])
    side = np.cross(w, [0.0, 1.0, 0.0])
    side /= np.linalg.norm(side)  # perpendicular to the axis: the normal at zero tilt (pointing to the capsule)
    mid = 0.5 * (a[k] + b[k])
    mask = np.zeros((7, 1), bool)
    mask[k] = True
    angles = np.linspace(-0.3, 0.3, 601)
    taus, apps = [], []
    for theta in angles:
        n = np.cos(theta) * side + np.sin(theta) * w  # the axis tilts by theta against the wall
        centre = mid - (caps.radius[k] + 0.05) * n
        if shape == "plane":
            wall = PlaneWall(centre, n, "W")
        else:
            e1 = np.cross(n, [0.0, 1.0, 0.0])
            e1 /= np.linalg.norm(e1)
            wall = RectangleWall(centre, np.column_stack([e1, np.cross(n, e1), n]), [0.4, 0.4], "W")
        d = wall.capsule_distance(a, b, caps.radius)[0][k]
        wall = _moved(wall, (d - 0.02) * n)  # 20 mm from the capsule at every tilt
        v = _field(wall, mask, spread_force).evaluate(kin)
        taus.append(v.torque)
        apps.append(v.witness[k, 0])
    return angles, np.array(taus), np.array(apps), np.linalg.norm(b[k] - a[k]) / 32


@pytest.mark.parametrize("shape", ["plane", "face"])
def test_spread_force_turns_continuously_through_parallel(kinematics, shape):
    angles, tau_w, app_w, h = _flat_sweep(kinematics, shape, spread_force=False)
    _, tau_s, app_s, _ = _flat_sweep(kinematics, shape, spread_force=True)
    jump_w = np.abs(np.diff(tau_w, axis=0)).max()
    step_s = np.abs(np.diff(tau_s, axis=0)).max()
    # At the witness point the force jumps from one end of the capsule to the other ...
    assert np.linalg.norm(np.diff(app_w, axis=0), axis=1).max() > 0.1
    assert jump_w > 1.0
    # ... spread, it moves in steps of millimetres, its torque in steps 20 times smaller.
    assert np.linalg.norm(np.diff(app_s, axis=0), axis=1).max() < 0.01
    assert step_s < jump_w / 20
    # Away from parallel (the ends of the sweep) both act near the same end: the spread's weights
    # reach h / sin(tilt) along the axis from the witness point.
    reach = h / np.sin(abs(angles[0]))
    assert np.linalg.norm(app_s[0] - app_w[0]) < reach and np.linalg.norm(app_s[-1] - app_w[-1]) < reach


@pytest.mark.parametrize("kind", ["face", "edge", "plane"])
def test_spread_force_stays_near_the_witness_point_where_the_axis_is_steep(kind, kinematics, controller_plant, rng):
    caps = link_capsules()
    checked = 0
    while checked < 10:
        q, wall, mask = _near_wall(kinematics, controller_plant, rng, kind)
        kin = kinematics.compute(q, np.zeros(7))
        a, b = caps.in_world(kin.p_WL, kin.R_WL)
        exact = _field(wall, mask, spread_force=False).evaluate(kin)
        spread = _field(wall, mask, spread_force=True).evaluate(kin)
        np.testing.assert_allclose(spread.distance, exact.distance, atol=0)
        np.testing.assert_allclose(spread.forces, exact.forces, atol=1e-12)
        n = wall.R_WC[:, 2]
        for k in np.flatnonzero(mask & (exact.distance[:, 0] < X)):
            axis = b[k] - a[k]
            length = np.linalg.norm(axis)
            if abs(axis @ n) / length < 0.5:  # steep: 30 degrees or more against the wall's plane
                continue
            checked += 1
            assert np.linalg.norm(spread.witness[k, 0] - exact.witness[k, 0]) <= 2 * length / 32 + 1e-12
            f = np.linalg.norm(exact.forces[k])
            shift = np.linalg.norm(spread.witness[k, 0] - exact.witness[k, 0])
            # one pair acts here: the torques differ by the force's moment about the shift, at most f * shift
            if mask.sum() == 1:
                assert np.abs(spread.torque - exact.torque).max() <= f * shift + 1e-9


def test_origins_mode_ignores_the_body(kinematics):
    # A plane 3 cm below link 4's capsule, 12 cm below its origin: the body feels it, the origins do not.
    q = np.array([0.0, 0.5, 0.0, -1.2, 0.0, 0.8, 0.0])
    kin = kinematics.compute(q, np.zeros(7))
    caps = link_capsules()
    a, b = caps.in_world(kin.p_WL, kin.R_WL)
    low = min(a[3, 2], b[3, 2]) - caps.radius[3] - 0.03
    wall = PlaneWall([0, 0, low], [0, 0, 1], "P")
    points = [ConstrainedPoint(n, i) for i, n in enumerate(LINK_NAMES)]
    mask = np.zeros((7, 1), bool)
    mask[3] = True
    origins = WallFields(WallSet([wall]), points, mask, L, X, 2.0, D_MIN, 0.0, 7)
    body = WallFields(WallSet([wall]), points, mask, L, X, 2.0, D_MIN, 0.0, 7, capsules=caps, body=[True])
    vo, vb = origins.evaluate(kin), body.evaluate(kin)
    assert np.all(vo.torque == 0.0)
    assert vb.distance[3, 0] == pytest.approx(0.03, abs=1e-9)
    assert np.abs(vb.torque).max() > 0.1
    # The force acts near the witness point, the lowest point of link 4's capsule, pushing up:
    # the spread's weights reach h / sin(tilt) along the axis (h: 1/32 of the axis).
    lowest = a[3] if a[3, 2] < b[3, 2] else b[3]
    axis = b[3] - a[3]
    reach = np.linalg.norm(axis) / 32 / (abs(axis[2]) / np.linalg.norm(axis))
    assert vb.witness[3, 0, 2] >= low + 0.03 - 1e-9
    assert np.linalg.norm(vb.witness[3, 0] - (lowest - [0, 0, caps.radius[3]])) <= reach
    assert vb.forces[3, 2] > 0


# -------------------------------------------------------------- closed loop: a hand on the upper arm

#: Q1 of the tests; the upper arm runs from link 3's origin (0.088, 0, 0.502) to link 4's (0.192, 0, 0.691).
_EDGE_SCENARIO = """
name: forearm_edge
duration: {duration}
robot: !Sim {{time_step: 0.001}}
q0: [0.0, 0.5, 0.0, -1.2, 0.0, 0.8, 0.0]
wall_field: {{contact: {contact}}}
walls:
  # A bar 8 cm wide across the middle of the upper arm, 16 cm to its side (normal -y):
  # the link origins pass beyond its edges, the arm's body does not fit past it.
  - name: bar
    shape: !Rectangle
      corners: {corners}
      allowed_point: [0.14, 0.0, 0.5965]
    links: [iiwa_link_3, iiwa_link_4]
hands:
  # A person pushes the middle of the upper arm sideways (the elbow swivels freely
  # while the spring holds the end effector), with up to 80 N.
  - !CartesianHand {{name: hand_arm, link: iiwa_link_3, point: [0.0, 0.0, 0.10775],
     path: [[0.14, 0.45, 0.5965]], speed: 0.15, max_force: 80.0, contact: 0.3}}
figures: []
claims: []
"""


def _bar_corners():
    m = np.array([0.14, 0.162, 0.5965])
    a = np.array([0.479, 0.0, 0.878])  # along the upper arm
    b = np.array([0.878, 0.0, -0.479])
    c = [m - 0.04 * a - 0.3 * b, m + 0.04 * a - 0.3 * b, m + 0.04 * a + 0.3 * b, m - 0.04 * a + 0.3 * b]
    return "[" + ", ".join("[" + ", ".join(f"{x:.6f}" for x in p) + "]" for p in c) + "]"


def _edge_run(contact):
    from drake_energy_ctrl.studies.run import run_scenario
    from drake_energy_ctrl.config import loads_scenario

    text = _EDGE_SCENARIO.format(duration=4.0, contact=contact, corners=_bar_corners())
    log, _, _ = run_scenario(loads_scenario(text), None, progress=False, plots=False)
    return log


def _body_distance_history(kinematics, log, wall):
    q = np.asarray(log["q"])
    caps = link_capsules()
    out = np.empty((len(q), 2))
    side = np.ones(len(caps))
    for i, qi in enumerate(q):
        kin = kinematics.compute(qi, np.zeros(7))
        a, b = caps.in_world(kin.p_WL, kin.R_WL)
        d, _, _, side = wall.capsule_distance(a, b, caps.radius, side)
        out[i] = d[2:4]
    return out


@pytest.fixture(scope="module")
def edge_runs():
    return {c: _edge_run(c) for c in ("origins", "body")}


def test_origins_let_the_arm_through_the_edge_and_body_contact_does_not(edge_runs, kinematics):
    from drake_energy_ctrl.config import loads_scenario

    scenario = loads_scenario(_EDGE_SCENARIO.format(duration=4.0, contact="body", corners=_bar_corners()))
    wall = scenario.walls[0].shape.build("bar")
    origins = _body_distance_history(kinematics, edge_runs["origins"], wall)
    body = _body_distance_history(kinematics, edge_runs["body"], wall)
    print(f"upper arm and elbow capsules to the bar: origins {1e3 * origins.min():.1f} mm, body {1e3 * body.min():.1f} mm")
    # With origins the elbow's origin swings past the bar's plane (y = 0.162 m), beyond its edge,
    # and the upper arm's body goes through the bar.
    y_o = np.asarray(edge_runs["origins"]["link_positions"])[:, 3, 1]
    assert y_o.max() > 0.162
    assert origins.min() < -0.05
    assert body.min() > 0.0, "with body contact every capsule stays in front of the bar"
    # The controller saw what the geometry says: the logged distances are the capsules'.
    np.testing.assert_allclose(np.asarray(edge_runs["body"]["wall_distance"])[:, 2:4, 0], body, atol=1e-9)


def test_the_contact_mode_is_read_per_wall():
    from drake_energy_ctrl.wiring.run_model import RunModel
    from drake_energy_ctrl.config import loads_scenario

    text = _EDGE_SCENARIO.format(duration=1.0, contact="origins", corners=_bar_corners())
    text = text.replace("    links: [iiwa_link_3, iiwa_link_4]\n", "    links: [iiwa_link_3, iiwa_link_4]\n    contact: body\n")
    text += "  - {kind: dummy}\n" if False else ""
    model = RunModel.from_scenario(loads_scenario(text))
    assert [w.contact for w in model.walls] == ["body"]
    assert model.controller.body_contact.tolist() == [True]
    assert model.point_names == tuple(LINK_NAMES)
    default = RunModel.from_scenario(loads_scenario("name: x\nwalls: [{name: P, shape: !Plane {point: [0, 0, -0.3], normal: [0, 0, 1]}}]\n"))
    assert default.walls[0].contact == "body"


def test_a_start_pose_with_a_body_in_a_wall_is_refused():
    from drake_energy_ctrl.config import loads_scenario
    from drake_energy_ctrl.common.validation import ConfigError

    # A plane 5 cm below link 2's origin: the origin is in front, the shoulder's body is through it.
    text = "name: x\nq0: [0, 0, 0, 0, 0, 0, 0]\nwalls: [{name: P, shape: !Plane {point: [0, 0, 0.29], normal: [0, 0, 1]}, links: [iiwa_link_2]}]\n"
    with pytest.raises(ConfigError, match="body of iiwa_link_2 starts .* into wall 'P'"):
        loads_scenario(text)
    loads_scenario(text.replace("name: x\n", "name: x\nwall_field: {contact: origins}\n"))


@pytest.mark.parametrize("where, message", [
    ("wall_field: {contact: bodies}\n", r"wall_field\.contact: must be one of body, origins, got 'bodies'"),
    ("walls: [{name: P, contact: point, shape: !Plane {point: [0, 0, -0.3], normal: [0, 0, 1]}}]\n",
     r"walls\[0\]\.contact: must be one of body, origins, got 'point'"),
])
def test_a_bad_contact_mode_is_one_line_naming_the_field(where, message):
    from drake_energy_ctrl.config import ScenarioError, loads_scenario

    with pytest.raises(ScenarioError, match=message):
        loads_scenario("name: x\n" + where)
