"""Motion-generating spatial spring: the impedance term of eq. (2) (eqs. 4-9, U of eq. 11).

The spring pulls the end-effector frame E towards the desired frame D.  With
``R = R_DE`` and ``p = p_DoEo_D`` (pose of E in D) and the co-stiffnesses
``G = 0.5 tr(K) I - K`` (eq. 7), the wrench on E in E coordinates is
(the paper's eqs. 5-6)::

    hat(m) = -2 as(Gr R) - as(Gt R^T hat(p) hat(p) R) - 2 as(Gc hat(p) R)    (eq. 6)
    hat(f) = -R^T as(Gt hat(p)) R - as(Gt R^T hat(p) R) - 2 as(Gc R)         (eq. 5)

and its potential energy, zero at the desired pose, is::

    U = tr(Gr) - tr(Gr R) - 1/4 tr(hat(p) Gt hat(p))
        - 1/4 tr(hat(p) R Gt R^T hat(p)) + tr(Gc R^T hat(p))                  (eq. 11)

The wrench is expressed in W at Eo and mapped to joints with the transpose of
the spatial-velocity Jacobian of E (eqs. 8-9): ``tau_motion = J_WE^T F_E_W``.
The energy scale lambda (eq. 12) multiplies all co-stiffnesses, hence the
wrench and U; the system outputs U unscaled so that the energy scaler can
compute lambda from it without an algebraic loop.

The control loop runs the closed form of ``spring_wrench_and_potential`` and
the mapping to joints as one compiled kernel (``kernels/spring.py``); the
paper's matrix form (``spring_wrench_E``, ``spring_potential``) stays here as
the reference it is tested against.
"""

from __future__ import annotations

import numpy as np

from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform
from pydrake.systems.framework import LeafSystem, ValueProducer

from drake_energy_ctrl.kernels.spring import spring_evaluate, spring_wrench_potential
from drake_energy_ctrl.control.terms.base import Signal, Term, port_scale
from drake_energy_ctrl.common.validation import check_stiffness


def hat(w: np.ndarray) -> np.ndarray:
    """Skew-symmetric matrix of a 3-vector: hat(a) @ b = a x b."""
    return np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])


def vee(S: np.ndarray) -> np.ndarray:
    """Inverse of ``hat`` for a skew-symmetric matrix."""
    return np.array([S[2, 1], S[0, 2], S[1, 0]])


def antisym(A: np.ndarray) -> np.ndarray:
    """The anti-symmetric part ``as(A) = (A - A^T) / 2``."""
    return 0.5 * (A - A.T)


def co_stiffness(K: np.ndarray) -> np.ndarray:
    """Co-stiffness of eq. (7): ``G = 0.5 tr(K) I - K``."""
    K = np.asarray(K, dtype=float)
    return 0.5 * np.trace(K) * np.eye(3) - K


def spring_wrench_E(R: np.ndarray, p: np.ndarray, Gt: np.ndarray, Gr: np.ndarray, Gc: np.ndarray):
    """Moment and force (m_E, f_E) of the spring on E, in E coordinates (eqs. 5-6).

    Args:
        R: R_DE, orientation of E in D.
        p: p_DoEo_D, position of E in D, m.
        Gt, Gr, Gc: co-stiffnesses (already scaled by lambda if wanted).
    Returns:
        (m_E, f_E): N m and N.
    """
    P = hat(p)
    m_hat = -2.0 * antisym(Gr @ R) - antisym(Gt @ R.T @ P @ P @ R) - 2.0 * antisym(Gc @ P @ R)
    f_hat = -R.T @ antisym(Gt @ P) @ R - antisym(Gt @ R.T @ P @ R) - 2.0 * antisym(Gc @ R)
    return vee(m_hat), vee(f_hat)


def spring_potential(R: np.ndarray, p: np.ndarray, Gt: np.ndarray, Gr: np.ndarray, Gc: np.ndarray) -> float:
    """Potential energy U of the spring (eq. 11 with the constant making U = 0 at D), J."""
    P = hat(p)
    return float(
        np.trace(Gr)
        - np.trace(Gr @ R)
        - 0.25 * np.trace(P @ Gt @ P)
        - 0.25 * np.trace(P @ R @ Gt @ R.T @ P)
        + np.trace(Gc @ R.T @ P)
    )


def spring_wrench_and_potential(
    R: np.ndarray,
    p: np.ndarray,
    Kt: np.ndarray,
    Gr: np.ndarray,
    Gc: np.ndarray | None = None,
    trace_Gr: float | None = None,
):
    """``spring_wrench_E`` and ``spring_potential`` in closed form (compiled: ``kernels/spring.py``).

    The same formulas (eqs. 5, 6, 11) for a symmetric Kt (``Gt = G(Kt)``), with
    ``q = R^T p`` (p in E coordinates).  For a symmetric G,
    ``as(G hat(a)) = hat((tr(G) I - G) a) / 2`` and ``tr(G) I - G(K) = K``; with
    ``hat(q) hat(q) = q q^T - |q|^2 I`` and ``R^T hat(p) R = hat(q)`` the
    translational terms become vectors::

        f = -(R^T Kt p + Kt q) / 2 - 2 vee(as(Gc R))
        m = -2 vee(as(Gr R)) + q x (Kt q) / 2 - 2 vee(as(Gc hat(p) R))
        U = tr(Gr) - tr(Gr R) + (p.Kt p + q.Kt q) / 4 + tr(Gc R^T hat(p))

    (R = I, Kc = 0: f = -Kt p, m = p x Kt p / 2, U = p.Kt p / 2.)  The rotational
    and coupling terms keep the matrix form; ``Gc = None`` means Kc = 0.
    ``tests/test_fast_paths.py`` checks it against the paper's form.

    Args:
        R: R_DE; p: p_DoEo_D, m; Kt: symmetric translational stiffness, N/m;
        Gr, Gc: rotational and coupling co-stiffnesses; trace_Gr: tr(Gr), if the caller keeps it.
    Returns:
        (m_E, f_E, U): moment (N m) and force (N) on E in E coordinates, and U (J).
    """
    R = np.ascontiguousarray(R, dtype=float)
    p = np.ascontiguousarray(p, dtype=float)
    Kt = np.ascontiguousarray(Kt, dtype=float)
    Gr = np.ascontiguousarray(Gr, dtype=float)
    coupled = Gc is not None
    Gc = np.ascontiguousarray(Gc, dtype=float) if coupled else np.zeros((3, 3))
    trace_Gr = float(np.trace(Gr)) if trace_Gr is None else float(trace_Gr)
    m_E, f_E = np.empty(3), np.empty(3)
    U = spring_wrench_potential(R, p, Kt, 1.0, Gr, Gc, coupled, trace_Gr, m_E, f_E)
    return m_E, f_E, U


class MotionSpring(LeafSystem):
    """The motion spring of eqs. (4)-(9), scaled by lambda (eq. 12).

    .. pydrake_system::

        name: MotionSpring
        input_ports:
        - kinematics
        - X_WD
        - lambda
        - Kt_scale (optional)
        output_ports:
        - torque
        - potential_energy
        - F_E_W
        - p_WD

    ``kinematics``: ``KinematicsData`` of ``RobotKinematics``; ``X_WD``: the
    desired pose (abstract ``RigidTransform``); ``lambda`` (1): energy scale in
    [0, 1]; ``Kt_scale`` (1, optional): a factor on Kt clamped to [0, 1], so it
    can only soften the translational spring (unconnected: 1, the scenario's Kt).
    ``torque`` (n): tau_motion = lambda J_WE^T F_E_W(lambda = 1), N m;
    ``potential_energy`` (1): U unscaled, J (depends on kinematics, X_WD
    and Kt_scale only); ``F_E_W`` (6): the scaled spatial force on E at Eo in W,
    [moment; force]; ``p_WD`` (3): the desired position in use, m.

    Args:
        Kt, Kr, Kc: 3x3 translational (N/m), rotational (N m/rad) and coupling
            stiffnesses; Kt and Kr symmetric positive semi-definite, Kc
            symmetric (the spring is conservative only for symmetric Kc).
        num_joints: n.
    """

    def __init__(self, Kt, Kr, Kc, num_joints: int = 7):
        super().__init__()
        Kt = check_stiffness("Kt", Kt)
        Kr = check_stiffness("Kr", Kr)
        Kc = check_stiffness("Kc", Kc, psd=False)
        self._Gt, self._Gr, self._Gc = co_stiffness(Kt), co_stiffness(Kr), co_stiffness(Kc)
        self._coupled = bool(np.any(self._Gc))  # Kc = 0: skip the coupling terms
        # The closed-form kernel uses Kt's symmetric part (check_stiffness admits 1e-9 of round-off asymmetry).
        self._Kt = np.ascontiguousarray(0.5 * (Kt + Kt.T))
        self._Gr, self._Gc = np.ascontiguousarray(self._Gr), np.ascontiguousarray(self._Gc)
        self._trace_Gr = float(np.trace(self._Gr))
        self._n = num_joints
        # Compile (or load from numba's cache) now, not in the first control tick; the argument
        # layouts are those of a tick on the chain kernel's data (X_WD.GetAsMatrix34() is Fortran-ordered).
        spring_evaluate(
            np.eye(4)[:3],
            RigidTransform().GetAsMatrix34(),
            self._Kt,
            1.0,
            self._Gr,
            self._Gc,
            self._coupled,
            self._trace_Gr,
            np.zeros((6, num_joints)),
            np.empty(num_joints),
            np.empty(6),
        )
        self._kin = self.DeclareAbstractInputPort("kinematics", AbstractValue.Make(object()))
        self._X_WD = self.DeclareAbstractInputPort("X_WD", AbstractValue.Make(RigidTransform()))
        self._lambda = self.DeclareVectorInputPort("lambda", 1)
        self._Kt_scale = self.DeclareVectorInputPort("Kt_scale", 1)
        pose_inputs = {self._kin.ticket(), self._X_WD.ticket(), self._Kt_scale.ticket()}
        # Unscaled wrench, computed once per tick and shared by the outputs.
        self._unit = self.DeclareCacheEntry(
            "unscaled_spring",
            ValueProducer(
                allocate=lambda: AbstractValue.Make((np.zeros(num_joints), 0.0, np.zeros(6))),
                calc=self._calc_unscaled,
            ),
            prerequisites_of_calc=pose_inputs,
        )
        scaled = {self._unit.ticket(), self._lambda.ticket()}
        self.DeclareVectorOutputPort("torque", num_joints, self._calc_torque, prerequisites_of_calc=scaled)
        self.DeclareVectorOutputPort(
            "potential_energy", 1, self._calc_potential, prerequisites_of_calc={self._unit.ticket()}
        )
        self.DeclareVectorOutputPort("F_E_W", 6, self._calc_wrench, prerequisites_of_calc=scaled)
        self.DeclareVectorOutputPort(
            "p_WD",
            3,
            lambda context, out: out.SetFromVector(self._X_WD.Eval(context).translation()),
            prerequisites_of_calc={self._X_WD.ticket()},
        )

    def evaluate(self, kin, X_WD: RigidTransform, Kt_scale: float = 1.0):
        """Unscaled (tau, U, F_E_W) at the given kinematics and desired pose (Kt times ``Kt_scale``).

        With ``R = R_DE``, ``p = p_DoEo_D``: ``spring_wrench_and_potential``'s
        (m_E, f_E, U), ``F_E_W = [R_WE m_E; R_WE f_E]`` and ``tau = J_WE^T F_E_W``,
        in one compiled kernel (``kernels/spring.py``).
        """
        J_WE = kin.J_WE
        tau, F_E_W = np.empty(J_WE.shape[1]), np.empty(6)
        U = spring_evaluate(
            kin.A_WE,
            X_WD.GetAsMatrix34(),
            self._Kt,
            float(Kt_scale),
            self._Gr,
            self._Gc,
            self._coupled,
            self._trace_Gr,
            J_WE,
            tau,
            F_E_W,
        )
        return tau, U, F_E_W

    def _calc_unscaled(self, context, value):
        kin = self._kin.Eval(context)
        X_WD = self._X_WD.Eval(context)
        value.set_value(self.evaluate(kin, X_WD, port_scale(self._Kt_scale, context)))

    def _scale(self, context) -> float:
        return self._lambda.Eval(context)[0]

    def _calc_torque(self, context, output):
        tau, _, _ = self._unit.Eval(context)
        output.SetFromVector(self._scale(context) * tau)

    def _calc_potential(self, context, output):
        _, U, _ = self._unit.Eval(context)
        output.SetAtIndex(0, U)

    def _calc_wrench(self, context, output):
        _, _, F = self._unit.Eval(context)
        output.SetFromVector(self._scale(context) * F)


def motion_torque(spring: MotionSpring, kin, inputs) -> np.ndarray:
    """tau_motion = lambda J_WE^T F_E_W without ports: ``inputs`` holds ``X_WD`` and ``lambda``."""
    return inputs["lambda"] * spring.evaluate(kin, inputs["X_WD"])[0]


TERM = Term(
    key="spring",
    system_name="motion_spring",
    make=lambda params, n: MotionSpring(params.Kt, params.Kr, params.Kc, n),
    name="tau_motion",
    sign=+1.0,
    inputs={"X_WD": "X_WD", "lambda": "energy.lambda"},
    signals=(
        Signal("kinematics.ee_position", "ee_position"),
        Signal("p_WD", "ee_desired_position"),
        Signal("F_E_W", "F_E_W", log=None),
        Signal("kinematics.link_positions", "link_positions", log=None),
    ),
    kernel=motion_torque,
    optional_inputs=("Kt_scale",),
)
