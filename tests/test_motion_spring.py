"""The motion spring (eqs. 4-9, 11): its wrench, energy and joint torque."""

import numpy as np
import pytest

from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform, RollPitchYaw, RotationMatrix

from drake_energy_ctrl.control.terms.motion_spring import (
    MotionSpring,
    co_stiffness,
    hat,
    spring_potential,
    spring_wrench_E,
    vee,
)
from drake_energy_ctrl.common.validation import ConfigError

from conftest import Q1, random_configuration


def _random_spd(rng, scale):
    A = rng.normal(size=(3, 3))
    return scale * (A @ A.T + 0.5 * np.eye(3))


def _random_sym(rng, scale):
    A = rng.normal(size=(3, 3))
    return scale * 0.5 * (A + A.T)


def _random_rotation(rng, max_angle):
    axis = rng.normal(size=3)
    return _axis_angle(axis / np.linalg.norm(axis), rng.uniform(-max_angle, max_angle))


def _axis_angle(axis, angle):
    K = hat(axis)
    return np.eye(3) + np.sin(angle) * K + (1 - np.cos(angle)) * K @ K


def _exp_twist(omega, v):
    """Pose increment exp([omega, v]) applied in the body frame (first order is enough for FD)."""
    return RigidTransform(RotationMatrix(_axis_angle(omega / max(np.linalg.norm(omega), 1e-300), np.linalg.norm(omega)))
                          if np.linalg.norm(omega) > 0 else RotationMatrix(), v)


def test_co_stiffness_reference_values():
    np.testing.assert_allclose(co_stiffness(2000 * np.eye(3)), 1000 * np.eye(3))
    np.testing.assert_allclose(co_stiffness(100 * np.eye(3)), 50 * np.eye(3))
    G = co_stiffness(np.diag([1.0, 2.0, 3.0]))
    np.testing.assert_allclose(np.trace(G) * np.eye(3) - G, np.diag([1.0, 2.0, 3.0]))


def test_hat_vee_roundtrip(rng):
    a, b = rng.normal(size=3), rng.normal(size=3)
    np.testing.assert_allclose(hat(a) @ b, np.cross(a, b))
    np.testing.assert_allclose(vee(hat(a)), a)


def test_isotropic_translation_gives_linear_force(rng):
    Gt, Gr, Gc = co_stiffness(2000 * np.eye(3)), co_stiffness(100 * np.eye(3)), np.zeros((3, 3))
    p = rng.normal(scale=0.05, size=3)
    m, f = spring_wrench_E(np.eye(3), p, Gt, Gr, Gc)
    np.testing.assert_allclose(f, -2000 * p, atol=1e-9)
    np.testing.assert_allclose(m, 0, atol=1e-9)
    assert spring_potential(np.eye(3), p, Gt, Gr, Gc) == pytest.approx(1000 * p @ p)


def test_reference_energy_at_saturation():
    Gt, Gr = co_stiffness(2000 * np.eye(3)), co_stiffness(100 * np.eye(3))
    p = np.array([0.0447, 0, 0])
    assert spring_potential(np.eye(3), p, Gt, Gr, np.zeros((3, 3))) == pytest.approx(1.998, abs=1e-3)
    _, f = spring_wrench_E(np.eye(3), p, Gt, Gr, np.zeros((3, 3)))
    assert np.linalg.norm(f) == pytest.approx(89.4, abs=0.05)


def test_anisotropic_translation_gives_moment_at_identity_rotation():
    Gt = co_stiffness(np.diag([1000.0, 2000.0, 3000.0]))
    p = np.array([0.03, 0.02, -0.01])
    m, _ = spring_wrench_E(np.eye(3), p, Gt, np.zeros((3, 3)), np.zeros((3, 3)))
    assert np.linalg.norm(m) > 1e-3


def test_small_rotation_gives_restoring_moment():
    Gr = co_stiffness(100 * np.eye(3))
    theta = np.array([0.0, 0.0, 1e-4])
    m, f = spring_wrench_E(_axis_angle(np.array([0, 0, 1.0]), 1e-4), np.zeros(3), np.zeros((3, 3)), Gr, np.zeros((3, 3)))
    np.testing.assert_allclose(m, -100 * theta, rtol=1e-6, atol=1e-12)
    np.testing.assert_allclose(f, 0, atol=1e-12)


@pytest.mark.parametrize("seed", range(5))
def test_wrench_is_minus_gradient_along_body_twist(seed):
    """(m, f) = -dU/d(twist of E in E): the spring is conservative (any Kt, Kr, symmetric Kc)."""
    rng = np.random.default_rng(seed)
    Gt = co_stiffness(_random_spd(rng, 1000))
    Gr = co_stiffness(_random_spd(rng, 50))
    Gc = co_stiffness(_random_sym(rng, 100))
    R = _random_rotation(rng, 1.5)
    p = rng.normal(scale=0.1, size=3)
    X_DE = RigidTransform(RotationMatrix(R), p)
    m, f = spring_wrench_E(R, p, Gt, Gr, Gc)
    h = 1e-6
    grad = np.zeros(6)
    for k in range(6):
        tw = np.zeros(6)
        tw[k] = h
        Xp = X_DE @ _exp_twist(tw[:3], tw[3:])
        tw[k] = -h
        Xm = X_DE @ _exp_twist(tw[:3], tw[3:])
        Up = spring_potential(Xp.rotation().matrix(), Xp.translation(), Gt, Gr, Gc)
        Um = spring_potential(Xm.rotation().matrix(), Xm.translation(), Gt, Gr, Gc)
        grad[k] = (Up - Um) / (2 * h)
    np.testing.assert_allclose(np.concatenate([m, f]), -grad, rtol=1e-5, atol=1e-5)


def test_potential_is_positive_away_from_desired_pose(rng):
    Gt, Gr = co_stiffness(_random_spd(rng, 1000)), co_stiffness(_random_spd(rng, 50))
    Gc = np.zeros((3, 3))
    assert spring_potential(np.eye(3), np.zeros(3), Gt, Gr, Gc) == pytest.approx(0, abs=1e-12)
    for _ in range(200):
        R = _random_rotation(rng, 3.0)
        p = rng.normal(scale=0.2, size=3)
        assert spring_potential(R, p, Gt, Gr, Gc) > 0


def _spring_context(spring, kin, X_WD, lam=1.0):
    ctx = spring.CreateDefaultContext()
    spring.GetInputPort("kinematics").FixValue(ctx, AbstractValue.Make(kin))
    spring.GetInputPort("X_WD").FixValue(ctx, AbstractValue.Make(X_WD))
    spring.GetInputPort("lambda").FixValue(ctx, [lam])
    return ctx


@pytest.mark.parametrize("seed", range(4))
def test_joint_torque_is_minus_gradient_of_potential(kinematics, controller_plant, seed):
    """tau_motion(q) = -dU(q)/dq for a fixed desired pose, Kc != 0, random q (finite differences)."""
    rng = np.random.default_rng(100 + seed)
    Kt = _random_spd(rng, 1000)
    Kr = _random_spd(rng, 50)
    Kc = _random_sym(rng, 50)
    spring = MotionSpring(Kt, Kr, Kc)
    q = random_configuration(rng, controller_plant)
    kin = kinematics.compute(q, np.zeros(7))
    X_WD = kin.X_WE @ RigidTransform(RollPitchYaw(rng.normal(scale=0.3, size=3)), rng.normal(scale=0.05, size=3))
    ctx = _spring_context(spring, kin, X_WD)
    tau = spring.GetOutputPort("torque").Eval(ctx)
    h = 1e-6
    grad = np.zeros(7)
    for j in range(7):
        dq = np.zeros(7)
        dq[j] = h
        Up = spring.evaluate(kinematics.compute(q + dq, np.zeros(7)), X_WD)[1]
        Um = spring.evaluate(kinematics.compute(q - dq, np.zeros(7)), X_WD)[1]
        grad[j] = (Up - Um) / (2 * h)
    np.testing.assert_allclose(tau, -grad, rtol=1e-5, atol=1e-6)


@pytest.mark.parametrize("coupled", [False, True])
def test_evaluate_equals_the_paper_form_mapped_to_the_joints(kinematics, controller_plant, coupled):
    """The compiled tick (kernels/spring.py) equals eqs. 5, 6, 11 in matrix form, F_E_W = [R_WE m; R_WE f], J_WE^T F."""
    rng = np.random.default_rng(41 + coupled)
    Kt = _random_spd(rng, 1000)
    Kt = 0.5 * (Kt + Kt.T)
    Kr, Kc = _random_spd(rng, 50), (_random_sym(rng, 50) if coupled else np.zeros((3, 3)))
    spring = MotionSpring(Kt, Kr, Kc)
    for _ in range(50):
        kin = kinematics.compute(random_configuration(rng, controller_plant), rng.normal(size=7))
        X_WD = kin.X_WE @ RigidTransform(RollPitchYaw(rng.normal(scale=0.5, size=3)), rng.normal(scale=0.1, size=3))
        Kt_scale = rng.uniform(0.0, 1.0)
        tau, U, F_E_W = spring.evaluate(kin, X_WD, Kt_scale)
        X_DE = X_WD.inverse() @ kin.X_WE
        R, p = X_DE.rotation().matrix(), X_DE.translation()
        G = (co_stiffness(Kt_scale * Kt), co_stiffness(Kr), co_stiffness(Kc))
        m, f = spring_wrench_E(R, p, *G)
        R_WE = kin.X_WE.rotation().matrix()
        F_ref = np.concatenate([R_WE @ m, R_WE @ f])
        scale = max(1.0, np.abs(F_ref).max())
        np.testing.assert_allclose(F_E_W, F_ref, rtol=0, atol=1e-12 * scale)
        np.testing.assert_allclose(tau, kin.J_WE.T @ F_ref, rtol=0, atol=1e-12 * scale)
        assert U == pytest.approx(spring_potential(R, p, *G), rel=1e-12, abs=1e-12)


def test_lambda_scales_torque_and_wrench_not_potential(kinematics):
    spring = MotionSpring(2000 * np.eye(3), 100 * np.eye(3), np.zeros((3, 3)))
    kin = kinematics.compute(Q1, np.zeros(7))
    X_WD = kin.X_WE @ RigidTransform([0.02, -0.01, 0.03])
    full = _spring_context(spring, kin, X_WD, 1.0)
    half = _spring_context(spring, kin, X_WD, 0.25)
    np.testing.assert_allclose(spring.GetOutputPort("torque").Eval(half), 0.25 * spring.GetOutputPort("torque").Eval(full))
    np.testing.assert_allclose(spring.GetOutputPort("F_E_W").Eval(half), 0.25 * spring.GetOutputPort("F_E_W").Eval(full))
    U = spring.GetOutputPort("potential_energy").Eval(half)[0]
    assert U == pytest.approx(1000 * (0.02**2 + 0.01**2 + 0.03**2))
    # The force in W pulls E towards D.
    f_W = spring.GetOutputPort("F_E_W").Eval(full)[3:]
    np.testing.assert_allclose(f_W, 2000 * (X_WD.translation() - kin.X_WE.translation()), atol=1e-9)


def test_potential_does_not_depend_on_lambda(kinematics):
    spring = MotionSpring(2000 * np.eye(3), 100 * np.eye(3), np.zeros((3, 3)))
    U_port = spring.GetOutputPort("potential_energy")
    lam = spring.GetInputPort("lambda")
    assert not spring.HasDirectFeedthrough(lam.get_index(), U_port.get_index())


@pytest.mark.parametrize(
    "Kt, message",
    [
        ([[2000, 1, 0], [0, 2000, 0], [0, 0, 2000]], "Kt: must be symmetric"),
        ([[2000, 0, 0], [0, -5, 0], [0, 0, 2000]], "Kt: must be positive semi-definite"),
        ([[2000, 0], [0, 2000]], "Kt: must be 3x3"),
        ([[np.nan, 0, 0], [0, 1, 0], [0, 0, 1]], "Kt: must be finite"),
    ],
)
def test_bad_stiffness_is_refused(Kt, message):
    with pytest.raises(ConfigError, match=message):
        MotionSpring(Kt, 100 * np.eye(3), np.zeros((3, 3)))
