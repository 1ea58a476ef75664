"""Damping injection beta (eqs. 13-15).

With the scaled spring torque tau_motion and the initial damping B::

    P_motion = tau_motion^T v - v^T B v                              (eq. 13)
    beta = 1                                      if P_motion <= P_max
         = (tau_motion^T v - P_max) / (v^T B v)   otherwise (beta > 1)  (eq. 15)
    tau_damping = beta B v                                           (eq. 14)

so the power the spring injects, net of damping, never exceeds P_max.  The
term enters eq. (2) with a minus sign (``tau_control = tau_motion -
tau_damping``, eq. 3).  When ``v^T B v`` is below a tiny threshold the robot is
at rest and beta stays 1.
"""

from __future__ import annotations

import numpy as np

from pydrake.common.value import AbstractValue
from pydrake.systems.framework import LeafSystem, ValueProducer

from drake_energy_ctrl.control.terms.base import Signal, Term, port_scale
from drake_energy_ctrl.common.validation import check_positive, check_positive_definite

#: Below this v^T B v (W) the robot is considered at rest: beta stays 1.
MIN_DAMPING_POWER = 1e-12


def damping_scale(tau_motion: np.ndarray, v: np.ndarray, B: np.ndarray, P_max: float, Bv: np.ndarray | None = None):
    """(beta, P_motion) of eqs. (13) and (15); ``Bv`` is ``B @ v`` if the caller has it."""
    P_spring = float(tau_motion @ v)
    P_damp = float(v @ (B @ v if Bv is None else Bv))
    P_motion = P_spring - P_damp
    if P_motion <= P_max or P_damp < MIN_DAMPING_POWER:
        return 1.0, P_motion
    return (P_spring - P_max) / P_damp, P_motion


class DampingInjector(LeafSystem):
    """The damping term beta B v of eq. (14).

    .. pydrake_system::

        name: DampingInjector
        input_ports:
        - kinematics
        - tau_motion
        - P_max_scale (optional)
        output_ports:
        - torque
        - beta
        - P_motion

    ``tau_motion`` (n): the scaled spring torque, N m.  ``P_max_scale`` (1,
    optional): a factor on P_max clamped to [0, 1] (unconnected: P_max).  ``torque`` (n):
    tau_damping = beta B v, N m (subtracted in eq. 2); ``beta`` (1);
    ``P_motion`` (1): eq. (13), W.

    Args:
        B: initial damping, n x n symmetric positive definite, N m s/rad.
        P_max: power threshold, W (> 0).
    """

    def __init__(self, B, P_max: float):
        super().__init__()
        B = np.asarray(B, dtype=float)
        n = B.shape[0] if B.ndim == 2 else 0
        self._B = check_positive_definite("controller.B", B, size=n)
        self._P_max = check_positive("controller.P_max", P_max)
        self._kin = self.DeclareAbstractInputPort("kinematics", AbstractValue.Make(object()))
        self._tau = self.DeclareVectorInputPort("tau_motion", n)
        self._P_max_scale = self.DeclareVectorInputPort("P_max_scale", 1)
        inputs = {self._kin.ticket(), self._tau.ticket(), self._P_max_scale.ticket()}
        # torque (the control loop's output) is computed directly; beta and P_motion, read only by
        # loggers, share one cache entry, so a logged step computes the scale twice instead of three times.
        self._scalars = self.DeclareCacheEntry(
            "beta_and_P_motion",
            ValueProducer(allocate=lambda: AbstractValue.Make((1.0, 0.0)), calc=self._calc_scalars),
            prerequisites_of_calc=inputs,
        )
        scalars = {self._scalars.ticket()}
        self.DeclareVectorOutputPort("torque", n, self._calc_torque, prerequisites_of_calc=inputs)
        self.DeclareVectorOutputPort("beta", 1, self._calc_beta, prerequisites_of_calc=scalars)
        self.DeclareVectorOutputPort("P_motion", 1, self._calc_power, prerequisites_of_calc=scalars)

    def scale(self, v: np.ndarray, tau_motion: np.ndarray, P_max_scale: float = 1.0):
        """((beta, P_motion), B v) at joint velocities ``v`` and spring torque ``tau_motion``."""
        Bv = self._B @ v
        return damping_scale(tau_motion, v, self._B, P_max_scale * self._P_max, Bv), Bv

    def _scale(self, context):
        return self.scale(self._kin.Eval(context).v, self._tau.Eval(context), port_scale(self._P_max_scale, context))

    def _calc_scalars(self, context, value):
        value.set_value(self._scale(context)[0])

    def _calc_torque(self, context, output):
        (beta, _), Bv = self._scale(context)
        output.SetFromVector(beta * Bv)

    def _calc_beta(self, context, output):
        output.SetAtIndex(0, self._scalars.Eval(context)[0])

    def _calc_power(self, context, output):
        output.SetAtIndex(0, self._scalars.Eval(context)[1])


def damping_torque(damping: DampingInjector, kin, inputs) -> np.ndarray:
    """tau_damping = beta B v (eq. 14) without ports: ``inputs`` holds ``tau_motion``."""
    (beta, _), Bv = damping.scale(kin.v, inputs["tau_motion"])
    return beta * Bv


TERM = Term(
    key="damping",
    system_name="damping_injector",
    make=lambda params, n: DampingInjector(params.B, params.P_max),
    name="tau_damping",
    sign=-1.0,
    inputs={"tau_motion": "spring.torque"},
    signals=(Signal("beta", "beta"), Signal("P_motion", "P_motion")),
    kernel=damping_torque,
    optional_inputs=("P_max_scale",),
)
