"""Energy scaling lambda (eqs. 10-12).

``T = 1/2 v^T M v`` with the controller plant's mass matrix (reflected rotor
inertia included) and the unscaled spring energy ``U`` give ``E = T + U``::

    lambda = 1                                   if E <= E_max
           = clamp((E_max - T) / U, 0, 1)        otherwise

lambda scales the co-stiffnesses of the motion spring, so the energy the
controller stores, ``E_total = T + lambda U``, never exceeds E_max while
T <= E_max.  T > E_max gives lambda = 0: the spring lets go entirely (the
compliant state of the experiments).  A non-finite T or U gives lambda = 0
(spring off) and a logged warning.
"""

from __future__ import annotations

import logging
import math

from pydrake.common.value import AbstractValue
from pydrake.systems.framework import LeafSystem

from drake_energy_ctrl.terms.base import Signal, Term, port_scale
from drake_energy_ctrl.validation import check_positive

_log = logging.getLogger(__name__)


def energy_scale(T: float, U: float, E_max: float) -> float:
    """lambda of eq. (10), clamped to [0, 1]; 0 for non-finite inputs."""
    if not (math.isfinite(T) and math.isfinite(U)):
        return 0.0
    if T + U <= E_max:
        return 1.0
    if U <= 0.0:
        # E > E_max with no spring energy means T > E_max: nothing to scale.
        return 0.0
    return min(1.0, max(0.0, (E_max - T) / U))


class EnergyScaler(LeafSystem):
    """Computes the energy scale lambda from T and U.

    .. pydrake_system::

        name: EnergyScaler
        input_ports:
        - kinematics
        - potential_energy
        - E_max_scale (optional)
        output_ports:
        - lambda
        - kinetic_energy
        - E_total

    ``potential_energy`` (1): the motion spring's unscaled U, J.
    ``E_max_scale`` (1, optional): a factor on E_max clamped to [0, 1], so the
    bound can be lowered while running, never raised (unconnected: E_max).
    ``lambda`` (1) in [0, 1]; ``kinetic_energy`` (1): T, J;
    ``E_total`` (1): T + lambda U, J.

    Args:
        E_max: the energy the controller may store, J (> 0).
    """

    def __init__(self, E_max: float):
        super().__init__()
        self._E_max = check_positive("controller.E_max", E_max)
        self._kin = self.DeclareAbstractInputPort("kinematics", AbstractValue.Make(object()))
        self._U = self.DeclareVectorInputPort("potential_energy", 1)
        self._E_max_scale = self.DeclareVectorInputPort("E_max_scale", 1)
        inputs = {self._kin.ticket(), self._U.ticket(), self._E_max_scale.ticket()}
        self._warned = False
        self._lambda_port = self.DeclareVectorOutputPort("lambda", 1, self._calc_lambda, prerequisites_of_calc=inputs)
        self.DeclareVectorOutputPort(
            "kinetic_energy", 1, self._calc_T, prerequisites_of_calc={self._kin.ticket()}
        )
        self.DeclareVectorOutputPort("E_total", 1, self._calc_E_total, prerequisites_of_calc=inputs)

    @property
    def E_max(self) -> float:
        return self._E_max

    def _lambda_of(self, context) -> float:
        T = self._kin.Eval(context).T
        U = float(self._U.Eval(context)[0])
        lam = energy_scale(T, U, port_scale(self._E_max_scale, context) * self._E_max)
        if lam == 0.0 and not self._warned and not (math.isfinite(T) and math.isfinite(U)):
            _log.warning("energy scaler: non-finite T=%r or U=%r; spring released (lambda = 0)", T, U)
            self._warned = True
        return lam

    def _calc_lambda(self, context, output):
        output.SetAtIndex(0, self._lambda_of(context))

    def _calc_T(self, context, output):
        output.SetAtIndex(0, self._kin.Eval(context).T)

    def _calc_E_total(self, context, output):
        # lambda is read from its (cached) output port: computed once per tick.
        lam = self._lambda_port.Eval(context)[0]
        output.SetAtIndex(0, self._kin.Eval(context).T + lam * float(self._U.Eval(context)[0]))


#: The energy scaler adds no torque; the spring reads its lambda (``motion_spring.TERM``).
TERM = Term(
    key="energy",
    system_name="energy_scaler",
    make=lambda params, n: EnergyScaler(params.E_max),
    inputs={"potential_energy": "spring.potential_energy"},
    signals=(
        Signal("kinetic_energy", "T"),
        Signal("spring.potential_energy", "U"),
        Signal("lambda", "lambda"),
        Signal("E_total", "E_total"),
    ),
    optional_inputs=("E_max_scale",),
)
