"""Joint-limit avoidance (eqs. 23-24).

For each joint, ``dl = q - q_min``, ``du = q_max - q``::

    tau_JLA =  Omega / dl^2 (1/dl - 1/qJ)     if dl <= qJ
            = -Omega / du^2 (1/du - 1/qJ)     if du <= qJ
            =  0                              otherwise

held at its value at ``dq_min`` below that distance and beyond the limit
(``constraints.JointLimitParameters``).  The controller's limits default to the
model's joint limits less 0.05 rad; the simulated robot keeps the model's own
limits as hard stops.

Zone damping (controller.md 5b, off by default): ``-c_joint qdot_i`` on a
joint inside its activation zone moving towards the limit.
"""

from __future__ import annotations

import numpy as np

from pydrake.common.value import AbstractValue
from pydrake.systems.framework import LeafSystem

from drake_energy_ctrl.constraints import JointLimitParameters
from drake_energy_ctrl.validation import check_positive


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
        self._kin = self.DeclareAbstractInputPort("kinematics", AbstractValue.Make(object()))
        deps = {self._kin.ticket()}
        self.DeclareVectorOutputPort("torque", n, self._calc_torque, prerequisites_of_calc=deps)
        self.DeclareVectorOutputPort("joint_limit_distance", n, self._calc_distance, prerequisites_of_calc=deps)

    @property
    def limits(self) -> JointLimitParameters:
        return self._limits

    def _calc_torque(self, context, output):
        kin = self._kin.Eval(context)
        tau = self._limits.torque(kin.q)
        if self._c > 0.0:
            tau = tau + self._limits.zone_damping_torque(kin.q, kin.v, self._c)
        output.SetFromVector(tau)

    def _calc_distance(self, context, output):
        output.SetFromVector(self._limits.distance(self._kin.Eval(context).q))
