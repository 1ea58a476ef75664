"""The wall field and joint-limit field as formulas, checked on their own: test oracles.

The control loop computes the fields with ``constraints.potential.wall_field``
(sigma and the force magnitude on given distances, eqs. 19-20),
``JointLimitParameters.torque`` (eqs. 23-24) and the zone damping of
``constraints.potential``; these functions write the same formulas once more,
with their parameter checks, the anisotropic wrench of eqs. 17-18 and the
zone-damping forces, so that ``test_potential.py``, ``test_fast_paths.py``,
``test_constraints.py`` and ``test_wall_continuity.py`` can compare the two.
Moved here from ``constraints/potential.py``: no package module calls them.

Saturation: below ``d_min`` (``dq_min``), and behind the wall (beyond the
limit), the force (torque) is held at its value at ``d_min``, by evaluating the
formulas at ``clip(d, d_min, x)``, which also makes them exactly 0 at and beyond
the activation distance ``x``.  The public functions check their parameters on
every call; ``WallFieldParameters`` checks them once.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from drake_energy_ctrl.constraints.potential import (
    _joint_zone_damping_torque,
    _require,
    _show,
    _values,
    validate_joint_limits,
    zone_ramp,
)


def validate_wall_field(x, gamma, l=None, d_min=None) -> None:
    """Check wall field parameters; raise ValueError naming the first bad one.

    Allowed: ``x`` (activation distance, m) finite and > 0; ``gamma`` (potential
    exponent) finite and > 0; ``l`` (wall stiffness, N/m) finite and >= 0;
    ``d_min`` (saturation distance, m) in (0, x).  Arrays are checked
    elementwise.
    """
    xa = _values("x", x, "activation distance")
    _require(np.isfinite(xa) & (xa > 0), "x", "activation distance", "finite and > 0 m", xa)
    ga = _values("gamma", gamma, "potential exponent")
    _require(np.isfinite(ga) & (ga > 0), "gamma", "potential exponent", "finite and > 0", ga)
    if l is not None:
        la = _values("l", l, "wall stiffness")
        _require(np.isfinite(la) & (la >= 0), "l", "wall stiffness", "finite and >= 0 N/m", la)
    if d_min is not None:
        da = _values("d_min", d_min, "saturation distance")
        _require(
            (da > 0) & (da < xa), "d_min", "saturation distance", lambda: f"in (0, x) with x = {_show(xa)} m", da
        )


def _check_damping(name: str, c) -> None:
    ca = _values(name, c, "zone damping coefficient")
    _require(np.isfinite(ca) & (ca >= 0), name, "zone damping coefficient", "finite and >= 0", ca)


def _check_stiffness_matrix(L) -> np.ndarray:
    La = _values("L", L, "wall stiffness matrix")
    if La.shape[-2:] != (3, 3):
        raise ValueError(f"L (wall stiffness matrix) must be 3x3, got shape {La.shape}")
    _require(np.isfinite(La), "L", "wall stiffness matrix", "finite", La)
    _require(
        np.allclose(La, np.swapaxes(La, -1, -2), rtol=1e-9, atol=1e-9), "L", "wall stiffness matrix", "symmetric", La
    )
    lowest = np.linalg.eigvalsh(La).min()
    if lowest < -1e-9 * max(1.0, float(np.abs(La).max())):
        raise ValueError(
            f"L (wall stiffness matrix) must be positive semi-definite, got smallest eigenvalue {lowest:.6g}"
        )
    return La



# Kernels (no checks).  d_eff is already clipped into [d_min, x].


def _sigma_in_zone(d_eff, x, gamma):
    return (1.0 / d_eff - 1.0 / x) ** gamma / gamma


def _wall_force_magnitude(d, x, gamma, l, d_min):
    d_eff = np.clip(d, d_min, x)
    return l * d_eff * _sigma_in_zone(d_eff, x, gamma)


def _wall_wrench(d, u_W, R_WC, R_WE, L, x, gamma, d_min):
    d_eff = np.clip(d, d_min, x)
    sig = _sigma_in_zone(d_eff, x, gamma)
    p = d_eff[..., None] * u_W  # saturated offset from the nearest wall point, in W
    L_WC = R_WC @ L @ np.swapaxes(R_WC, -1, -2)
    L_WE = R_WE @ L @ np.swapaxes(R_WE, -1, -2)
    Lp_E = (L_WE @ p[..., None])[..., 0]
    f_W = 0.5 * sig[..., None] * ((L_WC @ p[..., None])[..., 0] + Lp_E)
    m_W = -0.5 * sig[..., None] * np.cross(p, Lp_E)
    return m_W, f_W


def _joint_limit_torque(q, q_lower, q_upper, qa_l, qa_u, omega, dq_min):
    # np.minimum(np.maximum(.)) is np.clip, value for value, at a third of the cost on small arrays.
    dl = np.minimum(np.maximum(q - q_lower, dq_min), qa_l)
    du = np.minimum(np.maximum(q_upper - q, dq_min), qa_u)
    return omega / dl**2 * (1.0 / dl - 1.0 / qa_l) - omega / du**2 * (1.0 / du - 1.0 / qa_u)


def _wall_zone_damping_force(d, u, v_p, x, c_wall):
    vu = np.sum(v_p * u, axis=-1)
    return np.where(vu < 0.0, -c_wall * zone_ramp(d, x) * vu, 0.0)[..., None] * u



# Walls


def sigma(d, x, gamma, d_min=None) -> np.ndarray:
    """Potential scale of eq. 19: ``(1/gamma) (1/d - 1/x)^gamma`` for ``d <= x``, else 0.

    Args:
        d: signed distances to the wall, any shape, m.
        x: activation distance, m (> 0).
        gamma: potential exponent (> 0).
        d_min: if given, ``d`` is first clipped to ``[d_min, x]`` (the saturated
            field); if None, eq. 19 as written, which is ``inf`` for ``d <= 0``.

    Returns:
        sigma, same shape as ``d``, 1/m^gamma; exactly 0 for ``d >= x``.
    """
    validate_wall_field(x, gamma, d_min=d_min)
    d = np.asarray(d, dtype=float)
    if d_min is not None:
        return _sigma_in_zone(np.clip(d, d_min, x), x, gamma)
    d_pos = np.where(d > 0.0, np.minimum(d, x), x)
    s = _sigma_in_zone(d_pos, x, gamma)
    s = np.where(d <= 0.0, np.inf, s)
    return np.where(np.isnan(d), np.nan, s)


def wall_force_magnitude(d, x, gamma, l, d_min=1e-3) -> np.ndarray:
    """Magnitude of the isotropic repelling force ``sigma(d) l d``, saturated below ``d_min``.

    Args:
        d: signed distances, any shape, m.
        x: activation distance, m; gamma: exponent; l: wall stiffness
            (``L = l I``), N/m; d_min: saturation distance in (0, x), m.

    Returns:
        Force magnitudes >= 0, same shape as ``d``, N: 0 for ``d >= x``, the value
        at ``d_min`` for ``d <= d_min`` (including behind the wall, ``d < 0``).
        The force on the point is ``magnitude * u``.
    """
    validate_wall_field(x, gamma, l, d_min)
    return _wall_force_magnitude(np.asarray(d, dtype=float), x, gamma, l, d_min)


def wall_force(d, u, x, gamma, l, d_min=1e-3) -> np.ndarray:
    """Isotropic repelling force ``wall_force_magnitude(d) * u``, shape of ``u`` (..., 3), N, in W."""
    return wall_force_magnitude(d, x, gamma, l, d_min)[..., None] * np.asarray(u, dtype=float)


def wall_repelling_wrench(d, u_W, R_WC, R_WE, L, x, gamma, d_min=1e-3) -> tuple[np.ndarray, np.ndarray]:
    """Repelling wrench of eqs. 17-18 on a point, for any symmetric stiffness L.

    The spatial spring of eqs. 4-6 (translation only, co-stiffness
    ``sigma G(L)``) between the point's frame E and a frame at its nearest wall
    point with the wall's orientation C, with the sign that pushes away.  Its
    spring energy is ``U_L = 1/4 p_C^T L p_C + 1/4 p_E^T L p_E`` (``p`` the offset
    from the wall point to the point, in C and in E coordinates), and the
    wrench is ``sigma`` times the derivative of ``U_L`` along E's body twist
    (i.e. minus the attracting spring).  In W, about the point:

        f_W = sigma/2 (L_WC + L_WE) p_W,    m_W = -sigma/2 p_W x (L_WE p_W)

    with ``L_WC = R_WC L R_WC^T`` and ``L_WE = R_WE L R_WE^T``.  Saturation: ``p_W`` is
    ``clip(d, d_min, x) u_W``, so the wrench is 0 beyond ``x`` and held at its
    ``d_min`` value (pushing to the allowed side) below ``d_min`` and behind the
    wall.  For ``L = l I`` this is the force ``wall_force`` and no moment.

    Args:
        d: signed distances, shape S (e.g. (N,) or (N, W)), m.
        u_W: directions, shape S + (3,).
        R_WC: wall orientations, broadcastable to S + (3, 3) (e.g. (W, 3, 3)).
        R_WE: orientations of the points' frames (the link frames), broadcastable
            to S + (3, 3) (e.g. (N, 1, 3, 3)).
        L: symmetric positive semi-definite stiffness, (3, 3), N/m.
        x, gamma, d_min: as for ``wall_force_magnitude``.

    Returns:
        ``(m_W, f_W)``, each of shape S + (3,): moment (N m) and force (N) in W.
    """
    validate_wall_field(x, gamma, d_min=d_min)
    L = _check_stiffness_matrix(L)
    d = np.asarray(d, dtype=float)
    u_W = np.asarray(u_W, dtype=float)
    return _wall_wrench(d, u_W, np.asarray(R_WC, float), np.asarray(R_WE, float), L, x, gamma, d_min)


def wall_zone_damping_force(d, u, v_p, x, c_wall) -> np.ndarray:
    """Zone damping of a wall: ``-c_wall w(d) (v_p . u) u`` inside the zone, moving in.

    Active where ``d < x`` (including behind the wall) and ``v_p . u < 0``, with
    the weight ``w = zone_ramp(d, x)`` (0 at ``x``, 1 at and below ``x / 2``);
    else 0.

    Args:
        d: signed distances, shape S, m.
        u: directions, shape S + (3,).
        v_p: velocities of the points in W, broadcastable to S + (3,), m/s
            (for S = (N, W) pass ``v_p[:, None, :]``).
        x: activation distance, m.
        c_wall: damping coefficient >= 0, N s/m (400 in the prototype).

    Returns:
        Force, shape S + (3,), N, in W; its power ``force . v_p`` is never positive.
    """
    validate_wall_field(x, 1.0)
    _check_damping("c_wall", c_wall)
    return _wall_zone_damping_force(
        np.asarray(d, dtype=float), np.asarray(u, dtype=float), np.asarray(v_p, dtype=float), x, c_wall
    )


@dataclass(frozen=True)
class WallFieldParameters:
    """Parameters of the wall field, checked once (Table I defaults).

    The isotropic case ``L = l I`` of the scenarios.  Methods skip the checks.
    """

    l: float = 10.0  # wall spring stiffness, L = l I, N/m
    x: float = 0.05  # activation distance, m
    gamma: float = 2.0  # potential exponent of eq. 19
    d_min: float = 1e-3  # saturation distance, m: the force is held below it

    def __post_init__(self):
        validate_wall_field(self.x, self.gamma, self.l, self.d_min)
        for name in ("l", "x", "gamma", "d_min"):
            object.__setattr__(self, name, float(getattr(self, name)))

    def sigma(self, d) -> np.ndarray:
        """Saturated eq. 19, ``sigma(clip(d, d_min, x))``, same shape as ``d``."""
        return _sigma_in_zone(np.clip(np.asarray(d, dtype=float), self.d_min, self.x), self.x, self.gamma)

    def force_magnitude(self, d) -> np.ndarray:
        """``wall_force_magnitude`` with these parameters, N."""
        return _wall_force_magnitude(np.asarray(d, dtype=float), self.x, self.gamma, self.l, self.d_min)

    def force(self, d, u) -> np.ndarray:
        """``wall_force`` with these parameters: shape of ``u`` (..., 3), N, in W."""
        return self.force_magnitude(d)[..., None] * np.asarray(u, dtype=float)

    def zone_damping_force(self, d, u, v_p, c_wall: float) -> np.ndarray:
        """``wall_zone_damping_force`` with this activation distance (c_wall not re-checked)."""
        return _wall_zone_damping_force(
            np.asarray(d, dtype=float), np.asarray(u, dtype=float), np.asarray(v_p, dtype=float), self.x, c_wall
        )


# Joint limits


def joint_limit_torque(
    q, q_lower, q_upper, q_activation, omega, dq_min=1e-3, *, q_activation_upper=None
) -> np.ndarray:
    """Joint-limit avoidance torque of eqs. 23-24, saturated, for all joints at once.

    ``dl = q - q_lower``, ``du = q_upper - q`` (eq. 24); the torque is
    ``Omega / dl^2 (1/dl - 1/qJ_lower)`` (>= 0, away from the lower limit) for
    ``dl <= qJ_lower`` plus ``-Omega / du^2 (1/du - 1/qJ_upper)`` (<= 0) for
    ``du <= qJ_upper``.  If both zones overlap the two add (each limit is its own
    potential; eq. 23's case split is silent on it).  Below ``dq_min`` and beyond
    a limit the torque is held at its ``dq_min`` value.

    Args:
        q: joint positions, shape (n,) (or any shape broadcasting with the limits), rad.
        q_lower, q_upper: controller joint limits, rad (+-inf: no limit).
        q_activation: activation distance qJ, rad, scalar or per joint; used for
            the lower limit, and for the upper one unless ``q_activation_upper``
            is given.
        omega: gain Omega, N m rad^2 (Table I: 0.025).
        dq_min: saturation distance, rad.
        q_activation_upper: activation distance at the upper limits, if different.

    Returns:
        Torques, shape of ``q``, N m.
    """
    qa_u = q_activation if q_activation_upper is None else q_activation_upper
    validate_joint_limits(q_lower, q_upper, q_activation, qa_u, omega, dq_min)
    return _joint_limit_torque(np.asarray(q, dtype=float), q_lower, q_upper, q_activation, qa_u, omega, dq_min)


def joint_zone_damping_torque(
    q, qdot, q_lower, q_upper, q_activation, c_joint, *, q_activation_upper=None
) -> np.ndarray:
    """Zone damping at the joint limits: ``-c_joint w qdot_i`` or 0.

    Active on joint i when it is within ``q_activation`` of its lower limit (or
    beyond it) and ``qdot_i < 0``, or within ``q_activation_upper`` of its upper
    limit (or beyond it) and ``qdot_i > 0``; ``w = zone_ramp(distance, q_activation)``
    fades it in across the outer half of the zone (0 at its edge, 1 from half way in).

    Args:
        q, qdot: joint positions (rad) and velocities (rad/s), shape (n,).
        q_lower, q_upper, q_activation, q_activation_upper: as for ``joint_limit_torque``.
        c_joint: damping coefficient >= 0, N m s/rad.

    Returns:
        Torques, shape (n,), N m; ``torque . qdot <= 0``.
    """
    qa_u = q_activation if q_activation_upper is None else q_activation_upper
    validate_joint_limits(q_lower, q_upper, q_activation, qa_u)
    _check_damping("c_joint", c_joint)
    return _joint_zone_damping_torque(
        np.asarray(q, dtype=float), np.asarray(qdot, dtype=float), q_lower, q_upper, q_activation, qa_u, c_joint
    )
