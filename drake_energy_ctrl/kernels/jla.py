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
        total += (_limit_potential(q[i] - q_lower[i], inv_qa_lower[i], omega, dq_min, tau_lower)
                  + _limit_potential(q_upper[i] - q[i], inv_qa_upper[i], omega, dq_min, tau_upper))
    return total
