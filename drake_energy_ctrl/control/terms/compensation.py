"""Coriolis and gravity compensation of eq. (2).

``tau_coriolis = C(q, v) v`` is Drake's bias term; ``tau_gravity`` is the
holding torque ``-CalcGravityGeneralizedForces``.  A KUKA in FRI torque mode,
and the simulated station that imitates it, compensates gravity itself: the
controller (``controller.EnergyAwareController``) then leaves this system's
``gravity`` output unconnected, so gravity is never added twice.

.. note:: CalcBiasTerm also contains gyroscopic terms; for a fixed-base arm
   they are part of C(q, v) v.
"""

from __future__ import annotations

from pydrake.common.value import AbstractValue
from pydrake.systems.framework import LeafSystem

from drake_energy_ctrl.control.terms.base import Term


class Compensation(LeafSystem):
    """Coriolis/centrifugal and gravity compensation torques.

    .. pydrake_system::

        name: Compensation
        input_ports:
        - kinematics
        output_ports:
        - coriolis
        - gravity

    ``coriolis`` (n): C(q, v) v, N m; ``gravity`` (n): -tau_g(q), N m.
    """

    def __init__(self, num_joints: int = 7):
        super().__init__()
        self._kin = self.DeclareAbstractInputPort("kinematics", AbstractValue.Make(object()))
        deps = {self._kin.ticket()}
        self.DeclareVectorOutputPort("coriolis", num_joints, self._calc_coriolis, prerequisites_of_calc=deps)
        self.DeclareVectorOutputPort("gravity", num_joints, self._calc_gravity, prerequisites_of_calc=deps)

    def _calc_coriolis(self, context, output):
        output.SetFromVector(self._kin.Eval(context).Cv)

    def _calc_gravity(self, context, output):
        output.SetFromVector(-self._kin.Eval(context).tau_g)


#: tau_coriolis; the controller adds this system's ``gravity`` output itself, and only when asked.
TERM = Term(
    key="compensation",
    system_name="compensation",
    make=lambda params, n: Compensation(n),
    name="tau_coriolis",
    sign=+1.0,
    torque="coriolis",
    kernel=lambda compensation, kin, inputs: kin.Cv,
)
