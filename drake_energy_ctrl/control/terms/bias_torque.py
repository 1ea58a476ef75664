"""A constant joint bias torque: the smallest term of eq. (2), and the example of "Adding a term".

    tau_bias = b        (n joint torques, N m, constant)

Useful to compensate a known constant joint load the robot's own model does not
hold (a cable, a tool counterweight), or to test a drive's response to a known
torque.  Off by default (``ControllerParameters.bias_torque`` None): the system is
then not built and ``tau_bias`` is logged as zero.  The torque enters eq. (2)
with a plus sign, before the clip to the effort limits, so it can never drive a
joint beyond its effort limit.
"""

from __future__ import annotations

import numpy as np

from pydrake.systems.framework import LeafSystem

from drake_energy_ctrl.control.terms.base import Term
from drake_energy_ctrl.common.validation import ConfigError, check_finite


class BiasTorque(LeafSystem):
    """A constant torque on every joint.

    .. pydrake_system::

        name: BiasTorque
        output_ports:
        - torque

    ``torque`` (n): b, N m; it depends on nothing, so Drake computes it once
    and keeps it in the cache.

    Args:
        bias: (n,) finite joint torques, N m.
    """

    def __init__(self, bias):
        super().__init__()
        self._bias = check_finite("controller.bias_torque", bias)
        if self._bias.ndim != 1:
            raise ConfigError(f"controller.bias_torque: must be one torque per joint, got shape {self._bias.shape}")
        self._bias.setflags(write=False)
        self.DeclareVectorOutputPort(
            "torque", self._bias.shape[0], self._calc_torque, prerequisites_of_calc={self.nothing_ticket()}
        )

    @property
    def bias(self) -> np.ndarray:
        return self._bias

    def _calc_torque(self, context, output):
        output.SetFromVector(self._bias)


TERM = Term(
    key="bias",
    system_name="bias_torque",
    make=lambda params, n: BiasTorque(params.bias_torque),
    name="tau_bias",
    sign=+1.0,
    enabled=lambda params: params.bias_torque is not None,
    kernel=lambda bias, kin, inputs: bias.bias,
)
