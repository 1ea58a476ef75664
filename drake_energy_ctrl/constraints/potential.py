"""Kernels of the wall field (eqs. 19-20) and the joint-limit field (eqs. 23-24), and zone damping.

Pure numpy, vectorised, no parameter checks on the hot path:

- ``wall_field``: sigma and the isotropic force magnitude ``sigma(d) l d`` on
  given signed distances (``terms.wall_fields.WallFields`` calls it each tick);
- ``JointLimitParameters``: the controller's joint limits, checked once at
  construction; ``torque`` is eq. (23) for all joints at once;
- ``zone_ramp`` and the zone damping at the joint limits;
- ``wall_potential`` and ``joint_limit_potential``: the potentials whose
  negative gradients are those forces and torques, in closed form (the energy
  the fields store, ``terms.field_energy``).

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


#: Terms of each series in :func:`_field_integral` (non-integer gamma); the ratio of successive terms is at
#: most 1/2 once k exceeds ``|gamma| + 1``, so the tail after them is below 2^-(terms - gamma - 2) of the largest term.
SERIES_TERMS = 64


def _binomials(a: float, terms: int) -> np.ndarray:
    """Generalised binomial coefficients C(a, k) for k = 0 .. terms-1."""
    c = np.ones(terms)
    for k in range(1, terms):
        c[k] = c[k - 1] * (a - (k - 1)) / k
    return c


def _field_integral(t0, gamma: float) -> np.ndarray:
    """``G(t0) = integral from t0 to 1 of t^(1-gamma) (1-t)^gamma dt`` for ``t0`` in (0, 1] (an incomplete beta).

    Near the activation distance (t0 >= 1/2), every gamma: the expansion of
    t^(1-gamma) in s = 1 - t0, integrated term by term,
    ``sum_k C(1-gamma, k) (-1)^k s^(gamma+k+1) / (gamma+k+1)`` (ratio <= 1/2).
    Closer in (t0 < 1/2), ``G(1/2)`` plus the integral from t0 to 1/2 of the
    expansion of (1-t)^gamma in t, ``sum_k C(gamma, k) (-1)^k ((1/2)^p - t0^p) / p``
    with p = k + 2 - gamma: for integer gamma = m a finite, elementary sum (the
    term p = 0, k = m - 2, is ``ln(1/2) - ln t0``), for other gamma a
    convergent series (ratio <= 1/2), since the incomplete beta function has
    no elementary form then.  Each series has :data:`SERIES_TERMS` terms: the
    truncation error is below 2^-(SERIES_TERMS - gamma - 2) times the largest
    term (under 1e-15 relative for gamma <= 10).  The elementary sum is not used
    for t0 >= 1/2: there G falls like s^(gamma+1) while its terms stay of order
    C(m, k), and it would lose every digit (``tests/test_field_energy.py``
    checks both halves against quadrature).
    """
    t0 = np.asarray(t0, dtype=float)
    k = np.arange(SERIES_TERMS, dtype=float)
    sign = (-1.0) ** k
    e = gamma + k + 1.0  # exponents of s = 1 - t0
    upper_c = _binomials(1.0 - gamma, SERIES_TERMS) * sign / e

    def upper(s):
        return np.sum(upper_c[:, None] * np.power.outer(s, e).T, axis=0)

    flat = t0.reshape(-1)
    out = np.empty_like(flat)
    hi = flat >= 0.5
    out[hi] = upper(1.0 - flat[hi])
    lo = ~hi
    if np.any(lo):
        t = flat[lo]
        total = np.full(t.shape, upper(np.array([0.5]))[0])
        m = round(gamma)
        if abs(gamma - m) < 1e-12:
            c = _binomials(float(m), m + 1)
            for j in range(m + 1):
                p = j + 2 - m
                part = np.log(0.5) - np.log(t) if p == 0 else (0.5**p - t**p) / p
                total += c[j] * (-1.0) ** j * part
        else:
            p = k + 2.0 - gamma
            lower_c = _binomials(gamma, SERIES_TERMS) * sign / p
            total += np.sum(lower_c[:, None] * (0.5 ** p[:, None] - np.power.outer(t, p).T), axis=0)
        out[lo] = total
    return out.reshape(t0.shape)


def wall_potential(d, x, l, gamma: float, d_min: float, mask=None):
    """Potential of the wall field at signed distances ``d``, J: the work of the force from ``d`` out to ``x``.

    ``V(d) = integral from d to x of sigma(s) l s ds``, so that ``-dV/dd`` is
    the force magnitude of eq. 20 and ``V(x) = 0``.  With ``t = s / x`` the force
    is ``(l / gamma) x^(1-gamma) t^(1-gamma) (1-t)^gamma``, so for ``d_min <= d <= x``::

        V(d) = (l / gamma) x^(2 - gamma) G(d / x)         (G: :func:`_field_integral`)

    and for gamma = 2, ``V = (l/2) (ln(x/d) - 2 (1 - d/x) + (1 - d^2/x^2) / 2)``.
    0 for ``d >= x``.  Below ``d_min`` (and behind the wall) the force is held at
    its ``d_min`` value ``f_min``, so V continues linearly:
    ``V(d) = V(d_min) + f_min (d_min - d)``, continuous with a continuous slope.

    Args:
        d: signed distances, any shape (points x walls), m.
        x, l: activation distance (m) and stiffness (N/m), broadcasting against ``d``.
        gamma, d_min: eq. 19's exponent and the saturation distance, m.
        mask: bool like ``d``, False where the wall does not act (V = 0 there); None: all act.

    Returns:
        V with the shape of ``d`` (a float for a scalar ``d``), J.
    """
    d = np.asarray(d, dtype=float)
    x = np.asarray(x, dtype=float)
    l = np.asarray(l, dtype=float)
    d_eff = np.minimum(np.maximum(d, d_min), x)
    v = l / gamma * x ** (2.0 - gamma) * _field_integral(d_eff / x, gamma)
    f_min = l * d_min * (1.0 / d_min - 1.0 / x) ** gamma / gamma
    v = v + f_min * np.maximum(d_min - d, 0.0)
    if mask is not None:
        v = np.where(mask, v, 0.0)
    return float(v) if v.ndim == 0 else v


def joint_limit_potential(d, q_activation, omega, dq_min):
    """Potential of eq. 23's field at distances ``d`` from a limit (rad), J.

    ``V(d) = integral from d to qJ of Omega / s^2 (1/s - 1/qJ) ds = (Omega / 2) (1/d - 1/qJ)^2``
    for ``dq_min <= d <= qJ``, 0 for ``d >= qJ``; below ``dq_min`` (and beyond the
    limit) the torque is held at its ``dq_min`` value ``tau_min`` and V continues
    linearly, ``V(dq_min) + tau_min (dq_min - d)``.  ``-dV/dd`` is eq. 23's torque
    magnitude, so ``-dV/dq`` is the torque of :meth:`JointLimitParameters.torque`.
    """
    d = np.asarray(d, dtype=float)
    inv_qa = 1.0 / np.asarray(q_activation, dtype=float)
    d_eff = np.minimum(np.maximum(d, dq_min), 1.0 / inv_qa)
    v = 0.5 * omega * (1.0 / d_eff - inv_qa) ** 2
    tau_min = omega / dq_min**2 * (1.0 / dq_min - inv_qa)
    return v + tau_min * np.maximum(dq_min - d, 0.0)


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
        d = np.minimum(np.maximum(self._sign2 * np.concatenate((q, q)) - self._offset2, self.dq_min), self._activation2)
        t = self.omega / d**2 * (1.0 / d - self._inv_activation2)
        n = q.shape[0]
        return t[:n] - t[n:]

    def potential(self, q) -> np.ndarray:
        """Potential of the field per joint, both limits, shape (n,), J (:func:`joint_limit_potential`).

        ``-dV/dq_i`` is ``torque(q)[i]``; 0 outside both zones and for ``omega = 0``.
        """
        q = np.asarray(q, dtype=float)
        v = joint_limit_potential(
            self._sign2 * np.concatenate((q, q)) - self._offset2, self._activation2, self.omega, self.dq_min
        )
        n = q.shape[0]
        return v[:n] + v[n:]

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
