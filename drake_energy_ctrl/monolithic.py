"""The whole control law of eq. (2) in one LeafSystem: a reference for tests and the benchmark.

``EnergyAwareController`` is a Diagram of one system per term (the design the
project keeps).  ``MonolithicController`` computes the same torque in a single
calc, from the same numerical kernels (``RobotKinematics.compute``,
``MotionSpring.evaluate``, ``energy_scale``, ``damping_scale``,
``WallFields.evaluate``, ``JointLimitParameters``), with none of the ports in
between.  Two uses:

- a reference: its ``torque_commanded`` equals the diagram's to round-off
  (``tests/test_monolithic_reference.py``), so the wiring of the diagram
  (signs, lambda loop, beta, the sum and its guards) is checked against one
  straight-line implementation;
- a yardstick: ``scripts/bench.py`` runs both in closed loop, so the ratio of
  their real-time factors is what the decomposition into systems costs.

The sub-objects it holds (a ``RobotKinematics``, a ``MotionSpring``...) are
used as plain function objects and are never added to a diagram.
"""

from __future__ import annotations

import logging

import numpy as np

from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform
from pydrake.systems.framework import LeafSystem

from drake_energy_ctrl.controller import ControllerParameters
from drake_energy_ctrl.kinematics import RobotKinematics
from drake_energy_ctrl.model import LINK_NAMES
from drake_energy_ctrl.terms.damping_injector import damping_scale
from drake_energy_ctrl.terms.energy_scaler import energy_scale
from drake_energy_ctrl.terms.motion_spring import MotionSpring
from drake_energy_ctrl.terms.wall_fields import WallFields
from drake_energy_ctrl.validation import check_finite, check_positive, check_positive_definite

_log = logging.getLogger(__name__)


class MonolithicController(LeafSystem):
    """Eq. (2) as one system: same inputs and command as ``EnergyAwareController``.

    .. pydrake_system::

        name: MonolithicController
        input_ports:
        - position
        - velocity
        - X_WD
        output_ports:
        - torque_commanded

    ``position``, ``velocity`` (n): measured joint state.  ``X_WD``: desired
    pose (abstract ``RigidTransform``); absent in manual guidance, where the
    desired pose is the current end-effector pose.  ``torque_commanded`` (n):
    eq. (2) clipped to the effort limits, zero when a term is not finite, N m.

    Args:
        plant: the controller's own finalized MultibodyPlant.
        params: ``ControllerParameters`` (the same object the diagram takes).
        add_gravity: add gravity compensation (robots that do not compensate it).
    """

    def __init__(self, plant, params: ControllerParameters, add_gravity: bool = False):
        super().__init__()
        n = plant.num_velocities()
        self._plant = plant
        self._params = params
        self._add_gravity = bool(add_gravity)
        self._kinematics = RobotKinematics(plant, LINK_NAMES, params.end_effector_frame)
        self._spring = MotionSpring(params.Kt, params.Kr, params.Kc, n)
        self._E_max = check_positive("controller.E_max", params.E_max)
        self._B = check_positive_definite("controller.B", np.asarray(params.B, dtype=float), size=n)
        self._P_max = check_positive("controller.P_max", params.P_max)
        P, W = len(params.points), len(params.walls)
        acts_on = np.ones((P, W), dtype=bool) if params.acts_on is None else params.acts_on
        self._walls = WallFields(
            params.walls, params.points, acts_on, params.wall_stiffness, params.activation_distance,
            params.gamma, params.d_min, params.wall_zone_damping, n,
        )
        self._joint_limits = params.joint_limits
        self._c_joint = check_positive("joint_limits.zone_damping", params.joint_zone_damping, strict=False)
        self._effort = check_finite("effort_limits", params.effort_limits, shape=(n,))
        self._warned = False

        self._q = self.DeclareVectorInputPort("position", n)
        self._v = self.DeclareVectorInputPort("velocity", n)
        inputs = {self._q.ticket(), self._v.ticket()}
        self._X_WD = None
        if not params.manual_guidance:
            self._X_WD = self.DeclareAbstractInputPort("X_WD", AbstractValue.Make(RigidTransform()))
            inputs.add(self._X_WD.ticket())
        self.DeclareVectorOutputPort("torque_commanded", n, self._calc_torque, prerequisites_of_calc=inputs)

    def terms(self, q, v, X_WD: RigidTransform | None = None) -> dict:
        """Every term of eq. (2) at one state, by the names of the diagram's outputs.

        ``X_WD`` None means manual guidance (the current end-effector pose).
        Returns ``tau_motion``, ``tau_damping``, ``tau_walls``, ``tau_jla``,
        ``tau_coriolis``, ``tau_gravity`` (n each, N m), ``lambda``, ``beta``,
        ``U``, ``T``, ``E_total``, ``P_motion`` and ``torque_commanded``.
        """
        kin = self._kinematics.compute(q, v)
        tau_unit, U, _ = self._spring.evaluate(kin, kin.X_WE if X_WD is None else X_WD)
        lam = energy_scale(kin.T, U, self._E_max)
        tau_motion = lam * tau_unit
        beta, P_motion = damping_scale(tau_motion, kin.v, self._B, self._P_max)
        tau_jla = self._joint_limits.torque(kin.q)
        if self._c_joint > 0.0:
            tau_jla = tau_jla + self._joint_limits.zone_damping_torque(kin.q, kin.v, self._c_joint)
        terms = {
            "tau_motion": tau_motion,
            "tau_damping": beta * (self._B @ kin.v),
            "tau_walls": self._walls.evaluate(kin).torque,
            "tau_jla": tau_jla,
            "tau_coriolis": kin.Cv,
            "tau_gravity": -kin.tau_g,
            "lambda": lam, "beta": beta, "U": U, "T": kin.T, "E_total": kin.T + lam * U, "P_motion": P_motion,
        }
        terms["torque_commanded"] = self._command(
            terms["tau_motion"] - terms["tau_damping"] + terms["tau_walls"] + tau_jla + kin.Cv
            + (terms["tau_gravity"] if self._add_gravity else 0.0)
        )
        return terms

    def _command(self, raw: np.ndarray, time: float | None = None) -> np.ndarray:
        if np.all(np.isfinite(raw)):
            return np.clip(raw, -self._effort, self._effort)
        if time is not None and not self._warned:
            _log.warning("monolithic controller: non-finite term at t=%.4f s; commanding zero torque", time)
            self._warned = True
        return np.zeros_like(raw)

    def _calc_torque(self, context, output):
        # The straight line of ``terms`` without the bookkeeping: what the benchmark times.
        kin = self._kinematics.compute(self._q.Eval(context), self._v.Eval(context))
        X_WD = kin.X_WE if self._X_WD is None else self._X_WD.Eval(context)
        tau_unit, U, _ = self._spring.evaluate(kin, X_WD)
        tau_motion = energy_scale(kin.T, U, self._E_max) * tau_unit
        beta, _ = damping_scale(tau_motion, kin.v, self._B, self._P_max)
        tau_jla = self._joint_limits.torque(kin.q)
        if self._c_joint > 0.0:
            tau_jla = tau_jla + self._joint_limits.zone_damping_torque(kin.q, kin.v, self._c_joint)
        raw = tau_motion - beta * (self._B @ kin.v) + self._walls.evaluate(kin).torque + tau_jla + kin.Cv
        if self._add_gravity:
            raw = raw - kin.tau_g
        output.SetFromVector(self._command(raw, context.get_time()))
