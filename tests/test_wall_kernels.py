"""The compiled wall kernels (``kernels/walls.py``) equal the numpy formulas they replace.

``capsules_rectangles`` against ``capsule_plate.segment_plate`` (the vectorised
statement of the capsule-plate rule) on random, parallel, crossing and
penetrating segments, planes included, with every stored side; ``pair_field``
against eqs. 19-20 (``constraints.wall_field``), the zone-damping ramp and
``KinematicsData.point_forces_to_joint_torques`` on the plant's kinematics;
``WallSet.point_distances_in_world`` (``points_rectangles``, ``points_spheres``)
against ``WallSet.planar_distances_and_directions``; ``capsules_spheres``
against ``SphereWall.capsule_distance``;
``capsule_ends`` against the link poses.
"""

import numpy as np
import pytest

from drake_energy_ctrl.constraints.capsule_plate import segment_plate
from drake_energy_ctrl.constraints.potential import wall_field, zone_ramp
from drake_energy_ctrl.constraints import PlaneWall, RectangleWall, SphereWall, WallSet
from drake_energy_ctrl.kernels.walls import capsule_ends, capsules_rectangles, capsules_spheres, pair_field
from drake_energy_ctrl.robot.kinematics import RobotKinematics, joint_selection
from drake_energy_ctrl.robot.model import LINK_NAMES, make_controller_plant


def _random_frames(rng, W):
    axes = np.empty((W, 3, 3))
    for w in range(W):
        Q, R = np.linalg.qr(rng.normal(size=(3, 3)))
        Q *= np.sign(np.diag(R))
        if np.linalg.det(Q) < 0:
            Q[:, 0] *= -1
        axes[w] = Q.T  # rows a1, a2, n
    p_WC = rng.uniform(-0.5, 0.5, size=(W, 3))
    half = rng.uniform(0.05, 0.4, size=(W, 2))
    half[0] = np.inf  # one plane
    return axes, p_WC, half


def _segments(rng, K, axes0, p0):
    """Random segments, some parallel to the first wall's edges or lying in its plane, some through it."""
    a = p0 + rng.normal(scale=0.3, size=(K, 3))
    b = a + rng.normal(scale=0.2, size=(K, 3))
    b[:10] = a[:10] + 0.3 * axes0[0]  # parallel to the a1 edge lines
    b[10:20] = a[10:20] + 0.2 * axes0[1]  # parallel to the a2 edge lines
    a[20:30] -= np.outer((a[20:30] - p0) @ axes0[2], axes0[2])  # one end in the plane
    b[30:40] = a[30:40] - 0.5 * axes0[2]  # along the normal, through the plate
    b[40:45] = a[40:45]  # degenerate: a point
    return a, b


@pytest.mark.parametrize("use_side", [False, True])
def test_capsules_rectangles_equals_segment_plate(rng, use_side):
    W, K = 4, 300
    axes, p_WC, half = _random_frames(rng, W)
    a, b = _segments(rng, K, axes[1], p_WC[1])
    r = rng.uniform(0.0, 0.08, size=K)
    side = rng.choice([-1.0, 0.0, 1.0], size=(W, K))
    offset = np.einsum("wjk,wk->wj", axes, p_WC)
    d, p, u, s, p_app = np.empty((W, K)), np.empty((W, K, 3)), np.empty((W, K, 3)), np.empty((W, K)), np.empty((W, K, 3))
    capsules_rectangles(a, b, r, axes, offset, half, side, use_side, d, p, u, s, p_app, np.full(W, -np.inf))
    np.testing.assert_array_equal(p_app, p)  # nothing within reach: the force at the witness point
    A3 = np.ascontiguousarray(axes.transpose(1, 0, 2))  # (3, W, 3)
    la = A3 @ a.T - offset.T[:, :, None]
    lb = A3 @ b.T - offset.T[:, :, None]
    delta, lam, u_C, s_ref = segment_plate(la, lb, half.T[:, :, None], side if use_side else None)
    u_ref = np.matmul(u_C.transpose(1, 2, 0), axes)
    p_ref = a + lam[:, :, None] * (b - a) - r[:, None] * u_ref
    np.testing.assert_allclose(d, delta - r, atol=1e-12)
    np.testing.assert_allclose(u, u_ref, atol=1e-9)
    np.testing.assert_allclose(p, p_ref, atol=1e-9)
    np.testing.assert_array_equal(s, s_ref)
    # The cases the sample was built for all occur: penetration (with a side), clear, over the plate.
    assert (d < 0).any() and (d > 0).any() and (s == 0).any() and (s != 0).any()


def test_capsule_ends_are_the_link_poses_applied(rng):
    plant = make_controller_plant()
    kin = RobotKinematics(plant, LINK_NAMES, "iiwa_link_7").compute(rng.uniform(-1, 1, 7), np.zeros(7))
    link = rng.integers(0, 7, size=12).astype(np.int64)
    a_L, b_L = rng.normal(size=(12, 3)), rng.normal(size=(12, 3))
    a, b = np.empty((12, 3)), np.empty((12, 3))
    capsule_ends(kin.p_WL, kin.R_WL, link, a_L, b_L, a, b)
    np.testing.assert_allclose(a, kin.point_positions(link, a_L), atol=1e-14)
    np.testing.assert_allclose(b, kin.point_positions(link, b_L), atol=1e-14)


EFFORT = np.array([176.0, 176.0, 110.0, 110.0, 110.0, 40.0, 40.0])


def _brake_reference(plant, kin, d, u, p, mask, rep, d_min, rho, v_u):
    """The wall brake's force per pair (W, R) from the plant's own point Jacobians (terms/wall_fields.py)."""
    from pydrake.multibody.tree import JacobianWrtVariable

    W, R = d.shape
    ctx = plant.CreateDefaultContext()
    plant.SetPositions(ctx, kin.q)
    Minv = np.linalg.inv(kin.M)
    out = np.zeros((W, R))
    for k in range(W * R):
        w, r = divmod(k, R)
        if not mask[w, r] or not v_u[w, r] < 0:
            continue
        body = plant.GetBodyByName(LINK_NAMES[rep[k]])
        X_WB = plant.EvalBodyPoseInWorld(ctx, body)
        Jv = plant.CalcJacobianTranslationalVelocity(
            ctx, JacobianWrtVariable.kV, body.body_frame(), X_WB.inverse() @ p[w, r], plant.world_frame(),
            plant.world_frame()
        )
        g = Jv.T @ u[w, r]
        moving = np.abs(g) > 0
        F_drive = float(np.min(EFFORT[moving] / np.abs(g[moving])))
        m_u = 1.0 / float(g @ Minv @ g)
        s = max(d[w, r] - d_min, d_min)
        ratio = 0.5 * m_u * v_u[w, r] ** 2 / (rho * F_drive * s)
        z = np.clip((ratio - 0.5) / 0.5, 0.0, 1.0)
        out[w, r] = min(F_drive, rho * F_drive * ratio * z * z * (3 - 2 * z))
    return out


@pytest.mark.parametrize("c_zone, brake", [(0.0, 0.0), (300.0, 0.0), (0.0, 0.5), (300.0, 0.3)])
def test_pair_field_equals_the_field_formulas(rng, c_zone, brake):
    plant = make_controller_plant()
    speed = 4.0 if brake else 1.0  # fast enough for the brake to act on many pairs
    kin = RobotKinematics(plant, LINK_NAMES, "iiwa_link_7").compute(rng.uniform(-1, 1, 7), speed * rng.normal(size=7))
    W, R = 3, 9
    x = np.array([0.05, 0.08, 0.06])
    l = np.array([10.0, 25.0, 4.0])
    gamma, d_min = 2.0, 1e-3
    d = rng.uniform(-0.01, 0.1, size=(W, R))
    u = rng.normal(size=(W, R, 3))
    u /= np.linalg.norm(u, axis=2, keepdims=True)
    link = rng.integers(0, 7, size=R).astype(np.int64)
    p = kin.point_positions(np.tile(link, W), rng.normal(scale=0.05, size=(W * R, 3))).reshape(W, R, 3)
    mask = rng.uniform(size=(W, R)) < 0.8
    sig, forces, torque = np.empty((W, R)), np.empty((R, 3)), np.empty(7)
    Minv = np.linalg.inv(kin.M)
    pair_field(
        d, u, p, mask, link, x, l, gamma, d_min, c_zone, kin._axes(), kin.v, sig, forces, torque, brake, 0.5,
        EFFORT, Minv
    )
    sig_ref, mag = wall_field(d, x[:, None], 1.0 / x[:, None], l[:, None], gamma, d_min, mask)
    rep = np.tile(link, W)
    v = kin.point_velocities(rep, p.reshape(-1, 3), joint_selection(rep, 7))
    vu = np.vecdot(u.reshape(-1, 3), v).reshape(W, R)
    if c_zone:
        mag = mag + np.where(mask & (d < x[:, None]) & (vu < 0), -c_zone * zone_ramp(d, x[:, None]) * vu, 0.0)
    if brake:
        f_b = _brake_reference(plant, kin, d, u, p, mask, rep, d_min, brake, vu)
        assert np.count_nonzero(f_b) >= 3  # the random velocities brake several pairs
        mag = mag + f_b
    f = u * mag[:, :, None]
    np.testing.assert_allclose(sig, sig_ref, rtol=1e-13)
    np.testing.assert_allclose(forces, f.sum(axis=0), atol=1e-9)
    tau_ref = kin.point_forces_to_joint_torques(rep, p.reshape(-1, 3), f.reshape(-1, 3))
    np.testing.assert_allclose(torque, tau_ref, atol=1e-9)
    # Jacobian transpose of the plant itself, as the last word on the mapping.
    from pydrake.multibody.tree import JacobianWrtVariable

    ctx = plant.CreateDefaultContext()
    plant.SetPositions(ctx, kin.q)
    tau_J = np.zeros(7)
    for k in range(W * R):
        body = plant.GetBodyByName(LINK_NAMES[rep[k]])
        X_WB = plant.EvalBodyPoseInWorld(ctx, body)
        Jv = plant.CalcJacobianTranslationalVelocity(ctx, JacobianWrtVariable.kV, body.body_frame(),
                                                     X_WB.inverse() @ p.reshape(-1, 3)[k], plant.world_frame(),
                                                     plant.world_frame())
        tau_J += Jv.T @ f.reshape(-1, 3)[k]
    np.testing.assert_allclose(torque, tau_J, atol=1e-9)
    assert np.abs(torque).max() > 1.0  # the sample exerts real forces


@pytest.mark.parametrize("use_side", [False, True])
def test_compiled_point_distances_equal_the_numpy_point_rule(rng, use_side):
    """Rectangles, a plane and a sphere: ``WallSet.point_distances_in_world`` against ``planar_distances_and_directions``."""
    walls = WallSet([
        RectangleWall.from_corners([[0.5, -0.3, 0.2], [0.5, -0.3, 0.8], [0.5, 0.3, 0.8], [0.5, 0.3, 0.2]], "C1",
                                   allowed_point=[0.0, 0.0, 0.5]),
        PlaneWall([0.0, 0.0, 0.1], [0.0, 0.3, 1.0], "floor"),
        SphereWall([0.3, 0.2, 0.5], 0.08, "ball"),
        RectangleWall.from_corners([[0.2, -0.2, 0.6], [0.6, -0.2, 0.6], [0.6, 0.2, 0.6], [0.2, 0.2, 0.6]], "C2",
                                   allowed_point=[0.4, 0.0, 0.0]),
    ])
    p = rng.uniform([0.0, -0.6, -0.1], [1.0, 0.6, 1.0], size=(500, 3))
    p[:20, 0] = 0.5  # in C1's plane
    p[20] = (0.3, 0.2, 0.5)  # the sphere's centre
    side = rng.choice([-1.0, 1.0], size=(4, len(p)))
    for ws in (walls, WallSet([walls.walls[0], walls.walls[1], walls.walls[3]])):  # with and without the sphere
        s_in = side[: len(ws)]
        d, u, s = ws.point_distances_in_world(p, s_in if use_side else None)
        d_ref, u_C, s_ref = ws.planar_distances_and_directions(p, s_in if use_side else None)
        u_ref = np.matmul(u_C.transpose(1, 2, 0), ws.R_WC.transpose(0, 2, 1))
        np.testing.assert_allclose(d, d_ref, atol=1e-14)
        np.testing.assert_allclose(u, u_ref, atol=1e-14)
        np.testing.assert_array_equal(s, np.broadcast_to(s_ref, s.shape))
        assert (d < 0).any() and (d > 0).any() and (s < 0).any()


def test_capsules_against_spheres_equal_the_sphere_rule(rng):
    ball = SphereWall([0.3, 0.2, 0.5], 0.08, "ball")
    a = rng.uniform([0.0, -0.2, 0.2], [0.6, 0.6, 0.8], size=(300, 3))
    b = a + rng.normal(scale=0.15, size=(300, 3))
    b[:5] = a[:5]  # points
    a[5], b[5] = (0.3, 0.2, 0.4), (0.3, 0.2, 0.6)  # through the centre
    r = rng.uniform(0.0, 0.08, size=300)
    d, p, u = np.empty((1, 300)), np.empty((1, 300, 3)), np.empty((1, 300, 3))
    capsules_spheres(a, b, r, ball.center[None].copy(), np.array([ball.radius]), d, p, u)
    d_ref, p_ref, u_ref = ball.capsule_distance(a, b, r)
    np.testing.assert_allclose(d[0], d_ref, atol=1e-14)
    np.testing.assert_allclose(p[0], p_ref, atol=1e-14)
    np.testing.assert_allclose(u[0], u_ref, atol=1e-14)
    assert (d < 0).any() and (d > 0).any()
    # Through WallSet, mixed with a rectangle, the same columns.
    ws = WallSet([RectangleWall.from_corners([[0.5, -0.3, 0.2], [0.5, -0.3, 0.8], [0.5, 0.3, 0.8], [0.5, 0.3, 0.2]],
                                             "C1", allowed_point=[0.0, 0.0, 0.5]), ball])
    d2, p2, u2, _ = ws.capsule_distances(a, b, r, None)
    np.testing.assert_allclose(d2[1], d_ref, atol=1e-14)
    np.testing.assert_allclose(p2[1], p_ref, atol=1e-14)
    # With a reach, the sphere's force acts at its witness point, the rectangle's is spread (within reach only).
    d3, p3, _, _, app = ws.capsule_distances(a, b, r, None, np.array([0.05, 0.05]))
    np.testing.assert_array_equal(app[1], p3[1])
    near = d3[0] < 0.05
    assert near.any() and (~near).any()
    np.testing.assert_array_equal(app[0][~near], p3[0][~near])


@pytest.mark.parametrize("gamma", [2.0, 1.5, 3.0])
def test_walls_potential_equals_the_closed_form(rng, gamma):
    from drake_energy_ctrl.constraints.potential import SERIES_TERMS, wall_potential
    from drake_energy_ctrl.kernels.walls import walls_potential

    P, W = 9, 3
    x = np.array([0.05, 0.08, 0.06])
    l = np.array([10.0, 25.0, 4.0])
    d_min = 1e-3
    d = rng.uniform(-0.01, 0.1, size=(P, W))
    d[0, 0] = 0.5 * d_min  # below the saturation distance
    d[1, 1] = 0.9 * x[1]  # the upper series
    mask = rng.uniform(size=(P, W)) < 0.8
    ref = sum(wall_potential(d[i, w], x[w], l[w], gamma, d_min) for i in range(P) for w in range(W)
              if mask[i, w])
    got = walls_potential(d, mask, x, l, gamma, d_min, SERIES_TERMS)
    assert got == pytest.approx(ref, rel=1e-12)
    assert ref > 0.0
    d[2, 2] = np.nan
    mask[2, 2] = True
    assert np.isnan(walls_potential(d, mask, x, l, gamma, d_min, SERIES_TERMS))
