"""The sum of eq. (2), with torque saturation and a fault guard.

    tau = tau_motion - tau_damping + tau_walls + tau_jla + tau_coriolis [+ tau_gravity]

works like Drake's ``Adder`` with signs: one input per term, named after the
term, added left to right with the term's sign (``terms.TERMS`` gives the names,
signs and order).  The command is clipped to the effort limits as a first
guard (the robot's drives clip command plus gravity compensation again).  If
any term is not finite (a NaN state, a broken input), the output is zero
torque, the ``fault`` output turns 1 and a warning is logged once: a NaN is
never sent to the robot.
"""

from __future__ import annotations

import logging
import math

import numpy as np

from pydrake.common.value import AbstractValue
from pydrake.systems.framework import LeafSystem, ValueProducer

from drake_energy_ctrl.common.validation import check_finite

_log = logging.getLogger(__name__)


class TorqueSum(LeafSystem):
    """Adds the terms of eq. (2) with their signs and clips the result to the effort limits.

    .. pydrake_system::

        name: TorqueSum
        input_ports:
        - tau_motion
        - tau_damping
        - tau_walls
        - tau_jla
        - tau_coriolis
        - tau_gravity (only when the controller adds gravity)
        output_ports:
        - torque_commanded
        - saturated
        - fault

    (The inputs are the ``terms`` given, in order; above, those of
    ``EnergyAwareController``.)  All torques (n) in N m.  ``saturated`` (1)
    is 1 when the clip was active on any joint; ``fault`` (1) is 1 when a term
    was not finite and zero torque was commanded.

    Args:
        effort_limits: (n,) positive torque limits, N m.
        terms: ``(name, sign)`` pairs, one input port each, sign +1 or -1.
    """

    def __init__(self, effort_limits, terms):
        super().__init__()
        limits = check_finite("effort_limits", effort_limits)
        if limits.ndim != 1 or np.any(limits <= 0):
            raise ValueError(f"effort_limits must be positive, got {limits}")
        terms = [(str(name), float(sign)) for name, sign in terms]
        if not terms:
            raise ValueError("TorqueSum needs at least one term")
        if any(sign not in (1.0, -1.0) for _, sign in terms):
            raise ValueError(f"TorqueSum signs must be +1 or -1, got {terms}")
        self._limits = limits
        self._neg_limits = -limits
        n = limits.shape[0]
        self._terms = tuple(terms)
        self._ports = [self.DeclareVectorInputPort(name, n) for name, _ in terms]
        # _raw adds left to right: the first term (negated if its sign is -1), then each
        # further term added or subtracted, the same floating-point operations as the
        # written-out sum of eq. (2).
        self._first, self._first_negative = self._ports[0], terms[0][1] < 0.0
        self._rest = tuple((port, sign < 0.0) for port, (_, sign) in zip(self._ports[1:], terms[1:]))
        deps = {p.ticket() for p in self._ports}
        self._warned = False
        # torque_commanded (the control loop's output) sums its inputs directly; saturated and fault,
        # read only by loggers, share one cache entry holding both flags of the unclipped sum.
        self._flags = self.DeclareCacheEntry(
            "saturated_and_fault",
            ValueProducer(allocate=lambda: AbstractValue.Make((0.0, 0.0)), calc=self._calc_flags),
            prerequisites_of_calc=deps,
        )
        raw = {self._flags.ticket()}
        self.DeclareVectorOutputPort("torque_commanded", n, self._calc_torque, prerequisites_of_calc=deps)
        self.DeclareVectorOutputPort("saturated", 1, self._calc_saturated, prerequisites_of_calc=raw)
        self.DeclareVectorOutputPort("fault", 1, self._calc_fault, prerequisites_of_calc=raw)

    @property
    def terms(self) -> tuple[tuple[str, float], ...]:
        """The (name, sign) of each input, in order."""
        return self._terms

    def _raw(self, context) -> np.ndarray:
        """The signed sum of the inputs, unclipped (always a new array)."""
        first = self._first.Eval(context)
        tau = -first if self._first_negative else (first if self._rest else np.array(first))
        for port, negative in self._rest:
            if negative:
                tau = tau - port.Eval(context)
            else:
                tau = tau + port.Eval(context)
        return tau

    def _calc_flags(self, context, value):
        """(saturated, fault) of the unclipped sum: a clip was active / a term was not finite."""
        tau = self._raw(context)
        finite = math.isfinite(np.add.reduce(tau))
        value.set_value((float(finite and (np.abs(tau) > self._limits).any()), float(not finite)))

    def _calc_torque(self, context, output):
        tau = self._raw(context)
        if not math.isfinite(np.add.reduce(tau)):  # a NaN or inf term (or torques beyond 1e308 N m)
            if not self._warned:
                _log.warning("torque sum: non-finite term at t=%.4f s; commanding zero torque", context.get_time())
                self._warned = True
            output.SetFromVector(np.zeros_like(tau))
            return
        output.SetFromVector(np.minimum(np.maximum(tau, self._neg_limits), self._limits))

    def _calc_saturated(self, context, output):
        output.SetAtIndex(0, self._flags.Eval(context)[0])

    def _calc_fault(self, context, output):
        output.SetAtIndex(0, self._flags.Eval(context)[1])
