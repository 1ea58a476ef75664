"""The control loop's fast paths equal the plain formulas and Drake's own queries.

The hot path avoids per-point Jacobians, world-frame wall directions and the
paper's matrix form of the spring; each shortcut is checked here against the
straightforward computation it replaces.
"""

from types import SimpleNamespace

import numpy as np
import pytest

from pydrake.multibody.tree import JacobianWrtVariable

from drake_energy_ctrl.constraints import JointLimitParameters, PlaneWall, RectangleWall, WallSet, wall_field
from drake_energy_ctrl.robot.kinematics import cross
from drake_energy_ctrl.robot.model import LINK_NAMES
from drake_energy_ctrl.control.terms.motion_spring import (
    co_stiffness,
    spring_potential,
    spring_wrench_and_potential,
    spring_wrench_E,
)
from drake_energy_ctrl.control.terms.wall_fields import ConstrainedPoint, WallFields

from conftest import random_configuration
from field_formulas import joint_limit_torque, sigma, wall_force, wall_force_magnitude, wall_zone_damping_force


def _points(rng, extra=6):
    index = np.concatenate([np.arange(7), rng.integers(0, 7, size=extra)])
    p_LP = np.vstack([np.zeros((7, 3)), rng.normal(scale=0.1, size=(extra, 3))])
    return index, p_LP


def _drake_Jv(plant, ctx, link, p_LP):
    frame = plant.GetBodyByName(LINK_NAMES[link]).body_frame()
    return plant.CalcJacobianTranslationalVelocity(
        ctx, JacobianWrtVariable.kV, frame, p_LP, plant.world_frame(), plant.world_frame()
    )


def test_cross_equals_numpy(rng):
    a, b = rng.normal(size=(50, 3)), rng.normal(size=(50, 3))
    np.testing.assert_allclose(cross(a, b), np.cross(a, b), rtol=0, atol=1e-15)
    assert cross(np.zeros((0, 3)), np.zeros((0, 3))).shape == (0, 3)


def test_point_torques_and_velocities_equal_drake_jacobians(controller_plant, kinematics, rng):
    ctx = controller_plant.CreateDefaultContext()
    for _ in range(10):
        q, v = random_configuration(rng, controller_plant), rng.normal(size=7)
        kin = kinematics.compute(q, v)
        controller_plant.SetPositions(ctx, q)
        index, p_LP = _points(rng)
        p_WP = kin.point_positions(index, p_LP)
        f = rng.normal(scale=50.0, size=p_WP.shape)
        J = [_drake_Jv(controller_plant, ctx, i, p) for i, p in zip(index, p_LP)]
        tau = sum(Jk.T @ fk for Jk, fk in zip(J, f))
        np.testing.assert_allclose(kin.point_forces_to_joint_torques(index, p_WP, f), tau, rtol=0, atol=1e-11)
        np.testing.assert_allclose(kin.point_velocities(index, p_WP), np.array([Jk @ v for Jk in J]),
                                   rtol=0, atol=1e-12)
        np.testing.assert_allclose(kin.translational_jacobians(index, p_WP), np.array(J), rtol=0, atol=1e-12)


def test_joint_axes_are_the_spatial_jacobian_about_the_world_origin(controller_plant, kinematics, rng):
    ctx = controller_plant.CreateDefaultContext()
    q = random_configuration(rng, controller_plant)
    kin = kinematics.compute(q, np.zeros(7))
    z, o = kin.R_WL[:, :, 2], kin.p_WL
    np.testing.assert_allclose(kin.joint_axes[:3].T, z, atol=1e-12)
    np.testing.assert_allclose(kin.joint_axes[3:].T, np.cross(o, z), atol=1e-12)


def _wall_field_by_the_formulas(plant, ctx, walls, index, p_LP, acts_on, l, x, zone_damping, q, v):
    """Eqs. 19-22 written out: world-frame directions, the formulas of ``field_formulas`` and Drake's Jacobians."""
    plant.SetPositionsAndVelocities(ctx, np.concatenate([q, v]))
    p_WP = np.array([plant.CalcPointsPositions(ctx, plant.GetBodyByName(LINK_NAMES[i]).body_frame(), p,
                                               plant.world_frame())[:, 0] for i, p in zip(index, p_LP)])
    J = np.array([_drake_Jv(plant, ctx, i, p) for i, p in zip(index, p_LP)])  # (P, 3, n)
    d, u = walls.distances_and_directions(p_WP)  # (P, W), (P, W, 3) in W
    sig = np.where(acts_on, sigma(d, x, 2.0, d_min=1e-3), 0.0)
    f = np.where(acts_on[..., None], wall_force(d, u, x, 2.0, l, 1e-3), 0.0)
    if zone_damping > 0.0:
        v_P = J @ v
        damp = wall_zone_damping_force(d, u, v_P[:, None, :], x, zone_damping)
        f = f + np.where(acts_on[..., None], damp, 0.0)
    forces = f.sum(axis=1)
    torque = np.einsum("pki,pk->i", J, forces)
    return SimpleNamespace(distance=d, sigma=sig, forces=forces, p_WP=p_WP, torque=torque)


@pytest.mark.parametrize("extra", [0, 6])
@pytest.mark.parametrize("zone_damping", [0.0, 400.0])
def test_wall_field_fast_path_equals_the_formulas_with_drake_jacobians(kinematics, controller_plant, rng, extra,
                                                                       zone_damping):
    walls = WallSet([
        RectangleWall.from_corners([[0.5, -1, 0], [0.5, -1, 0.9], [0.5, 1, 0.9], [0.5, 1, 0]], "C1",
                                   allowed_point=[0, 0, 0.5]),
        RectangleWall.from_corners([[0.5, -1, 0.9], [-1, -1, 0.9], [-1, 1, 0.9], [0.5, 1, 0.9]], "C2",
                                   allowed_point=[0, 0, 0.5]),
        PlaneWall([0, 0, 0.35], [0.1, 0.0, 1.0], "floor"),
    ])
    index, p_LP = _points(rng, extra)
    points = [ConstrainedPoint(f"p{k}", int(i), tuple(p)) for k, (i, p) in enumerate(zip(index, p_LP))]
    acts_on = rng.uniform(size=(len(points), 3)) < 0.8
    l, x = np.array([10.0, 20.0, 5.0]), np.array([0.05, 0.1, 0.2])
    fields = WallFields(walls, points, acts_on, stiffness=l, activation_distance=x, zone_damping=zone_damping)
    ctx = controller_plant.CreateDefaultContext()
    active = damped = 0
    for _ in range(20):
        q, v = random_configuration(rng, controller_plant), rng.normal(size=7)
        fast = fields.evaluate(kinematics.compute(q, v))
        ref = _wall_field_by_the_formulas(controller_plant, ctx, walls, index, p_LP, acts_on, l, x, zone_damping, q, v)
        for name in ("distance", "sigma", "forces", "p_WP"):
            np.testing.assert_allclose(getattr(fast, name), getattr(ref, name), rtol=1e-12, atol=1e-11, err_msg=name)
        np.testing.assert_allclose(fast.torque, ref.torque, rtol=1e-12, atol=1e-10)
        active += np.count_nonzero(fast.sigma)
        damped += np.count_nonzero(acts_on & (ref.distance < x))
    assert active > 10 and damped > 10


def test_wall_field_kernel_equals_the_formulas(rng):
    d = rng.uniform(-0.02, 0.25, size=(3, 40))
    x, l = np.array([[0.05], [0.1], [0.2]]), np.array([[10.0], [20.0], [5.0]])
    mask = rng.uniform(size=d.shape) < 0.7
    for gamma in (0.5, 2.0, 3.0):
        sig, magnitude = wall_field(d, x, 1.0 / x, l, gamma, 1e-3, mask)
        np.testing.assert_allclose(sig, np.where(mask, sigma(d, x, gamma, d_min=1e-3), 0.0), rtol=1e-13, atol=0)
        np.testing.assert_allclose(magnitude, np.where(mask, wall_force_magnitude(d, x, gamma, l, 1e-3), 0.0),
                                   rtol=1e-13, atol=0)
    assert np.count_nonzero(magnitude) > 20


def test_wall_directions_in_wall_frames(rng):
    walls = WallSet([
        RectangleWall.from_corners([[0.5, -1, 0], [0.5, -1, 0.9], [0.5, 1, 0.9], [0.5, 1, 0]], "C1"),
        PlaneWall([0, 0, 0.1], [0.3, 0.0, 1.0], "floor"),
    ])
    p = rng.uniform(-1.5, 1.5, size=(400, 3))
    p[:5] = [0.5, 0.2, 0.9]  # on an edge
    p[5:10] = [0.5, 0.2, 0.4]  # on the wall
    d, u = walls.distances_and_directions(p)
    d_C, u_C, side = walls.planar_distances_and_directions(p)  # (W, N), (3, W, N), (W, N)
    np.testing.assert_allclose(d_C.T, d, rtol=1e-15, atol=1e-15)
    np.testing.assert_allclose(np.einsum("cwp,wjc->pwj", u_C, walls.R_WC), u, atol=1e-15)
    np.testing.assert_allclose(walls.sum_over_walls_in_world(u_C), u.sum(axis=1), atol=1e-14)
    v = rng.normal(size=(400, 3))
    np.testing.assert_allclose((walls.in_wall_frames(v) * u_C).sum(0).T, np.einsum("pwk,pk->pw", u, v), atol=1e-14)


@pytest.mark.parametrize("seed", range(5))
def test_spring_kernel_equals_the_paper_form(seed):
    rng = np.random.default_rng(seed)
    A, B, C = rng.normal(size=(3, 3, 3))
    Kt, Kr = 1000 * (A @ A.T + 0.1 * np.eye(3)), 50 * (B @ B.T)
    Kc = 100 * (C + C.T) if seed % 2 else np.zeros((3, 3))
    Gt, Gr, Gc = co_stiffness(Kt), co_stiffness(Kr), co_stiffness(Kc)
    for _ in range(50):
        w = rng.normal(size=3)
        theta = np.linalg.norm(w)
        K = np.cross(np.eye(3), w / theta)
        R = np.eye(3) + np.sin(theta) * K + (1 - np.cos(theta)) * K @ K
        p = rng.normal(scale=0.1, size=3)
        m0, f0 = spring_wrench_E(R, p, Gt, Gr, Gc)
        m1, f1, U1 = spring_wrench_and_potential(R, p, Kt, Gr, Gc if seed % 2 else None)
        scale = max(1.0, np.abs(m0).max(), np.abs(f0).max())
        np.testing.assert_allclose(m1, m0, rtol=0, atol=1e-13 * scale)
        np.testing.assert_allclose(f1, f0, rtol=0, atol=1e-13 * scale)
        assert U1 == pytest.approx(spring_potential(R, p, Gt, Gr, Gc), rel=1e-13, abs=1e-13)


def test_joint_limit_kernel_equals_eq_23_with_clip(rng):
    limits = JointLimitParameters.from_model_limits(-np.full(7, 2.0), np.full(7, 2.0),
                                                    q_activation_lower=0.2, q_activation_upper=0.3)
    for _ in range(50):
        q = rng.uniform(-2.1, 2.1, size=7)
        dl = np.clip(q - limits.q_lower, 1e-3, 0.2)
        du = np.clip(limits.q_upper - q, 1e-3, 0.3)
        ref = 0.025 / dl**2 * (1 / dl - 1 / 0.2) - 0.025 / du**2 * (1 / du - 1 / 0.3)
        np.testing.assert_allclose(limits.torque(q), ref, rtol=1e-14, atol=1e-12)
        public = joint_limit_torque(q, limits.q_lower, limits.q_upper, 0.2, 0.025, q_activation_upper=0.3)
        np.testing.assert_array_equal(limits.torque(q), public)
