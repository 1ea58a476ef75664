"""Joint-limit avoidance (eqs. 23-24).

For each joint, ``dl = q - q_min``, ``du = q_max - q``::

    tau_JLA =  Omega / dl^2 (1/dl - 1/qJ)     if dl <= qJ
            = -Omega / du^2 (1/du - 1/qJ)     if du <= qJ
            =  0                              otherwise

held at its value at ``dq_min`` below that distance and beyond the limit
(``constraints.JointLimitParameters``).  The controller's limits default to the
model's joint limits less 0.05 rad; the simulated robot keeps the model's own
limits as hard stops.

Zone damping (not in the paper, off by default): ``-c_joint w qdot_i`` on a
joint inside its activation zone moving towards the limit, with the ramp ``w``
of ``constraints.potential.zone_ramp`` (see ``constraints/potential.py``).
"""

from __future__ import annotations

import numpy as np

from pydrake.common.value import AbstractValue
from pydrake.systems.framework import LeafSystem

from drake_energy_ctrl.constraints import JointLimitParameters
from drake_energy_ctrl.kernels import jla
from drake_energy_ctrl.control.terms.base import Signal, Term
from drake_energy_ctrl.common.validation import check_positive


def joint_limit_field_torque(limits: JointLimitParameters, q: np.ndarray, v: np.ndarray,
                             zone_damping: float = 0.0) -> np.ndarray:
    """tau_JLA of eqs. (23)-(24) at (q, v), plus zone damping when ``zone_damping`` (c_joint) > 0, N m."""
    tau = limits.torque(q)
    if zone_damping > 0.0:
        tau = tau + limits.zone_damping_torque(q, v, zone_damping)
    return tau


class JointLimitField(LeafSystem):
    """Repelling torques that keep every joint inside its limits.

    .. pydrake_system::

        name: JointLimitField
        input_ports:
        - kinematics
        output_ports:
        - torque
        - joint_limit_distance

    ``torque`` (n): tau_JLA (plus zone damping), N m.
    ``joint_limit_distance`` (n): min(q - q_min, q_max - q) to the
    controller's limits, rad, negative beyond a limit.

    Args:
        limits: ``JointLimitParameters`` (controller limits, activation
            distances, Omega, dq_min).
        zone_damping: c_joint, N m s/rad (0: off).
    """

    def __init__(self, limits: JointLimitParameters, zone_damping: float = 0.0):
        super().__init__()
        self._limits = limits
        self._c = check_positive("joint_limits.zone_damping", zone_damping, strict=False)
        n = limits.num_joints
        # The compiled kernel's arguments (kernels/jla.py), contiguous, once.
        lo, hi = (np.ascontiguousarray(limits.q_lower), np.ascontiguousarray(limits.q_upper))
        qa_l, qa_u = np.ascontiguousarray(limits.q_activation_lower), np.ascontiguousarray(limits.q_activation_upper)
        self._bounds = (lo, hi)
        self._args = (lo, hi, qa_l, qa_u, 1.0 / qa_l, 1.0 / qa_u, limits.omega, limits.dq_min, self._c)
        self._kin = self.DeclareAbstractInputPort("kinematics", AbstractValue.Make(object()))
        deps = {self._kin.ticket()}
        self.DeclareVectorOutputPort("torque", n, self._calc_torque, prerequisites_of_calc=deps)
        self.DeclareVectorOutputPort("joint_limit_distance", n, self._calc_distance, prerequisites_of_calc=deps)

    @property
    def limits(self) -> JointLimitParameters:
        return self._limits

    @property
    def zone_damping(self) -> float:
        return self._c

    def torque(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """``joint_limit_field_torque`` at (q, v) with this system's limits and zone damping, compiled, N m."""
        return jla.torque(q, v, *self._args)

    def distance(self, q: np.ndarray) -> np.ndarray:
        """``joint_limit_distance`` to this system's limits, compiled, rad."""
        return jla.distance(q, *self._bounds)

    def _calc_torque(self, context, output):
        kin = self._kin.Eval(context)
        output.SetFromVector(self.torque(kin.q, kin.v))

    def _calc_distance(self, context, output):
        output.SetFromVector(self.distance(self._kin.Eval(context).q))


TERM = Term(
    key="jla",
    system_name="joint_limit_field",
    make=lambda params, n: JointLimitField(params.joint_limits, params.joint_zone_damping),
    name="tau_jla",
    sign=+1.0,
    signals=(Signal("joint_limit_distance", "joint_limit_distance"),),
    kernel=lambda jla, kin, inputs: joint_limit_field_torque(jla.limits, kin.q, kin.v, jla.zone_damping),
)
