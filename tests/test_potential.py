"""Wall and joint-limit fields: reference numbers, continuity, saturation, dissipation."""

import numpy as np
import pytest

from drake_energy_ctrl.constraints import JointLimitParameters, joint_limit_distance, zone_ramp

from field_formulas import (
    WallFieldParameters,
    joint_limit_torque,
    joint_zone_damping_torque,
    sigma,
    wall_force,
    wall_force_magnitude,
    wall_repelling_wrench,
    wall_zone_damping_force,
)

# Table I.
L_WALL, X, GAMMA, D_MIN = 10.0, 0.05, 2.0, 1e-3
QJ, OMEGA = 0.2, 0.025
# iiwa 7 R800 model limits (rad), for vectorised tests.
Q_MODEL = np.radians([170, 120, 170, 120, 170, 120, 175])


def random_rotation(rng) -> np.ndarray:
    Q, R = np.linalg.qr(rng.normal(size=(3, 3)))
    Q = Q * np.sign(np.diag(R))
    if np.linalg.det(Q) < 0:
        Q[:, 0] = -Q[:, 0]
    return Q


def hat(w):
    return np.array([[0, -w[2], w[1]], [w[2], 0, -w[0]], [-w[1], w[0], 0]])


def expm_so3(w):
    theta = np.linalg.norm(w)
    if theta < 1e-15:
        return np.eye(3) + hat(w)
    K = hat(w / theta)
    return np.eye(3) + np.sin(theta) * K + (1 - np.cos(theta)) * K @ K


# ---------------------------------------------------------------- reference numbers (Table I parameters)


def test_sigma_reference_numbers():
    np.testing.assert_allclose(sigma([0.025, 0.01, 0.05], X, GAMMA), [200.0, 3200.0, 0.0], rtol=1e-12)


def test_wall_force_reference_number():
    assert wall_force_magnitude(0.02, X, GAMMA, L_WALL, D_MIN) == pytest.approx(90.0, rel=1e-12)
    assert WallFieldParameters().force_magnitude(0.02) == pytest.approx(90.0, rel=1e-12)


@pytest.mark.parametrize("distance, magnitude", [(0.1, 12.5), (0.05, 150.0), (0.2, 0.0)])
def test_joint_limit_reference_numbers_push_away_from_both_limits(distance, magnitude):
    lower, upper = -1.0, 1.0
    tau_lower = joint_limit_torque(lower + distance, lower, upper, QJ, OMEGA)
    tau_upper = joint_limit_torque(upper - distance, lower, upper, QJ, OMEGA)
    assert tau_lower == pytest.approx(magnitude, rel=1e-9, abs=1e-9)
    assert tau_upper == pytest.approx(-magnitude, rel=1e-9, abs=1e-9)
    if magnitude > 0:
        assert tau_lower > 0 > tau_upper  # away from the limit, towards the range's inside


def test_joint_limit_torque_exceeds_effort_limits_close_to_the_limit():
    # With Table I's Omega: 176 N m (joints 1-2) is exceeded about 0.048 rad from the limit,
    # 40 N m (joints 6-7) about 0.073 rad from it.
    tau = lambda dist: float(joint_limit_torque(-1.0 + dist, -1.0, 1.0, QJ, OMEGA))  # noqa: E731
    assert tau(0.047) > 176 > tau(0.049)
    assert tau(0.072) > 40 > tau(0.074)


# ---------------------------------------------------------------- sigma and the wall force


def test_sigma_and_force_are_zero_at_and_beyond_the_activation_distance_and_continuous_there():
    assert sigma(X, X, GAMMA) == 0.0
    assert wall_force_magnitude(X, X, GAMMA, L_WALL, D_MIN) == 0.0
    beyond = np.array([X + 1e-12, 0.06, 1.0, 1e9, np.inf])
    np.testing.assert_array_equal(sigma(beyond, X, GAMMA), 0.0)
    np.testing.assert_array_equal(wall_force_magnitude(beyond, X, GAMMA, L_WALL, D_MIN), 0.0)
    eps = np.array([1e-6, 1e-8, 1e-10, 1e-12])
    for gamma in (0.5, 1.0, 2.0, 3.0):
        just_inside = X - eps
        s = sigma(just_inside, X, gamma)
        # 1/(x - eps) - 1/x < 2 eps / x^2: sigma -> 0 like eps^gamma.
        assert np.all(s > 0) and np.all(s <= (2 * eps / X**2) ** gamma / gamma)
        assert s[-1] < 1e-4
        f = wall_force_magnitude(just_inside, X, gamma, L_WALL, D_MIN)
        assert np.all(f > 0) and np.all(np.diff(f) < 0) and f[-1] < 1e-4  # shrinking to 0 as d -> x


def test_sigma_raw_and_saturated():
    with np.errstate(all="raise"):
        raw = sigma([0.0, -0.01, -np.inf], X, GAMMA)
        assert np.all(np.isposinf(raw))
        assert np.isnan(sigma(np.nan, X, GAMMA))
        sat = sigma([0.0, -0.01, -np.inf, D_MIN / 2, D_MIN], X, GAMMA, d_min=D_MIN)
    np.testing.assert_allclose(sat, sigma(D_MIN, X, GAMMA))
    assert WallFieldParameters().sigma(-1.0) == pytest.approx(float(sigma(D_MIN, X, GAMMA)))


@pytest.mark.parametrize("gamma", [1.0, 2.0, 3.5])
def test_force_saturates_is_monotone_finite_and_never_flips_sign(gamma):
    d = np.concatenate([[-np.inf, -1.0], np.linspace(-0.1, 0.1, 20001), [1.0, np.inf]])
    with np.errstate(all="raise"):  # no division by zero, overflow or invalid operation
        f = wall_force_magnitude(d, X, gamma, L_WALL, D_MIN)
    assert np.all(np.isfinite(f)) and np.all(f >= 0)
    held = float(wall_force_magnitude(D_MIN, X, gamma, L_WALL, D_MIN))
    assert held > 0
    # Held constant below d_min, at the surface and behind the wall.
    np.testing.assert_array_equal(f[d <= D_MIN], held)
    assert wall_force_magnitude(0.0, X, gamma, L_WALL, D_MIN) == held
    # Monotone non-increasing as d rises, positive inside the zone, 0 outside.
    assert np.all(np.diff(f) <= 0)
    assert np.all(f[d < X] > 0) and np.all(f[d >= X] == 0)


def test_force_for_gamma_below_one_still_pushes_at_the_surface():
    f = wall_force_magnitude(np.array([-0.01, 0.0, D_MIN, 0.01, 0.03]), X, 0.5, L_WALL, D_MIN)
    assert np.all(f > 0)
    assert np.all(f[:3] == f[2])


def test_force_vector_and_parameter_object_agree_with_functions():
    rng = np.random.default_rng(0)
    d = rng.uniform(-0.02, 0.07, size=(7, 5))
    u = rng.normal(size=(7, 5, 3))
    u /= np.linalg.norm(u, axis=-1, keepdims=True)
    params = WallFieldParameters(l=L_WALL, x=X, gamma=GAMMA, d_min=D_MIN)
    mag = wall_force_magnitude(d, X, GAMMA, L_WALL, D_MIN)
    assert mag.shape == (7, 5)
    np.testing.assert_allclose(wall_force(d, u, X, GAMMA, L_WALL, D_MIN), mag[..., None] * u)
    np.testing.assert_allclose(params.force(d, u), mag[..., None] * u)
    np.testing.assert_allclose(params.force_magnitude(d), mag)
    np.testing.assert_allclose(params.sigma(d), sigma(d, X, GAMMA, d_min=D_MIN))


def test_per_wall_parameters_broadcast():
    d = np.array([[0.01, 0.01, 0.01], [0.04, 0.04, 0.04]])
    x = np.array([0.05, 0.03, 0.02])
    f = wall_force_magnitude(d, x, GAMMA, L_WALL, D_MIN)
    for j in range(3):
        np.testing.assert_allclose(f[:, j], wall_force_magnitude(d[:, j], x[j], GAMMA, L_WALL, D_MIN))
    assert f[1, 1] == 0.0 and f[1, 2] == 0.0 and f[0, 2] > 0 and f[1, 0] > 0


# ---------------------------------------------------------------- anisotropic wrench (eqs. 17-18)


def test_wrench_with_isotropic_stiffness_is_the_wall_force_and_no_moment():
    rng = np.random.default_rng(1)
    N = 50
    d = rng.uniform(-0.02, 0.07, N)
    u = rng.normal(size=(N, 3))
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    R_WC = np.array([random_rotation(rng) for _ in range(N)])
    R_WE = np.array([random_rotation(rng) for _ in range(N)])
    m, f = wall_repelling_wrench(d, u, R_WC, R_WE, L_WALL * np.eye(3), X, GAMMA, D_MIN)
    np.testing.assert_allclose(f, wall_force(d, u, X, GAMMA, L_WALL, D_MIN), rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(m, 0.0, atol=1e-9)


def test_wrench_with_aligned_frames_is_sigma_L_p():
    rng = np.random.default_rng(2)
    A = rng.normal(size=(3, 3))
    L = A @ A.T + np.eye(3)
    R = random_rotation(rng)
    u = R[:, 2]
    for d in (0.005, 0.02, 0.04):
        m, f = wall_repelling_wrench(d, u, R, R, L, X, GAMMA, D_MIN)
        p = d * u
        np.testing.assert_allclose(f, sigma(d, X, GAMMA) * R @ L @ R.T @ p, rtol=1e-12)
        # Anisotropic L gives a moment even with aligned frames, unless p is an eigenvector.
        np.testing.assert_allclose(m, -0.5 * sigma(d, X, GAMMA) * np.cross(p, R @ L @ R.T @ p), rtol=1e-12)


def test_wrench_is_sigma_times_the_twist_derivative_of_the_spring_energy():
    """(m, f)/sigma = dU_L/d(body twist of E), U_L = 1/4 p_C^T L p_C + 1/4 p_E^T L p_E, anchor fixed."""
    rng = np.random.default_rng(3)
    for _ in range(10):
        A = rng.normal(size=(3, 3))
        L = A @ A.T
        R_WC = random_rotation(rng)
        R_WE = random_rotation(rng)
        u = R_WC[:, 2]
        d = rng.uniform(2 * D_MIN, X * 0.9)
        anchor = rng.normal(size=3)
        p_point = anchor + d * u

        def energy(p_W, R):
            p = p_W - anchor
            p_C, p_E = R_WC.T @ p, R.T @ p
            return 0.25 * p_C @ L @ p_C + 0.25 * p_E @ L @ p_E

        m_W, f_W = wall_repelling_wrench(d, u, R_WC, R_WE, L, X, GAMMA, D_MIN)
        s = float(sigma(d, X, GAMMA))
        m_E, f_E = R_WE.T @ m_W / s, R_WE.T @ f_W / s
        h = 1e-6
        for k in range(3):
            e = np.zeros(3)
            e[k] = h
            dU_rot = (energy(p_point, R_WE @ expm_so3(e)) - energy(p_point, R_WE @ expm_so3(-e))) / (2 * h)
            dU_lin = (energy(p_point + R_WE @ e, R_WE) - energy(p_point - R_WE @ e, R_WE)) / (2 * h)
            assert m_E[k] == pytest.approx(dU_rot, rel=1e-6, abs=1e-9)
            assert f_E[k] == pytest.approx(dU_lin, rel=1e-6, abs=1e-9)


def test_anisotropic_wrench_pushes_along_u_and_saturates():
    rng = np.random.default_rng(4)
    A = rng.normal(size=(3, 3))
    L = A @ A.T + 0.1 * np.eye(3)
    R_WC, R_WE = random_rotation(rng), random_rotation(rng)
    u = rng.normal(size=3)
    u /= np.linalg.norm(u)
    d = np.array([-0.5, -0.01, 0.0, D_MIN, 0.01, 0.03, X, 0.2])
    with np.errstate(all="raise"):
        m, f = wall_repelling_wrench(d, np.tile(u, (len(d), 1)), R_WC, R_WE, L, X, GAMMA, D_MIN)
    assert np.all(np.isfinite(m)) and np.all(np.isfinite(f))
    along = f @ u
    assert np.all(along[d < X] > 0)
    np.testing.assert_array_equal(f[d >= X], 0.0)
    np.testing.assert_array_equal(m[d >= X], 0.0)
    for k in range(3):  # behind, at the surface: held at the d_min value
        np.testing.assert_allclose(f[k], f[3], rtol=1e-15)
        np.testing.assert_allclose(m[k], m[3], rtol=1e-15)


def test_wrench_broadcasts_over_points_and_walls():
    rng = np.random.default_rng(5)
    N, W = 7, 4
    d = rng.uniform(0, 0.06, (N, W))
    u = rng.normal(size=(N, W, 3))
    u /= np.linalg.norm(u, axis=-1, keepdims=True)
    R_WC = np.array([random_rotation(rng) for _ in range(W)])  # (W, 3, 3)
    R_WE = np.array([random_rotation(rng) for _ in range(N)])[:, None]  # (N, 1, 3, 3)
    L = np.diag([10.0, 20.0, 5.0])
    m, f = wall_repelling_wrench(d, u, R_WC, R_WE, L, X, GAMMA, D_MIN)
    assert m.shape == f.shape == (N, W, 3)
    i, j = 3, 2
    m1, f1 = wall_repelling_wrench(d[i, j], u[i, j], R_WC[j], R_WE[i, 0], L, X, GAMMA, D_MIN)
    np.testing.assert_allclose(m[i, j], m1)
    np.testing.assert_allclose(f[i, j], f1)


# ---------------------------------------------------------------- joint limits


def test_joint_limit_torque_saturates_is_monotone_and_finite():
    lower, upper = -1.0, 1.0
    q = np.concatenate([[-np.inf, -5.0], np.linspace(-1.3, 1.3, 26001), [5.0, np.inf]])
    with np.errstate(all="raise"):
        tau = joint_limit_torque(q, lower, upper, QJ, OMEGA)
    assert np.all(np.isfinite(tau))
    held = OMEGA / 1e-3**2 * (1 / 1e-3 - 1 / QJ)  # the value at dq_min
    np.testing.assert_allclose(tau[q - lower <= 1e-3], held, rtol=1e-14)  # below dq_min and beyond the limit
    np.testing.assert_allclose(tau[upper - q <= 1e-3], -held, rtol=1e-14)
    assert len(np.unique(tau[q - lower <= 1e-3])) == 1  # held constant, not just close
    assert np.all(tau[q < 0] >= 0) and np.all(tau[q > 0] <= 0)  # never pushes towards a limit
    assert np.all(np.diff(tau) <= 0)  # magnitude falls away from each limit
    inside = (q - lower > QJ) & (upper - q > QJ)
    np.testing.assert_array_equal(tau[inside], 0.0)
    # Continuous at the activation distance (exactly representable numbers).
    assert joint_limit_torque(-0.75, -1.0, 1.0, 0.25, OMEGA) == 0.0
    assert abs(joint_limit_torque(-0.75 - 1e-9, -1.0, 1.0, 0.25, OMEGA)) < 1e-6


def test_joint_limit_torque_per_joint_and_per_side_activation():
    lower, upper = -Q_MODEL + 0.05, Q_MODEL - 0.05
    qa_lower = np.array([0.2, 0.3, 0.1, 0.2, 0.2, 0.25, 0.2])
    qa_upper = np.array([0.1, 0.2, 0.3, 0.2, 0.15, 0.2, 0.4])
    rng = np.random.default_rng(6)
    for _ in range(20):
        q = rng.uniform(lower - 0.1, upper + 0.1)
        q[:3] = lower[:3] + rng.uniform(-0.01, 0.35, 3)
        q[3:] = upper[3:] - rng.uniform(-0.01, 0.45, 4)
        tau = joint_limit_torque(q, lower, upper, qa_lower, OMEGA, q_activation_upper=qa_upper)
        params = JointLimitParameters(lower, upper, qa_lower, qa_upper, OMEGA)
        np.testing.assert_allclose(params.torque(q), tau)
        for i in range(7):
            expected = joint_limit_torque(q[i], lower[i], upper[i], qa_lower[i], OMEGA) if i < 3 else (
                joint_limit_torque(q[i], lower[i], upper[i], qa_upper[i], OMEGA)
            )
            np.testing.assert_allclose(tau[i], expected, rtol=1e-12, atol=1e-12)
    # Each side uses its own activation distance.
    q = lower + 0.15
    tau = joint_limit_torque(q, lower, upper, qa_lower, OMEGA, q_activation_upper=qa_upper)
    np.testing.assert_array_equal(tau > 0, qa_lower > 0.15)


def test_joint_limit_distance():
    lower, upper = np.array([-1.0, -2.0, -1.0]), np.array([1.0, 2.0, 1.0])
    np.testing.assert_allclose(joint_limit_distance([0.9, -1.5, 1.2], lower, upper), [0.1, 0.5, -0.2])
    params = JointLimitParameters(lower, upper)
    np.testing.assert_allclose(params.distance([-1.1, 0.0, 0.0]), [-0.1, 2.0, 1.0])


def test_joint_limit_parameters_from_model_limits_and_defaults():
    params = JointLimitParameters.from_model_limits(-Q_MODEL, Q_MODEL)
    np.testing.assert_allclose(params.q_lower, -Q_MODEL + 0.05)
    np.testing.assert_allclose(params.q_upper, Q_MODEL - 0.05)
    np.testing.assert_array_equal(params.q_activation_lower, np.full(7, 0.2))
    assert params.num_joints == 7 and params.omega == 0.025 and params.dq_min == 1e-3
    with pytest.raises(ValueError):
        params.q_lower[0] = 0.0  # read-only
    with pytest.raises(ValueError, match="margin"):
        JointLimitParameters.from_model_limits(-Q_MODEL, Q_MODEL, margin=-0.1)
    with pytest.raises(ValueError, match="q_upper"):
        JointLimitParameters.from_model_limits(-Q_MODEL, Q_MODEL, margin=3.5)
    with pytest.raises(ValueError, match="7 values"):
        JointLimitParameters(-Q_MODEL, Q_MODEL, q_activation_lower=[0.2, 0.2])
    with pytest.raises(ValueError, match=r"shape \(n,\)"):
        JointLimitParameters(-1.0, 1.0)


def test_unlimited_joints_feel_nothing():
    tau = joint_limit_torque([0.0, 100.0], [-np.inf, -np.inf], [np.inf, np.inf], QJ, OMEGA)
    np.testing.assert_array_equal(tau, 0.0)


# ---------------------------------------------------------------- zone damping (not in the paper; see constraints/potential.py)


def test_wall_zone_damping_only_removes_energy():
    rng = np.random.default_rng(7)
    N, W = 400, 3
    d = rng.uniform(-0.02, 0.1, (N, W))
    u = rng.normal(size=(N, W, 3))
    u /= np.linalg.norm(u, axis=-1, keepdims=True)
    v = rng.normal(size=(N, 3))
    f = wall_zone_damping_force(d, u, v[:, None, :], X, 400.0)
    assert f.shape == (N, W, 3)
    power = np.einsum("nwk,nk->nw", f, v)
    assert np.all(power <= 0)
    assert np.all(f.sum(axis=1)[:, None, :] @ v[:, :, None] <= 0)  # summed over walls too
    vu = np.einsum("nwk,nk->nw", u, v)
    active = (d < X) & (vu < 0)
    assert 0.2 * N * W < active.sum() < 0.8 * N * W
    w = _smoothstep(2 * (X - d) / X)
    np.testing.assert_allclose(f[active], -400.0 * (w * vu)[active][:, None] * u[active])
    np.testing.assert_array_equal(f[~active], 0.0)
    np.testing.assert_allclose(power[active], -400.0 * (w * vu**2)[active])


def _smoothstep(s):
    s = np.clip(s, 0.0, 1.0)
    return s * s * (3.0 - 2.0 * s)


def test_zone_damping_rises_smoothly_across_the_zone():
    """No step at the activation distance: the weight is 0 there, 1 from half way in, and of bounded slope."""
    d = np.linspace(-0.01, 0.08, 9001)
    w = zone_ramp(d, X)
    assert w[d >= X].max() == 0.0 and w[d <= X / 2].min() == 1.0
    assert np.all(np.diff(w) <= 0)  # rises monotonically towards the wall
    slope = np.abs(np.diff(w) / np.diff(d))
    assert slope.max() <= 1.5 / (X / 2) + 1e-9  # smoothstep's steepest slope is 1.5 / width
    u, towards = np.array([0.0, 0.0, 1.0]), np.array([0.0, 0.0, -0.2])
    f = wall_zone_damping_force(d, np.broadcast_to(u, d.shape + (3,)), towards, X, 400.0)[:, 2]
    assert np.abs(np.diff(f)).max() < 1.0  # N, between samples 10 um apart (80 N at full weight)
    joint = joint_zone_damping_torque(np.full(1, 1.0) - d[:, None], np.ones(1), -np.ones(1), np.ones(1), QJ, 50.0)
    assert np.abs(np.diff(joint[:, 0])).max() < 0.1  # N m (10 N m at full weight)


def test_wall_zone_damping_cases():
    u = np.array([0.0, 0.0, 1.0])
    towards = np.array([0.1, 0.0, -0.2])
    f = wall_zone_damping_force(0.03, u, towards, X, 400.0)
    np.testing.assert_allclose(f, [0.0, 0.0, 80.0 * _smoothstep(2 * 0.02 / 0.05)])  # only the normal approach
    np.testing.assert_allclose(wall_zone_damping_force(0.0005, u, towards, X, 400.0), [0, 0, 80.0])  # full weight
    np.testing.assert_array_equal(wall_zone_damping_force(0.06, u, towards, X, 400.0), 0.0)  # outside
    np.testing.assert_array_equal(wall_zone_damping_force(0.03, u, -towards, X, 400.0), 0.0)  # moving away
    np.testing.assert_allclose(wall_zone_damping_force(-0.01, u, towards, X, 400.0), [0, 0, 80.0])  # behind
    params = WallFieldParameters()
    np.testing.assert_allclose(params.zone_damping_force(0.03, u, towards, 400.0), f)


def test_joint_zone_damping_only_removes_energy():
    rng = np.random.default_rng(8)
    lower, upper = -Q_MODEL + 0.05, Q_MODEL - 0.05
    params = JointLimitParameters(lower, upper)
    active_count = 0
    for _ in range(300):
        q = rng.uniform(lower - 0.05, upper + 0.05)
        q[::2] = np.where(rng.random(4) < 0.5, lower[::2], upper[::2]) + rng.uniform(-0.3, 0.3, 4)
        qdot = rng.normal(size=7)
        tau = joint_zone_damping_torque(q, qdot, lower, upper, QJ, 5.0)
        np.testing.assert_array_equal(params.zone_damping_torque(q, qdot, 5.0), tau)
        assert np.all(tau * qdot <= 0)
        active = ((q - lower < QJ) & (qdot < 0)) | ((upper - q < QJ) & (qdot > 0))
        w = np.where(qdot < 0, _smoothstep(2 * (QJ - (q - lower)) / QJ), _smoothstep(2 * (QJ - (upper - q)) / QJ))
        np.testing.assert_allclose(tau[active], -5.0 * (w * qdot)[active])
        np.testing.assert_array_equal(tau[~active], 0.0)
        active_count += active.sum()
    assert active_count > 100


# ---------------------------------------------------------------- parameter checks


@pytest.mark.parametrize(
    "kwargs, name",
    [
        (dict(x=0.0), "x"),
        (dict(x=-0.05), "x"),
        (dict(x=np.nan), "x"),
        (dict(x=np.inf), "x"),
        (dict(gamma=0.0), "gamma"),
        (dict(gamma=-1.0), "gamma"),
        (dict(l=-1.0), "l"),
        (dict(l=np.nan), "l"),
        (dict(d_min=0.0), "d_min"),
        (dict(d_min=0.05), "d_min"),
        (dict(d_min=0.1), "d_min"),
    ],
)
def test_bad_wall_field_parameters_raise_naming_them(kwargs, name):
    args = dict(l=L_WALL, x=X, gamma=GAMMA, d_min=D_MIN) | kwargs
    pattern = rf"^{name} \(.*\) must be"
    with pytest.raises(ValueError, match=pattern):
        WallFieldParameters(**args)
    with pytest.raises(ValueError, match=pattern):
        wall_force_magnitude(0.01, args["x"], args["gamma"], args["l"], args["d_min"])


def test_bad_wall_call_arguments_raise():
    with pytest.raises(ValueError, match=r"^gamma"):
        sigma(0.01, X, 0.0)
    with pytest.raises(ValueError, match=r"^c_wall"):
        wall_zone_damping_force(0.01, [0, 0, 1], [0, 0, -1], X, -1.0)
    with pytest.raises(ValueError, match=r"^x"):
        wall_zone_damping_force(0.01, [0, 0, 1], [0, 0, -1], 0.0, 400.0)
    R = np.eye(3)
    with pytest.raises(ValueError, match=r"^L .* symmetric"):
        wall_repelling_wrench(0.01, [0, 0, 1], R, R, [[1, 2, 0], [0, 1, 0], [0, 0, 1]], X, GAMMA)
    with pytest.raises(ValueError, match=r"^L .* positive semi-definite"):
        wall_repelling_wrench(0.01, [0, 0, 1], R, R, -np.eye(3), X, GAMMA)
    with pytest.raises(ValueError, match=r"^L .* 3x3"):
        wall_repelling_wrench(0.01, [0, 0, 1], R, R, np.eye(2), X, GAMMA)


@pytest.mark.parametrize(
    "kwargs, name",
    [
        (dict(q_lower=1.0), "q_upper"),
        (dict(q_lower=np.nan), "q_lower"),
        (dict(q_activation=0.0), "q_activation_lower"),
        (dict(q_activation=np.inf), "q_activation_lower"),
        (dict(q_activation_upper=-0.2), "q_activation_upper"),
        (dict(omega=-0.025), "omega"),
        (dict(omega=np.nan), "omega"),
        (dict(dq_min=0.0), "dq_min"),
        (dict(dq_min=0.2), "dq_min"),
        (dict(q_activation_upper=0.001), "dq_min"),
    ],
)
def test_bad_joint_limit_parameters_raise_naming_them(kwargs, name):
    args = dict(q_lower=-1.0, q_upper=1.0, q_activation=QJ, omega=OMEGA, dq_min=1e-3, q_activation_upper=None) | kwargs
    pattern = rf"^{name}\b.* must be"
    with pytest.raises(ValueError, match=pattern):
        joint_limit_torque(
            0.0,
            args["q_lower"],
            args["q_upper"],
            args["q_activation"],
            args["omega"],
            args["dq_min"],
            q_activation_upper=args["q_activation_upper"],
        )
    qa_u = args["q_activation"] if args["q_activation_upper"] is None else args["q_activation_upper"]
    with pytest.raises(ValueError, match=pattern):
        JointLimitParameters(
            [args["q_lower"]], [args["q_upper"]], args["q_activation"], qa_u, args["omega"], args["dq_min"]
        )


def test_bad_joint_damping_raises():
    with pytest.raises(ValueError, match=r"^c_joint"):
        joint_zone_damping_torque([0.0], [1.0], [-1.0], [1.0], QJ, -5.0)
