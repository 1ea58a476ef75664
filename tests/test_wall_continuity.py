"""The wall field is continuous in the configuration: around edges and corners, and behind a finite wall.

A point that goes around a rectangle's edge to its back is on the back face
from then on (the side state of ``constraints/rectangle.py``), so sliding into
the rectangle's extent from behind keeps ``d`` positive and the force pushing
away from the wall.  Each check is also run with the side taken from the plane
alone (``side=None`` everywhere, the rule that threw the arm), to show that it
can fail.
"""

from pathlib import Path

import numpy as np
import pytest
from pydrake.common.value import AbstractValue
from pydrake.systems.analysis import Simulator

from drake_energy_ctrl.constraints import RectangleWall, WallSet
from drake_energy_ctrl.robot.model import LINK_NAMES
from drake_energy_ctrl.control.terms.wall_fields import ConstrainedPoint, WallFields

from field_formulas import WallFieldParameters

from conftest import Q1, run_paper_scenario

EDGE_WRAP = Path(__file__).resolve().parents[1] / "diagrams" / "edge_wrap.yaml"
FIELD = WallFieldParameters()  # Table I: l = 10 N/m, x = 5 cm, gamma = 2, d_min = 1 mm


def _tilted_rectangle():
    """A 0.6 m x 0.4 m rectangle, tilted and off the origin, so no axis is special."""
    a1 = np.array([1.0, 0.2, 0.1])
    a1 /= np.linalg.norm(a1)
    a2 = np.cross([0.3, -0.1, 1.0], a1)
    a2 /= np.linalg.norm(a2)
    c, h1, h2 = np.array([0.4, -0.2, 0.7]), 0.3, 0.2
    corners = [c - h1 * a1 - h2 * a2, c + h1 * a1 - h2 * a2, c + h1 * a1 + h2 * a2, c - h1 * a1 + h2 * a2]
    return RectangleWall.from_corners(corners, "T"), c, h1 * a1, h2 * a2


def _loops_around_every_edge_and_corner(step=5e-5, radius=0.02):
    """Paths that start in front over the rectangle, go around an edge (or a corner) at ``radius``,
    slide into the extent from behind, and return the same way."""
    wall, c, e1, e2 = _tilted_rectangle()
    n = wall.normal
    signs = [(1, 0), (0, 1), (-1, 0), (0, -1), (1, 1), (-1, 1), (-1, -1), (1, -1)]  # 4 edge middles, 4 corners
    paths = []
    for s1, s2 in signs:
        edge_point = c + s1 * e1 + s2 * e2
        out = s1 * e1 + s2 * e2
        out /= np.linalg.norm(out)
        inward = np.arange(0.0, 0.05, step)[:, None]
        front = edge_point + radius * n - (0.05 - inward) * out  # over the rectangle, towards the edge
        phi = np.arange(np.pi / 2, -np.pi / 2, -step / radius)[:, None]  # in front, beyond, behind
        arc = edge_point + radius * (np.cos(phi) * out + np.sin(phi) * n)
        back = edge_point - radius * n - inward * out  # behind, into the extent
        there = np.concatenate([front, arc, back])
        paths.append(np.concatenate([there, there[::-1]]))
    return WallSet([wall]), paths


def _track(walls, path, stateful=True):
    """Distances and forces along a path, the side updated after each step (or never)."""
    side = np.ones((1, len(walls)))
    d_all, f_all = [], []
    for p in path:
        d, u = walls.distances_and_directions(p[None], side if stateful else None)
        d_all.append(d[0, 0])
        f_all.append(FIELD.force(d, u)[0, 0])
        if stateful:
            side = walls.sides_after(p[None], side)
    return np.array(d_all), np.array(f_all)


def _jumps(path, d, f):
    dp = np.linalg.norm(np.diff(path, axis=0), axis=1)
    return np.max(np.abs(np.diff(d)) - dp), np.max(np.linalg.norm(np.diff(f, axis=0), axis=1))


def test_sweeping_around_every_edge_and_corner_sees_no_jump():
    walls, paths = _loops_around_every_edge_and_corner()
    wall = walls.walls[0]
    for k, path in enumerate(paths):
        z = (path - wall.p_WC) @ wall.normal
        assert z.min() < -0.015 and z.max() > 0.015, "the path goes round to the back and to the front"
        d, f = _track(walls, path)
        lipschitz_excess, force_jump = _jumps(path, d, f)
        assert d.min() > 0.0, f"path {k}: went around the edge, never through, yet d = {d.min()}"
        assert lipschitz_excess <= 1e-12, f"path {k}: d is not 1-Lipschitz along the path"
        # 50 um steps at 1-2 cm from the plate: a continuous field moves by well under a newton.
        assert force_jump < 1.0, f"path {k}: force jumps by {force_jump:.1f} N in one step"
        behind = (z < -1e-3) & (d < FIELD.x)
        assert behind.any()
        assert np.all(f[behind] @ wall.normal < 0.0), f"path {k}: behind the wall, the force points away from it"


def test_the_plane_rule_fails_the_same_check():
    """With the side from the plane alone the same sweep flips d and throws thousands of newtons."""
    walls, paths = _loops_around_every_edge_and_corner()
    d, f = _track(walls, paths[0], stateful=False)
    _, force_jump = _jumps(paths[0], d, f)
    assert d.min() < -0.015 and force_jump > 1000.0


def test_penetration_within_the_extent_keeps_the_side_and_pushes_back():
    wall, c, e1, e2 = _tilted_rectangle()
    walls = WallSet([wall])
    n = wall.normal
    side = np.ones((1, 1))
    for z in np.linspace(0.01, -0.01, 41):  # straight through the plate, over its middle
        p = (c + 0.1 * e1 / np.linalg.norm(e1) + z * n)[None]
        d, u = walls.distances_and_directions(p, side)
        side = walls.sides_after(p, side)
        assert side[0, 0] == 1.0
        np.testing.assert_allclose(d[0, 0], z, atol=1e-15)
        np.testing.assert_allclose(u[0, 0], n, atol=1e-15)  # always back towards the front face


def test_distance_history_tracks_the_side_as_the_steps_do():
    walls, paths = _loops_around_every_edge_and_corner(step=2e-4)
    for path in paths:
        d_steps, _ = _track(walls, path)
        d_hist = walls.signed_distance_history(path[:, None, :])[:, 0, 0]
        np.testing.assert_allclose(d_hist, d_steps, rtol=0, atol=1e-15)


def _wrapping_configurations(kinematics, rng):
    """A straight joint-space path and a rectangle placed so that link 7's origin goes
    around the rectangle's edge and into its extent from behind (as the held-out cases did)."""
    dq = rng.normal(size=7)
    dq *= 0.6 / np.linalg.norm(dq)
    qs = Q1 + np.linspace(0.0, 1.0, 1001)[:, None] * dq
    p = np.array([kinematics.compute(q, np.zeros(7)).p_WL[6] for q in qs])
    mid = p[500]
    tangent = p[510] - p[490]
    tangent /= np.linalg.norm(tangent)
    w = np.cross(tangent, rng.normal(size=3))
    w /= np.linalg.norm(w)
    # The plane through p[500], crossed at 30 degrees: the point moves along it as it goes behind.
    n = -(0.5 * tangent + np.sqrt(0.75) * w)  # allowed side: where the point comes from
    t = p[-1] - mid
    t -= (t @ n) * n
    a1 = t / np.linalg.norm(t)
    a2 = np.cross(n, a1)
    edge = mid + 0.03 * a1  # the edge, 3 cm beside the point where it crosses the plane
    corners = [edge - 0.5 * a2, edge + 0.5 * a2, edge + 0.8 * a1 + 0.5 * a2, edge + 0.8 * a1 - 0.5 * a2]
    wall = RectangleWall.from_corners(corners, "R", allowed_point=mid + 0.1 * n)
    local = (p - wall.p_WC) @ wall.R_WC
    return qs, wall, local


@pytest.mark.parametrize("seed", range(4))
def test_wall_field_system_follows_a_link_around_an_edge(kinematics, seed):
    """The LeafSystem in a Simulator: its side state keeps d and tau_walls continuous."""
    rng = np.random.default_rng(seed)
    qs, wall, local = _wrapping_configurations(kinematics, rng)
    over = np.all(np.abs(local[:, :2]) <= wall.half_extents, axis=1)
    assert local[0, 2] > 0 and not over[500] and local[-1, 2] < 0 and over[-1], "the path wraps the edge"
    points = [ConstrainedPoint(name, i) for i, name in enumerate(LINK_NAMES)]
    acts = np.zeros((7, 1), bool)
    acts[6] = True
    fields = WallFields(WallSet([wall]), points, acts, activation_distance=0.5)  # wide zone: the field acts all along
    simulator = Simulator(fields)
    context = simulator.get_mutable_context()
    port = fields.GetInputPort("kinematics")
    d, tau, d_plane_rule, tau_plane_rule = [], [], [], []
    for k, q in enumerate(qs):
        kin = kinematics.compute(q, np.zeros(7))
        port.FixValue(context, AbstractValue.Make(kin))
        simulator.AdvanceTo(1e-3 * (k + 1))  # one step: the side follows the point
        d.append(fields.GetOutputPort("wall_distance").Eval(context)[6])
        tau.append(fields.GetOutputPort("torque").Eval(context))
        stateless = fields.evaluate(kin)
        d_plane_rule.append(stateless.distance[6, 0])
        tau_plane_rule.append(stateless.torque)
    d, tau = np.array(d), np.array(tau)
    step = np.linalg.norm(np.diff(np.array([kinematics.compute(q, np.zeros(7)).p_WL[6] for q in qs]), axis=0), axis=1)
    assert d.min() > 0.0
    assert np.max(np.abs(np.diff(d)) - step) <= 1e-9
    smooth = np.abs(np.diff(tau, axis=0)).max()
    flip = np.abs(np.diff(np.array(tau_plane_rule), axis=0)).max()
    assert min(d_plane_rule) < 0.0 and flip > 20 * smooth, (smooth, flip)  # the old rule jumps here


@pytest.fixture(scope="module")
def edge_wrap_run():
    return run_paper_scenario(EDGE_WRAP, "paper")


def test_edge_wrap_scenario_crosses_no_wall_and_keeps_the_energy_bound(edge_wrap_run):
    log, claims = edge_wrap_run
    for name in ("min_wall_distance", "energy_bound"):
        assert claims[name].passed, claims[name].detail
    # Independently of the controller's distances: no link origin passes through the rectangle
    # between two samples, and link 7 really went behind the wall and over its extent.
    wall = RectangleWall.from_corners(
        [[0.5, -0.6, 0.3], [0.5, -0.6, 1.1], [0.5, -0.05, 1.1], [0.5, -0.05, 0.3]], "F", allowed_point=[0, 0, 0.5]
    )
    local = (log["link_positions"] - wall.p_WC) @ wall.R_WC  # (T, links, 3): s, t, z
    h = wall.half_extents
    z0, z1 = local[:-1, :, 2], local[1:, :, 2]
    f = np.where(z0 != z1, z0 / np.where(z0 != z1, z0 - z1, 1.0), 0.0)
    hit = local[:-1] + f[..., None] * (local[1:] - local[:-1])
    through = (np.sign(z0) != np.sign(z1)) & (np.abs(hit[..., 0]) <= h[0]) & (np.abs(hit[..., 1]) <= h[1])
    assert not through.any()
    ee = list(log["link_names"]).index("iiwa_link_7")
    behind_over = (local[:, ee, 2] < -0.01) & (np.abs(local[:, ee, 0]) <= h[0]) & (np.abs(local[:, ee, 1]) <= h[1])
    assert behind_over.sum() > 1000  # samples (1 ms): held on the back face for over a second


def test_edge_wrap_scenario_has_no_torque_step(edge_wrap_run):
    log, _ = edge_wrap_run
    assert np.abs(np.diff(log["tau_commanded"], axis=0)).max() < 5.0  # N m per 1 ms step
