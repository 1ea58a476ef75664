"""Scripted external forces on the simulated robot: ramp, hold, release.

A tool for tests and simple scenarios (the paper's experiments use hands, a
bounded-speed spring-damper; see ``hands.py``).  Each push is either a
Cartesian force (N, in W) at a point of a link, or a torque (N m) on a joint,
scaled by the profile::

    s(t) = 0                          t < start
         = (t - start) / ramp         during the ramp
         = 1                          during the hold
         = 1 - (t - t_hold) / release during the release, then 0
"""

from __future__ import annotations

import numpy as np

from pydrake.common.value import AbstractValue
from pydrake.multibody.math import SpatialForce
from pydrake.multibody.plant import ExternallyAppliedSpatialForce
from pydrake.systems.framework import LeafSystem


def push_profile(t: float, start: float, ramp: float, hold: float, release: float) -> float:
    """The scale s(t) in [0, 1] of a ramp-hold-release push."""
    if t < start:
        return 0.0
    t1 = start + ramp
    if t < t1:
        return (t - start) / ramp if ramp > 0 else 1.0
    t2 = t1 + hold
    if t < t2:
        return 1.0
    if release > 0 and t < t2 + release:
        return 1.0 - (t - t2) / release
    return 0.0


class ExternalPushes(LeafSystem):
    """Applies scripted pushes to the simulated plant.

    .. pydrake_system::

        name: ExternalPushes
        output_ports:
        - applied_spatial_force
        - applied_generalized_force
        - push_force
        - push_torque

    ``applied_spatial_force``: list of ``ExternallyAppliedSpatialForce``
    (connect to the simulated station); ``applied_generalized_force`` (n),
    N m; ``push_force`` (3 H): each push's force in W, N (0 for joint
    pushes); ``push_torque`` (H): each push's joint torque, N m (0 for
    Cartesian pushes).

    Args:
        plant: the simulated plant (for body and joint indices).
        pushes: ``scenario.CartesianPush`` and ``scenario.JointPush`` entries.
    """

    def __init__(self, plant, pushes):
        super().__init__()
        self._pushes = list(pushes)
        self._n = plant.num_velocities()
        self._bodies = []
        self._dofs = []
        for push in self._pushes:
            if hasattr(push, "link"):  # a CartesianPush; a JointPush names a joint
                self._bodies.append(plant.GetBodyByName(push.link).index())
                self._dofs.append(None)
            else:
                self._bodies.append(None)
                self._dofs.append(plant.GetJointByName(push.joint).velocity_start())
        H = len(self._pushes)
        time_only = {self.time_ticket()}
        self.DeclareAbstractOutputPort(
            "applied_spatial_force",
            lambda: AbstractValue.Make([ExternallyAppliedSpatialForce()]),
            self._calc_spatial,
            prerequisites_of_calc=time_only,
        )
        self.DeclareVectorOutputPort(
            "applied_generalized_force", self._n, self._calc_generalized, prerequisites_of_calc=time_only
        )
        self.DeclareVectorOutputPort("push_force", 3 * H, self._calc_force, prerequisites_of_calc=time_only)
        self.DeclareVectorOutputPort("push_torque", H, self._calc_torque, prerequisites_of_calc=time_only)

    @property
    def names(self) -> list[str]:
        return [p.name for p in self._pushes]

    def _scale(self, push, t: float) -> float:
        return push_profile(t, push.start, push.ramp, push.hold, push.release)

    def _calc_spatial(self, context, output):
        t = context.get_time()
        forces = []
        for push, body in zip(self._pushes, self._bodies):
            if body is None:
                continue
            f = ExternallyAppliedSpatialForce()
            f.body_index = body
            f.p_BoBq_B = np.asarray(push.point, dtype=float)
            f.F_Bq_W = SpatialForce(np.zeros(3), self._scale(push, t) * np.asarray(push.force, dtype=float))
            forces.append(f)
        output.set_value(forces)

    def _calc_generalized(self, context, output):
        t = context.get_time()
        tau = np.zeros(self._n)
        for push, dof in zip(self._pushes, self._dofs):
            if dof is not None:
                tau[dof] += self._scale(push, t) * push.torque
        output.SetFromVector(tau)

    def _calc_force(self, context, output):
        t = context.get_time()
        out = np.zeros((len(self._pushes), 3))
        for k, (push, body) in enumerate(zip(self._pushes, self._bodies)):
            if body is not None:
                out[k] = self._scale(push, t) * np.asarray(push.force, dtype=float)
        output.SetFromVector(out.reshape(-1))

    def _calc_torque(self, context, output):
        t = context.get_time()
        out = np.array(
            [self._scale(p, t) * p.torque if d is not None else 0.0 for p, d in zip(self._pushes, self._dofs)]
        )
        output.SetFromVector(out)
