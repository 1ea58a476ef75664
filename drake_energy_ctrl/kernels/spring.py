"""The motion spring's arithmetic (eqs. 5, 6, 8, 9, 11) as compiled kernels.

``terms/motion_spring.py`` documents the closed form these kernels evaluate
(``spring_wrench_and_potential``): with ``R = R_DE``, ``p = p_DoEo_D``,
``q = R^T p`` and the symmetric translational stiffness Kt::

    f = -(R^T Kt p + Kt q) / 2 - 2 vee(as(Gc R))
    m = -2 vee(as(Gr R)) + q x (Kt q) / 2 - 2 vee(as(Gc hat(p) R))
    U = tr(Gr) - tr(Gr R) + (p.Kt p + q.Kt q) / 4 + tr(Gc R^T hat(p))

:func:`spring_evaluate` adds the rest of one tick of the spring: R and p from
the poses of E and D in W, the wrench in W, ``F_E_W = [R_WE m; R_WE f]``, and
the joint torque ``J_WE^T F_E_W``.  On 3-vectors numpy's per-call overhead is
most of the cost, so the arithmetic is written out in scalars.
"""

from __future__ import annotations

import numpy as np

from drake_energy_ctrl.kernels.jit import njit


@njit
def spring_wrench_potential(R, p, Kt, kt_scale, Gr, Gc, coupled, trace_Gr, m_E, f_E):
    """The spring's moment m_E and force f_E on E in E (written to m_E, f_E) and its potential U (returned).

    Args:
        R: R_DE (3, 3); p: p_DoEo_D (3,), m.
        Kt: symmetric translational stiffness (3, 3), N/m, used times ``kt_scale``.
        Gr, Gc: rotational and coupling co-stiffnesses (3, 3); ``coupled``
            False skips the Gc terms (Kc = 0).
        trace_Gr: tr(Gr).
    """
    q0 = R[0, 0] * p[0] + R[1, 0] * p[1] + R[2, 0] * p[2]  # q = R^T p
    q1 = R[0, 1] * p[0] + R[1, 1] * p[1] + R[2, 1] * p[2]
    q2 = R[0, 2] * p[0] + R[1, 2] * p[1] + R[2, 2] * p[2]
    kp0 = kt_scale * (Kt[0, 0] * p[0] + Kt[0, 1] * p[1] + Kt[0, 2] * p[2])  # Kt p
    kp1 = kt_scale * (Kt[1, 0] * p[0] + Kt[1, 1] * p[1] + Kt[1, 2] * p[2])
    kp2 = kt_scale * (Kt[2, 0] * p[0] + Kt[2, 1] * p[1] + Kt[2, 2] * p[2])
    k0 = kt_scale * (Kt[0, 0] * q0 + Kt[0, 1] * q1 + Kt[0, 2] * q2)  # Kt q
    k1 = kt_scale * (Kt[1, 0] * q0 + Kt[1, 1] * q1 + Kt[1, 2] * q2)
    k2 = kt_scale * (Kt[2, 0] * q0 + Kt[2, 1] * q1 + Kt[2, 2] * q2)
    for a in range(3):
        f_E[a] = -0.5 * (R[0, a] * kp0 + R[1, a] * kp1 + R[2, a] * kp2)
    f_E[0] -= 0.5 * k0
    f_E[1] -= 0.5 * k1
    f_E[2] -= 0.5 * k2
    # g = Gr R: its anti-symmetric part and trace.
    g01 = Gr[0, 0] * R[0, 1] + Gr[0, 1] * R[1, 1] + Gr[0, 2] * R[2, 1]
    g02 = Gr[0, 0] * R[0, 2] + Gr[0, 1] * R[1, 2] + Gr[0, 2] * R[2, 2]
    g10 = Gr[1, 0] * R[0, 0] + Gr[1, 1] * R[1, 0] + Gr[1, 2] * R[2, 0]
    g12 = Gr[1, 0] * R[0, 2] + Gr[1, 1] * R[1, 2] + Gr[1, 2] * R[2, 2]
    g20 = Gr[2, 0] * R[0, 0] + Gr[2, 1] * R[1, 0] + Gr[2, 2] * R[2, 0]
    g21 = Gr[2, 0] * R[0, 1] + Gr[2, 1] * R[1, 1] + Gr[2, 2] * R[2, 1]
    tr_g = (
        Gr[0, 0] * R[0, 0]
        + Gr[0, 1] * R[1, 0]
        + Gr[0, 2] * R[2, 0]
        + Gr[1, 0] * R[0, 1]
        + Gr[1, 1] * R[1, 1]
        + Gr[1, 2] * R[2, 1]
        + Gr[2, 0] * R[0, 2]
        + Gr[2, 1] * R[1, 2]
        + Gr[2, 2] * R[2, 2]
    )
    m_E[0] = g12 - g21 + 0.5 * (q1 * k2 - q2 * k1)
    m_E[1] = g20 - g02 + 0.5 * (q2 * k0 - q0 * k2)
    m_E[2] = g01 - g10 + 0.5 * (q0 * k1 - q1 * k0)
    U = trace_Gr - tr_g + 0.25 * ((p[0] * kp0 + p[1] * kp1 + p[2] * kp2) + q0 * k0 + q1 * k1 + q2 * k2)
    if coupled:
        # hat(p) R, then B = Gc hat(p) R and C = Gc R: 2 vee(as(X)) = [X21 - X12, X02 - X20, X10 - X01].
        p0, p1, p2 = p[0], p[1], p[2]
        H = (
            (p1 * R[2, 0] - p2 * R[1, 0], p1 * R[2, 1] - p2 * R[1, 1], p1 * R[2, 2] - p2 * R[1, 2]),
            (p2 * R[0, 0] - p0 * R[2, 0], p2 * R[0, 1] - p0 * R[2, 1], p2 * R[0, 2] - p0 * R[2, 2]),
            (p0 * R[1, 0] - p1 * R[0, 0], p0 * R[1, 1] - p1 * R[0, 1], p0 * R[1, 2] - p1 * R[0, 2]),
        )
        B21 = Gc[2, 0] * H[0][1] + Gc[2, 1] * H[1][1] + Gc[2, 2] * H[2][1]
        B12 = Gc[1, 0] * H[0][2] + Gc[1, 1] * H[1][2] + Gc[1, 2] * H[2][2]
        B02 = Gc[0, 0] * H[0][2] + Gc[0, 1] * H[1][2] + Gc[0, 2] * H[2][2]
        B20 = Gc[2, 0] * H[0][0] + Gc[2, 1] * H[1][0] + Gc[2, 2] * H[2][0]
        B10 = Gc[1, 0] * H[0][0] + Gc[1, 1] * H[1][0] + Gc[1, 2] * H[2][0]
        B01 = Gc[0, 0] * H[0][1] + Gc[0, 1] * H[1][1] + Gc[0, 2] * H[2][1]
        m_E[0] -= B21 - B12
        m_E[1] -= B02 - B20
        m_E[2] -= B10 - B01
        C21 = Gc[2, 0] * R[0, 1] + Gc[2, 1] * R[1, 1] + Gc[2, 2] * R[2, 1]
        C12 = Gc[1, 0] * R[0, 2] + Gc[1, 1] * R[1, 2] + Gc[1, 2] * R[2, 2]
        C02 = Gc[0, 0] * R[0, 2] + Gc[0, 1] * R[1, 2] + Gc[0, 2] * R[2, 2]
        C20 = Gc[2, 0] * R[0, 0] + Gc[2, 1] * R[1, 0] + Gc[2, 2] * R[2, 0]
        C10 = Gc[1, 0] * R[0, 0] + Gc[1, 1] * R[1, 0] + Gc[1, 2] * R[2, 0]
        C01 = Gc[0, 0] * R[0, 1] + Gc[0, 1] * R[1, 1] + Gc[0, 2] * R[2, 1]
        f_E[0] -= C21 - C12
        f_E[1] -= C02 - C20
        f_E[2] -= C10 - C01
        # tr(Gc R^T hat(p)) = sum_ab Gc[a, b] (R^T hat(p))[b, a], and hat(p) = -hat(p)^T makes
        # (R^T hat(p))[b, a] = -(hat(p) R)[a, b] = -H[a][b].
        tr_c = 0.0
        for a in range(3):
            for b in range(3):
                tr_c -= Gc[a, b] * H[a][b]
        U += tr_c
    return U


@njit
def spring_evaluate(A_WE, A_WD, Kt, kt_scale, Gr, Gc, coupled, trace_Gr, J_WE, tau, F_E_W):
    """One tick of the unscaled spring: writes ``F_E_W`` (6) and ``tau = J_WE^T F_E_W`` (n); returns U.

    Args:
        A_WE, A_WD: poses of E and D in W as (3, 4) matrices [R | p].
        Kt, kt_scale, Gr, Gc, coupled, trace_Gr: as for :func:`spring_wrench_potential`.
        J_WE: (6, n) spatial-velocity Jacobian of E about Eo in W.
    """
    R = np.empty((3, 3))  # R_DE = R_WD^T R_WE
    p = np.empty(3)  # p_DoEo_D = R_WD^T (p_WE - p_WD)
    d0, d1, d2 = A_WE[0, 3] - A_WD[0, 3], A_WE[1, 3] - A_WD[1, 3], A_WE[2, 3] - A_WD[2, 3]
    for a in range(3):
        for b in range(3):
            R[a, b] = A_WD[0, a] * A_WE[0, b] + A_WD[1, a] * A_WE[1, b] + A_WD[2, a] * A_WE[2, b]
        p[a] = A_WD[0, a] * d0 + A_WD[1, a] * d1 + A_WD[2, a] * d2
    m_E = np.empty(3)
    f_E = np.empty(3)
    U = spring_wrench_potential(R, p, Kt, kt_scale, Gr, Gc, coupled, trace_Gr, m_E, f_E)
    for a in range(3):
        F_E_W[a] = A_WE[a, 0] * m_E[0] + A_WE[a, 1] * m_E[1] + A_WE[a, 2] * m_E[2]
        F_E_W[3 + a] = A_WE[a, 0] * f_E[0] + A_WE[a, 1] * f_E[1] + A_WE[a, 2] * f_E[2]
    for j in range(J_WE.shape[1]):
        acc = 0.0
        for a in range(6):
            acc += J_WE[a, j] * F_E_W[a]
        tau[j] = acc
    return U
