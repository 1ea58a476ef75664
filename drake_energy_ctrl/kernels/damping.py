"""The bounded damping injection for one tick, compiled with numba: the cap on beta from M(q) and the period.

A damper ``D`` on inertia ``M``, applied as a zero-order hold of period ``h``,
is stable only while ``h lambda_max(M^-1 D) < 2`` and does not alternate sign
from one tick to the next only while ``h lambda_max(M^-1 D) < 1``.  With
``D = beta B`` that caps the damping injection of eq. (15) at::

    beta_max(q) = kappa / (h lambda_max(M(q)^-1 B))          (kappa < 1)

``lambda_max(M^-1 B)`` is the largest eigenvalue of the symmetric
``S = L^-1 B L^-T`` (``M = L L^T``, Cholesky).  It is computed here by cyclic
Jacobi rotations and returned as ``max diag(S') + ||offdiag(S')||_F`` of the
rotated matrix ``S'``: by Weyl's inequality that is never below the true
largest eigenvalue, so ``beta_max`` is never above the stable cap (it exceeds
the exact value by the Jacobi residual, below 1e-12 relative after the
sweeps).  A matrix ``M`` that is not finite or not positive definite gives NaN,
so the fault reaches ``TorqueSum``.

``@njit(cache=True)`` (``kernels/jit.py``); ``tests/test_power_limiter.py``
checks the eigenvalue against numpy's and the scale against its formula.
"""

from __future__ import annotations

import math

import numpy as np
from drake_energy_ctrl.kernels.jit import njit

#: Below this v^T B v (W) the robot is at rest: beta stays 1 (as ``terms.damping_injector.MIN_DAMPING_POWER``).
MIN_DAMPING_POWER = 1e-12


@njit
def _cholesky(M):
    """Lower-triangular L with L L^T = M; NaN where M is not positive definite or not finite."""
    n = M.shape[0]
    L = np.zeros((n, n))
    for j in range(n):
        s = M[j, j]
        for k in range(j):
            s -= L[j, k] * L[j, k]
        if not s > 0.0:  # also NaN
            L[:, :] = np.nan
            return L
        L[j, j] = math.sqrt(s)
        for i in range(j + 1, n):
            t = M[i, j]
            for k in range(j):
                t -= L[i, k] * L[j, k]
            L[i, j] = t / L[j, j]
    return L


@njit
def _forward(L, X):
    """L^-1 X for lower-triangular L (column by column)."""
    n, m = X.shape
    Y = np.empty((n, m))
    for c in range(m):
        for i in range(n):
            s = X[i, c]
            for k in range(i):
                s -= L[i, k] * Y[k, c]
            Y[i, c] = s / L[i, i]
    return Y


@njit
def symmetric_lambda_max(S, sweeps=12):
    """An upper bound on the largest eigenvalue of symmetric S, tight to the Jacobi residual (see the module)."""
    A = 0.5 * (S + S.T)
    n = A.shape[0]
    for _ in range(sweeps):
        off = 0.0
        for p in range(n):
            for q in range(p + 1, n):
                off += A[p, q] * A[p, q]
        scale = 0.0
        for p in range(n):
            scale += A[p, p] * A[p, p]
        if off <= 1e-30 * scale:
            break
        for p in range(n - 1):
            for q in range(p + 1, n):
                apq = A[p, q]
                if apq == 0.0:
                    continue
                theta = (A[q, q] - A[p, p]) / (2.0 * apq)
                t = (1.0 if theta >= 0.0 else -1.0) / (abs(theta) + math.sqrt(theta * theta + 1.0))
                c = 1.0 / math.sqrt(t * t + 1.0)
                s = t * c
                for k in range(n):  # columns p, q
                    akp, akq = A[k, p], A[k, q]
                    A[k, p] = c * akp - s * akq
                    A[k, q] = s * akp + c * akq
                for k in range(n):  # rows p, q
                    apk, aqk = A[p, k], A[q, k]
                    A[p, k] = c * apk - s * aqk
                    A[q, k] = s * apk + c * aqk
    off = 0.0
    top = -np.inf
    for p in range(n):
        if A[p, p] > top or A[p, p] != A[p, p]:
            top = A[p, p]
        for q in range(n):
            if p != q:
                off += A[p, q] * A[p, q]
    return top + math.sqrt(off)


@njit
def lambda_max(M, B):
    """An upper bound (tight, see the module) on the largest eigenvalue of M^-1 B, 1/s per (N m s/rad)/(kg m^2);
    NaN when M is not finite or not positive definite."""
    L = _cholesky(M)
    if L[0, 0] != L[0, 0]:
        return np.nan
    X = _forward(L, B)  # L^-1 B
    S = _forward(L, X.T.copy())  # L^-1 B^T L^-T = L^-1 B L^-T for symmetric B
    return symmetric_lambda_max(S)


@njit
def bounded_scale(tau_motion, v, B, M, P_max, period, kappa):
    """(beta, P_motion, beta_printed, beta_max, P_excess, B v) of the bounded damping injection.

    ``beta_printed`` is eq. (15).  With ``cap = max(1, beta_max)``, ``s = sqrt(v^T B v)`` and ``s*`` the speed
    along v's direction at which eq. (15) starts (``P_motion = P_max``)::

        beta = min(beta_printed, 1 + (cap - 1) max(0, 1 - s* / s))        (<= cap)

    so the damping force ``beta s`` (in B's metric) grows from the threshold with slope at most ``cap``
    instead of eq. (15)'s ``P_max / s*^2`` (about ``|tau|^2 / P_max``).  ``P_excess`` is the motion power left
    above ``P_max`` with that beta (0 where eq. 15 is applied as printed), W.
    """
    n = v.shape[0]
    Bv = np.empty(n)
    P_spring = 0.0
    P_damp = 0.0
    for i in range(n):
        s = 0.0
        for j in range(n):
            s += B[i, j] * v[j]
        Bv[i] = s
        P_spring += tau_motion[i] * v[i]
        P_damp += v[i] * s
    P_motion = P_spring - P_damp
    beta_max = kappa / (period * lambda_max(M, B))
    beta_printed = 1.0
    if P_motion > P_max and P_damp >= MIN_DAMPING_POWER:
        beta_printed = (P_spring - P_max) / P_damp
    elif P_motion != P_motion:  # a NaN torque or velocity stays NaN, as eq. (15) gives it
        beta_printed = np.nan
    if beta_max != beta_max or beta_printed != beta_printed:  # M or the inputs not usable: the fault must show
        return np.nan, P_motion, beta_printed, beta_max, np.nan, Bv
    cap = beta_max if beta_max > 1.0 else 1.0
    beta = beta_printed
    if beta_printed > 1.0:
        # The ramp: along the velocity's direction, with s = sqrt(v^T B v) and tau_w = tau.v / s, the
        # damping force beta s rises from s at the threshold speed s* (the smaller root of
        # s^2 - tau_w s + P_max = 0, where eq. 15 starts) with slope cap: beta s <= s + (cap - 1)(s - s*).
        s = math.sqrt(P_damp)
        tau_w = P_spring / s
        disc = tau_w * tau_w - 4.0 * P_max
        s_star = 2.0 * P_max / (tau_w + math.sqrt(disc)) if disc > 0.0 else s
        ramp = 1.0 + (cap - 1.0) * (1.0 - s_star / s if s > s_star else 0.0)
        if ramp < beta:
            beta = ramp
    excess = P_spring - beta * P_damp - P_max
    if beta == beta_printed or excess < 0.0:
        excess = 0.0
    return beta, P_motion, beta_printed, beta_max, excess, Bv


@njit
def inverse_diagonal(M):
    """diag(M^-1) (n,) from the Cholesky factor: (M^-1)_ii = sum_k (L^-1)_ki^2; NaN where M is not usable."""
    n = M.shape[0]
    L = _cholesky(M)
    out = np.empty(n)
    if L[0, 0] != L[0, 0]:
        out[:] = np.nan
        return out
    Linv = _forward(L, np.eye(n))
    for i in range(n):
        s = 0.0
        for k in range(n):
            s += Linv[k, i] * Linv[k, i]
        out[i] = s
    return out
