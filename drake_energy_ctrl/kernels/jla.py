"""The joint-limit field of eqs. (23)-(24) for one tick, compiled with numba: torque, distance, potential.

The same formulas as ``constraints.JointLimitParameters`` (``torque``,
``distance``, ``potential``) and ``zone_damping_torque``, written as one loop
over the joints instead of some ten numpy calls on 7-element arrays (each
call costs more than its arithmetic).  For each joint, ``dl = q - q_lower``,
``du = q_upper - q``, both held in ``[dq_min, qJ]``::

    tau = Omega / dl^2 (1/dl - 1/qJ_lower) - Omega / du^2 (1/du - 1/qJ_upper)
          [- c_joint w qdot, inside a zone moving towards its limit]
    V   = (Omega / 2) (1/d - 1/qJ)^2 per limit, linear below dq_min

A NaN joint state gives NaN (the comparisons are written so that NaN passes
through, as numpy's minimum and maximum let it), so ``TorqueSum`` still sees
the fault.  ``@njit(cache=True)``: compiled once per machine into numba's
cache beside this file (about 2 s the first time), loaded in milliseconds after.
``tests/test_joint_limit_field.py`` checks every function against the numpy
forms at random states.
"""

from __future__ import annotations

import numpy as np
from drake_energy_ctrl.kernels.jit import njit


@njit
def _held(d, low, high):
    """``min(max(d, low), high)`` that keeps a NaN."""
    if d < low:
        d = low
    if d > high:
        d = high
    return d


@njit
def _ramp(d, x):
    """``constraints.potential.zone_ramp`` for one distance."""
    s = 2.0 * (x - d) / x
    s = _held(s, 0.0, 1.0)
    return s * s * (3.0 - 2.0 * s)


@njit
def torque(q, v, q_lower, q_upper, qa_lower, qa_upper, inv_qa_lower, inv_qa_upper, omega, dq_min, c_joint):
    """tau_JLA (n,), N m, plus zone damping when ``c_joint`` > 0 (``joint_limit_field_torque``)."""
    n = q.shape[0]
    out = np.empty(n)
    for i in range(n):
        dl = _held(q[i] - q_lower[i], dq_min, qa_lower[i])
        du = _held(q_upper[i] - q[i], dq_min, qa_upper[i])
        tau = omega / (dl * dl) * (1.0 / dl - inv_qa_lower[i]) - omega / (du * du) * (1.0 / du - inv_qa_upper[i])
        if c_joint > 0.0:
            w_lower = _ramp(q[i] - q_lower[i], qa_lower[i]) if v[i] < 0.0 else 0.0
            w_upper = _ramp(q_upper[i] - q[i], qa_upper[i]) if v[i] > 0.0 else 0.0
            tau = tau + -c_joint * (w_lower + w_upper) * v[i]
        out[i] = tau
    return out


@njit
def distance(q, q_lower, q_upper):
    """``min(q - q_lower, q_upper - q)`` (n,), rad, negative beyond a limit."""
    n = q.shape[0]
    out = np.empty(n)
    for i in range(n):
        a = q[i] - q_lower[i]
        b = q_upper[i] - q[i]
        out[i] = a if a < b else b
    return out


@njit
def _limit_potential(d, inv_qa, omega, dq_min, tau_min):
    v = 1.0 / _held(d, dq_min, 1.0 / inv_qa) - inv_qa
    v = 0.5 * omega * (v * v)
    return v + tau_min * (dq_min - d if dq_min - d > 0.0 else 0.0)


@njit
def potential(q, q_lower, q_upper, inv_qa_lower, inv_qa_upper, omega, dq_min):
    """V_jla, the field's energy summed over joints and both limits, J (``JointLimitParameters.potential``)."""
    total = 0.0
    for i in range(q.shape[0]):
        tau_lower = omega / (dq_min * dq_min) * (1.0 / dq_min - inv_qa_lower[i])
        tau_upper = omega / (dq_min * dq_min) * (1.0 / dq_min - inv_qa_upper[i])
        total += _limit_potential(q[i] - q_lower[i], inv_qa_lower[i], omega, dq_min, tau_lower) + _limit_potential(
            q_upper[i] - q[i], inv_qa_upper[i], omega, dq_min, tau_upper
        )
    return total


@njit
def _smoothstep(x):
    x = _held(x, 0.0, 1.0)
    return x * x * (3.0 - 2.0 * x)


@njit
def brake_size(T, s, budget, onset):
    """A speed-aware brake's size at kinetic energy T (J) with s left to go and a budget (the joint-limit
    brake: rad and N m; the wall brake of ``kernels/walls.py``: m and N): ``budget r w(r)``, ``r = T / (budget s)``."""
    if not T > 0.0:
        return 0.0
    if not s > 0.0:
        return np.inf  # at or past dq_min moving towards the limit: the whole effort (the caller clips)
    r = T / (budget * s)
    return budget * r * _smoothstep((r - onset) / (1.0 - onset))


@njit
def braking(q, v, inv_m, q_lower, q_upper, dq_min, effort, share, onset):
    """The speed-aware joint-limit brake (n,), N m (``terms/joint_limit_field.py`` says why and how).

    For joint i moving towards a limit with s = distance - dq_min left to go and the joint's
    kinetic energy T_i = qdot_i^2 / (2 (M^-1)_ii): r = T_i / (share effort_i s), the fraction of
    what a torque ``share effort_i`` can absorb over s; the brake is ``share effort_i r w(r)`` against
    the motion (w rises smoothly from 0 at r = onset to 1 at r = 1), at most ``effort_i``.  At
    r = 1 it decelerates the joint by exactly what stops it at dq_min, so r cannot pass 1.
    """
    n = q.shape[0]
    out = np.zeros(n)
    for i in range(n):
        vi = v[i]
        if vi == 0.0:
            continue
        T = 0.5 * vi * vi / inv_m[i]
        budget = share * effort[i]
        if vi < 0.0:
            s = q[i] - q_lower[i] - dq_min
            tau = brake_size(T, s, budget, onset)
            out[i] = tau if tau < effort[i] else effort[i]
        else:
            s = q_upper[i] - q[i] - dq_min
            tau = brake_size(T, s, budget, onset)
            out[i] = -(tau if tau < effort[i] else effort[i])
        if vi != vi or inv_m[i] != inv_m[i]:
            out[i] = np.nan
    return out
