"""The sum of eq. (2), with torque saturation and a fault guard.

    tau = tau_motion - tau_damping + tau_walls + tau_jla + tau_coriolis [+ tau_gravity]

The command is clipped to the effort limits as a first guard (the robot's
drives clip command plus gravity compensation again).  If any term is not
finite (a NaN state, a broken input), the output is zero torque, the
``fault`` output turns 1 and a warning is logged once: a NaN is never sent to
the robot.
"""

from __future__ import annotations

import logging
import math

import numpy as np

from pydrake.common.value import AbstractValue
from pydrake.systems.framework import LeafSystem, ValueProducer

from drake_energy_ctrl.validation import check_finite

_log = logging.getLogger(__name__)

#: Terms of eq. (2), in input-port order; ``_raw`` adds them with these signs:
#: + motion - damping + walls + jla + coriolis (+ gravity).
TERMS = ("motion", "damping", "walls", "jla", "coriolis")


class TorqueSum(LeafSystem):
    """Adds the terms of eq. (2) and clips the result to the effort limits.

    .. pydrake_system::

        name: TorqueSum
        input_ports:
        - tau_motion
        - tau_damping
        - tau_walls
        - tau_jla
        - tau_coriolis
        - tau_gravity (only when add_gravity)
        output_ports:
        - torque_commanded
        - saturated
        - fault

    All torques (n) in N m.  ``tau_damping`` enters with a minus sign.
    ``saturated`` (1) is 1 when the clip was active on any joint; ``fault``
    (1) is 1 when a term was not finite and zero torque was commanded.

    Args:
        effort_limits: (n,) positive torque limits, N m.
        add_gravity: include a ``tau_gravity`` input (only for robots that do
            not compensate gravity themselves).
    """

    def __init__(self, effort_limits, add_gravity: bool = False):
        super().__init__()
        limits = check_finite("effort_limits", effort_limits)
        if limits.ndim != 1 or np.any(limits <= 0):
            raise ValueError(f"effort_limits must be positive, got {limits}")
        self._limits = limits
        self._neg_limits = -limits
        n = limits.shape[0]
        names = list(TERMS) + (["gravity"] if add_gravity else [])
        self._ports = [self.DeclareVectorInputPort(f"tau_{name}", n) for name in names]
        self._add_gravity = bool(add_gravity)
        deps = {p.ticket() for p in self._ports}
        self._warned = False
        # torque_commanded (the control loop's output) sums its inputs directly; saturated and fault,
        # read only by loggers, share the unclipped sum through one cache entry.
        self._raw_sum = self.DeclareCacheEntry(
            "unclipped_sum",
            ValueProducer(allocate=lambda: AbstractValue.Make(np.zeros(n)), calc=self._calc_raw),
            prerequisites_of_calc=deps,
        )
        raw = {self._raw_sum.ticket()}
        self.DeclareVectorOutputPort("torque_commanded", n, self._calc_torque, prerequisites_of_calc=deps)
        self.DeclareVectorOutputPort("saturated", 1, self._calc_saturated, prerequisites_of_calc=raw)
        self.DeclareVectorOutputPort("fault", 1, self._calc_fault, prerequisites_of_calc=raw)

    def _raw(self, context) -> np.ndarray:
        """tau_motion - tau_damping + tau_walls + tau_jla + tau_coriolis [+ tau_gravity], unclipped."""
        p = self._ports
        tau = p[0].Eval(context) - p[1].Eval(context) + p[2].Eval(context) + p[3].Eval(context) + p[4].Eval(context)
        if self._add_gravity:
            tau = tau + p[5].Eval(context)
        return tau

    def _calc_raw(self, context, value):
        value.set_value(self._raw(context))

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
        tau = self._raw_sum.Eval(context)
        output.SetAtIndex(0, float(math.isfinite(np.add.reduce(tau)) and (np.abs(tau) > self._limits).any()))

    def _calc_fault(self, context, output):
        output.SetAtIndex(0, float(not math.isfinite(np.add.reduce(self._raw_sum.Eval(context)))))
