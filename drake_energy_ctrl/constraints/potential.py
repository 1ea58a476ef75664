"""Kernels of the wall field (eqs. 19-20) and the joint-limit field (eqs. 23-24), and zone damping.

Pure numpy, vectorised, no parameter checks on the hot path:

- ``wall_field``: sigma and the isotropic force magnitude ``sigma(d) l d`` on
  given signed distances (``terms.wall_fields.WallFields`` calls it each tick);
- ``JointLimitParameters``: the controller's joint limits, checked once at
  construction; ``torque`` is eq. (23) for all joints at once;
- ``zone_ramp`` and the zone damping at the joint limits.

Saturation.  Eq. 19 and eq. 23 blow up at the wall and the limit.  Below
``d_min`` (``dq_min``), and behind the wall (beyond the limit), the force
(torque) is held at its value at ``d_min``: the field keeps pushing towards the
allowed side with a finite force, never drops to zero at the surface, never
flips sign and never divides by zero.  Implemented by evaluating the formulas
at ``clip(d, d_min, x)``, which also makes them exactly 0 at and beyond the
activation distance ``x``.

For ``gamma >= 1`` the wall force magnitude ``sigma(d) l d`` falls monotonically
from the wall to ``x``.  For ``0 < gamma < 1`` it rises from the wall to a peak at
``d = (1 - gamma) x`` first (so it is weakest right at the surface); such gammas
are accepted, as eq. 19 allows them, but are a poor choice for a wall.

Zone damping (not in the paper, off by default) is a dissipative option:
inside an activation zone and moving towards the wall (or limit), a damping
force ``-c w(d) (v . u) u`` (torque ``-c w(d) qdot``), where the ramp
``w = zone_ramp(d, x)`` rises smoothly (C1) from 0 at the activation distance
``x`` to 1 at ``x / 2`` and stays 1 closer in and behind the wall: the damping
fades in across the outer half of the zone instead of switching on as a step
at its edge, and has its full strength where the robot comes to rest.  Its power
is ``-c w (v . u)^2 <= 0``, so it only removes energy.

The same formulas, written out with their checks (and the anisotropic wrench of
eqs. 17-18), are the test oracles in ``tests/field_formulas.py``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

# --------------------------------------------------------------------------
# Parameter checks: the one place where ranges are enforced.
# --------------------------------------------------------------------------


def _values(name: str, value, what: str) -> np.ndarray:
    try:
        a = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{name} ({what}) must be a number or an array of numbers, got {value!r}") from None
    return a


def _show(a: np.ndarray) -> str:
    if a.ndim == 0:
        return repr(float(a))
    return np.array2string(a, precision=6, separator=", ").replace("\n", "")


def _require(ok, name: str, what: str, allowed, a: np.ndarray) -> None:
    """Raise unless ``ok`` everywhere; ``allowed`` is a string or a callable making one (formatted lazily)."""
    if not np.all(ok):
        allowed = allowed() if callable(allowed) else allowed
        raise ValueError(f"{name} ({what}) must be {allowed}, got {_show(a)}")


def validate_joint_limits(q_lower, q_upper, q_activation_lower, q_activation_upper, omega=None, dq_min=None):
    """Check joint-limit parameters; raise ValueError naming the first bad one.

    Allowed: ``q_lower < q_upper`` elementwise (rad, not NaN; +-inf means no
    limit); activation distances finite and > 0 rad; ``omega`` (gain, N m rad^2)
    finite and >= 0; ``dq_min`` (saturation distance, rad) in (0, activation
    distance) on both sides.
    """
    lo = _values("q_lower", q_lower, "lower joint limit")
    hi = _values("q_upper", q_upper, "upper joint limit")
    _require(~np.isnan(lo), "q_lower", "lower joint limit", "numbers (rad)", lo)
    _require(~np.isnan(hi), "q_upper", "upper joint limit", "numbers (rad)", hi)
    try:
        ok = lo < hi
    except ValueError:
        raise ValueError(f"q_lower and q_upper must have the same shape, got {lo.shape} and {hi.shape}") from None
    _require(ok, "q_upper", "upper joint limit", lambda: f"> q_lower = {_show(lo)} rad", hi)
    qa_l = _values("q_activation_lower", q_activation_lower, "lower activation distance")
    _require(
        np.isfinite(qa_l) & (qa_l > 0), "q_activation_lower", "lower activation distance", "finite and > 0 rad", qa_l
    )
    qa_u = _values("q_activation_upper", q_activation_upper, "upper activation distance")
    _require(
        np.isfinite(qa_u) & (qa_u > 0), "q_activation_upper", "upper activation distance", "finite and > 0 rad", qa_u
    )
    if omega is not None:
        om = _values("omega", omega, "joint-limit gain")
        _require(np.isfinite(om) & (om >= 0), "omega", "joint-limit gain", "finite and >= 0 N m rad^2", om)
    if dq_min is not None:
        dq = _values("dq_min", dq_min, "saturation distance")
        _require(
            (dq > 0) & (dq < np.minimum(qa_l, qa_u)),
            "dq_min",
            "saturation distance",
            "in (0, activation distance) rad",
            dq,
        )


# --------------------------------------------------------------------------
# Kernels (no checks).  d_eff is already clipped into [d_min, x].
# --------------------------------------------------------------------------


def zone_ramp(d, x):
    """Weight of zone damping at distance ``d``: smoothstep from 0 at ``d >= x`` to 1 at ``d <= x / 2``.

    ``w = s^2 (3 - 2 s)`` with ``s = clip(2 (x - d) / x, 0, 1)``: continuous with a
    continuous slope (at most 3 / x), so zone damping rises smoothly across the
    outer half of the zone.
    """
    s = np.minimum(np.maximum(2.0 * (x - d) / x, 0.0), 1.0)
    return s * s * (3.0 - 2.0 * s)


def _joint_zone_damping_torque(q, qdot, q_lower, q_upper, qa_l, qa_u, c_joint):
    w_lower = np.where(qdot < 0.0, zone_ramp(q - q_lower, qa_l), 0.0)
    w_upper = np.where(qdot > 0.0, zone_ramp(q_upper - q, qa_u), 0.0)
    return -c_joint * (w_lower + w_upper) * qdot


def wall_field(d, x, inv_x, l, gamma: float, d_min: float, mask=None):
    """sigma (eq. 19) and the force magnitude ``sigma l d`` (eq. 20, ``L = l I``) on signed distances ``d``, saturated.

    Args:
        d: signed distances, any shape (walls x points in the control loop), m.
        x, inv_x, l: activation distance (m), its inverse and the wall stiffness
            (N/m), broadcasting against ``d`` (e.g. (W, 1)).
        gamma: exponent of eq. 19; d_min: saturation distance, m.
        mask: bool array like ``d``, False where the wall does not act; None: all act.

    Returns:
        ``(sigma, magnitude)``, shape of ``d``: 1/m^gamma and N; both exactly 0
        for ``d >= x`` and held at their ``d_min`` values below ``d_min``.
    """
    d_eff = np.minimum(np.maximum(d, d_min), x)
    sig = (1.0 / d_eff - inv_x) ** gamma / gamma
    if mask is not None:
        sig *= mask
    return sig, l * d_eff * sig


def wall_potential(d, x: float, l: float, gamma: float, d_min: float, samples: int = 4001) -> float:
    """Energy a wall's field releases pushing a point from distance ``d`` (m, > 0) out to ``x``, J.

    The work of the force magnitude of :func:`wall_field` from ``d`` to the
    activation distance (0 for ``d >= x``), by the trapezoidal rule on a grid
    that is geometric in the distance (fine where the force is steep); the
    saturated force below ``d_min`` is constant.  A start pose this close to a
    wall hands the field this much energy at once, outside the energy bound.
    """
    d = float(d)
    if d >= x:
        return 0.0
    s = np.geomspace(max(d, d_min), x, samples)
    _, f = wall_field(s, x, 1.0 / x, l, gamma, d_min)
    saturated = f[0] * max(0.0, d_min - d)
    return float(np.sum(0.5 * (f[1:] + f[:-1]) * np.diff(s))) + saturated


# --------------------------------------------------------------------------
# Joint limits
# --------------------------------------------------------------------------


def joint_limit_distance(q, q_lower, q_upper) -> np.ndarray:
    """Signed distance to the nearest limit, ``min(q - q_lower, q_upper - q)``, rad; negative beyond."""
    q = np.asarray(q, dtype=float)
    return np.minimum(q - np.asarray(q_lower, dtype=float), np.asarray(q_upper, dtype=float) - q)


def _readonly(a) -> np.ndarray:
    a = np.array(a, dtype=float)
    a.setflags(write=False)
    return a


@dataclass(frozen=True, eq=False)
class JointLimitParameters:
    """Joint limits of the controller and the avoidance field, checked once.

    All per-joint fields become read-only float arrays of shape (n,); scalars
    are broadcast.  Methods skip the checks.
    """

    q_lower: np.ndarray  # controller's lower limits, rad, shape (n,)
    q_upper: np.ndarray  # controller's upper limits, rad, shape (n,)
    q_activation_lower: np.ndarray = field(default=0.2)  # activation distance at the lower limits, rad
    q_activation_upper: np.ndarray = field(default=0.2)  # activation distance at the upper limits, rad
    omega: float = 0.025  # gain Omega of eq. 23, N m rad^2
    dq_min: float = 1e-3  # saturation distance, rad: the torque is held below it

    def __post_init__(self):
        validate_joint_limits(
            self.q_lower, self.q_upper, self.q_activation_lower, self.q_activation_upper, self.omega, self.dq_min
        )
        lo = np.asarray(self.q_lower, dtype=float)
        if lo.ndim != 1:
            raise ValueError(f"q_lower (lower joint limit) must be one value per joint, shape (n,), got {lo.shape}")
        try:
            arrays = np.broadcast_arrays(
                lo, self.q_upper, np.asarray(self.q_activation_lower, float), np.asarray(self.q_activation_upper, float)
            )
        except ValueError:
            raise ValueError(f"joint limit parameters must all have {lo.shape[0]} values (or be scalars)") from None
        if arrays[0].shape != lo.shape:
            raise ValueError(f"joint limit parameters must all have {lo.shape[0]} values (or be scalars)")
        for name, a in zip(("q_lower", "q_upper", "q_activation_lower", "q_activation_upper"), arrays):
            object.__setattr__(self, name, _readonly(a))
        object.__setattr__(self, "omega", float(self.omega))
        object.__setattr__(self, "dq_min", float(self.dq_min))
        # Both limits as one (2n,) distance d = sign * [q, q] - offset = [q - q_lower, q_upper - q].
        n = lo.shape[0]
        object.__setattr__(self, "_sign2", np.concatenate((np.ones(n), -np.ones(n))))
        object.__setattr__(self, "_offset2", np.concatenate((self.q_lower, -self.q_upper)))
        object.__setattr__(self, "_activation2", np.concatenate((self.q_activation_lower, self.q_activation_upper)))
        object.__setattr__(self, "_inv_activation2", 1.0 / self._activation2)

    @classmethod
    def from_model_limits(cls, q_lower_model, q_upper_model, margin: float = 0.05, **kwargs) -> "JointLimitParameters":
        """Controller limits = the model's joint limits less ``margin`` rad on each side (default 0.05)."""
        m = _values("margin", margin, "joint limit margin")
        _require(np.isfinite(m) & (m >= 0), "margin", "joint limit margin", "finite and >= 0 rad", m)
        lo = np.asarray(q_lower_model, dtype=float) + m
        hi = np.asarray(q_upper_model, dtype=float) - m
        return cls(lo, hi, **kwargs)

    @property
    def num_joints(self) -> int:
        return self.q_lower.shape[0]

    def torque(self, q) -> np.ndarray:
        """Joint-limit avoidance torque of eqs. (23)-(24), saturated, shape (n,), N m.

        ``dl = q - q_lower``, ``du = q_upper - q``; ``Omega / dl^2 (1/dl - 1/qJ_lower)``
        (>= 0, away from the lower limit) for ``dl <= qJ_lower`` plus
        ``-Omega / du^2 (1/du - 1/qJ_upper)`` (<= 0) for ``du <= qJ_upper`` (the two
        add where the zones overlap), held at the ``dq_min`` value below ``dq_min``
        and beyond a limit.  Both limits in one pass over a (2n,) distance.
        """
        q = np.asarray(q, dtype=float)
        d = np.minimum(np.maximum(self._sign2 * np.concatenate((q, q)) - self._offset2, self.dq_min),
                       self._activation2)
        t = self.omega / d**2 * (1.0 / d - self._inv_activation2)
        n = q.shape[0]
        return t[:n] - t[n:]

    def distance(self, q) -> np.ndarray:
        """``joint_limit_distance`` to these limits, shape (n,), rad."""
        return joint_limit_distance(q, self.q_lower, self.q_upper)

    def zone_damping_torque(self, q, qdot, c_joint: float) -> np.ndarray:
        """Zone damping at the limits, ``-c_joint w qdot_i`` or 0, shape (n,), N m (c_joint not re-checked).

        Active on joint i within ``q_activation_lower`` of its lower limit (or
        beyond it) with ``qdot_i < 0``, or within ``q_activation_upper`` of its
        upper limit (or beyond it) with ``qdot_i > 0``; ``w = zone_ramp(distance,
        activation)``.  ``torque . qdot <= 0``.
        """
        return _joint_zone_damping_torque(
            np.asarray(q, dtype=float),
            np.asarray(qdot, dtype=float),
            self.q_lower,
            self.q_upper,
            self.q_activation_lower,
            self.q_activation_upper,
            c_joint,
        )
