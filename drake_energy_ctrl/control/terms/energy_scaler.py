"""Energy scaling lambda (eqs. 10-12), of the spring alone or of the spring and the fields.

``T = 1/2 v^T M v`` with the controller plant's mass matrix (reflected rotor
inertia included) and the unscaled spring energy ``U`` give ``E = T + U``::

    lambda = 1                                   if E <= E_max
           = clamp((E_max - T) / U, 0, 1)        otherwise

lambda scales the co-stiffnesses of the motion spring, so the energy the
controller stores, ``E_total = T + lambda U``, never exceeds E_max while
T <= E_max.  T > E_max gives lambda = 0: the spring lets go entirely (the
compliant state of the experiments).  A non-finite T or U gives lambda = 0
(spring off) and a logged warning.

Counting the fields (``energy: {count_fields: true}``, ``count_fields=True``).
The wall fields and the joint-limit field store energy too, ``V_fields =
V_walls + V_jla`` (``terms/field_energy.py``), which eq. 10 leaves out.  A
field cannot be scaled away (its force is what keeps the robot out of a wall),
so the spring makes room for it: with ``E = T + U + V_fields``::

    lambda = 1                                         if E <= E_max
           = clamp((E_max - T - V_fields) / U, 0, 1)   otherwise

which keeps ``E_fields = T + lambda U + V_fields`` at or below E_max while
``T + V_fields <= E_max``: the spring gets what the motion and the fields leave
of the budget.  When ``T + V_fields`` alone exceeds E_max (a person pushes a
link deep into a field, or a fast approach), lambda = 0: the spring lets go
entirely, ``E_fields = T + V_fields > E_max``, and from then on only the
fields, the damping and whatever pushes act; with lambda = 0 nothing the
controller commands adds energy, so ``T + V_fields`` can only fall (up to the
Coriolis compensation's and the discretisation's small drift, see
``tests/test_passivity.py``) unless the person keeps pushing.  The input
``field_energy`` is checked every tick: non-finite or negative (a potential
is >= 0) gives lambda = 0 and a logged warning, like a non-finite T or U.
``E_total`` stays the paper's ``T + lambda U`` in both accountings.
"""

from __future__ import annotations

import logging
import math

import numpy as np

from pydrake.common.value import AbstractValue
from pydrake.systems.framework import LeafSystem

from drake_energy_ctrl.control.terms.base import Signal, Term, port_scale
from drake_energy_ctrl.common.validation import ConfigError, check_positive

_log = logging.getLogger(__name__)


def energy_scale(T: float, U: float, E_max: float, V_fields: float | None = None) -> float:
    """lambda of eq. (10), clamped to [0, 1]; 0 for non-finite inputs.

    ``V_fields`` (J) None: the paper's accounting, ``T + lambda U <= E_max``; a
    value: the fields counted, ``T + lambda U + V_fields <= E_max`` (0 for a
    non-finite or negative ``V_fields``).
    """
    if not (math.isfinite(T) and math.isfinite(U)):
        return 0.0
    if V_fields is not None:
        if not (math.isfinite(V_fields) and V_fields >= 0.0):
            return 0.0
        T = T + V_fields  # the fields take their share of the budget first
    if T + U <= E_max:
        return 1.0
    if U <= 0.0:
        # E > E_max with no spring energy means T (+ V_fields) > E_max: nothing to scale.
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
    ``field_energy`` (1, only with ``count_fields``): V_walls + V_jla, J.
    ``lambda`` (1) in [0, 1]; ``kinetic_energy`` (1): T, J;
    ``E_total`` (1): T + lambda U, J.

    Args:
        E_max: the energy the controller may store, J (> 0).
        count_fields: bound ``T + lambda U + V_fields`` instead of ``T + lambda U``
            (module docstring).
    """

    def __init__(self, E_max: float, count_fields: bool = False):
        super().__init__()
        self._E_max = check_positive("controller.E_max", E_max)
        if not isinstance(count_fields, (bool, np.bool_)):
            raise ConfigError(f"energy.count_fields: must be true or false, got {count_fields!r}")
        self._count_fields = bool(count_fields)
        self._kin = self.DeclareAbstractInputPort("kinematics", AbstractValue.Make(object()))
        self._U = self.DeclareVectorInputPort("potential_energy", 1)
        self._E_max_scale = self.DeclareVectorInputPort("E_max_scale", 1)
        inputs = {self._kin.ticket(), self._U.ticket(), self._E_max_scale.ticket()}
        self._V = None
        if self._count_fields:
            self._V = self.DeclareVectorInputPort("field_energy", 1)
            inputs.add(self._V.ticket())
        self._warned = False
        self._lambda_port = self.DeclareVectorOutputPort("lambda", 1, self._calc_lambda, prerequisites_of_calc=inputs)
        self.DeclareVectorOutputPort("kinetic_energy", 1, self._calc_T, prerequisites_of_calc={self._kin.ticket()})
        self.DeclareVectorOutputPort("E_total", 1, self._calc_E_total, prerequisites_of_calc=inputs)

    @property
    def E_max(self) -> float:
        return self._E_max

    @property
    def count_fields(self) -> bool:
        return self._count_fields

    def _lambda_of(self, context) -> float:
        T = self._kin.Eval(context).T
        U = float(self._U.Eval(context)[0])
        V = float(self._V.Eval(context)[0]) if self._V is not None else None
        lam = energy_scale(T, U, port_scale(self._E_max_scale, context) * self._E_max, V)
        if lam == 0.0 and not self._warned:
            if not (math.isfinite(T) and math.isfinite(U)):
                _log.warning("energy scaler: non-finite T=%r or U=%r; spring released (lambda = 0)", T, U)
                self._warned = True
            elif V is not None and not (math.isfinite(V) and V >= 0.0):
                _log.warning(
                    "energy scaler: field energy %r is not a finite value >= 0; spring released (lambda = 0)", V
                )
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
    make=lambda params, n: EnergyScaler(params.E_max, params.count_fields),
    inputs={"potential_energy": "spring.potential_energy"},
    signals=(
        Signal("kinetic_energy", "T"),
        Signal("spring.potential_energy", "U"),
        Signal("lambda", "lambda"),
        Signal("E_total", "E_total"),
    ),
    optional_inputs=("E_max_scale",),
)
