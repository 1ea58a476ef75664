"""The whole control law of eq. (2) in one LeafSystem: a reference for tests and the benchmark.

``EnergyAwareController`` is a Diagram of one system per term, built from the
registry ``drake_energy_ctrl.control.terms.TERMS``.  ``MonolithicController`` computes
the same torque in a single calc, with none of the ports in between: it runs
the shared kinematics (``RobotKinematics.compute``), the energy scale of
eq. (12) (``energy_scale`` of the spring's unscaled energy), then each term's
kernel (``Term.kernel``: the same numerical functions as the term's calc) in
the order of the registry, feeding each term the inputs it declares, and adds
the torques with the registry's signs, clips them and guards against NaN.  So
a term added to the registry is in the reference too.  Two uses:

- a reference: its ``torque_commanded`` equals the diagram's to round-off
  (``tests/test_monolithic_reference.py``), so the wiring of the diagram
  (couplings, the lambda loop, caches, the sum and its guards) is checked
  against one straight-line evaluation;
- a yardstick: ``scripts/bench.py`` runs both in closed loop, so the ratio of
  their real-time factors is what the decomposition into systems costs.  The
  benchmark imports this file by putting ``tests/`` on ``sys.path``.

The term systems it holds (a ``MotionSpring``, a ``WallFields``...) are made by
the registry's factories and used as plain function objects; they are never
added to a diagram.
"""

from __future__ import annotations

import logging

import numpy as np

from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform
from pydrake.systems.framework import LeafSystem

from drake_energy_ctrl.control.controller import ControllerParameters
from drake_energy_ctrl.robot.kinematics import RobotKinematics
from drake_energy_ctrl.robot.model import LINK_NAMES
from drake_energy_ctrl.control.terms import TERMS
from drake_energy_ctrl.control.terms.energy_scaler import energy_scale
from drake_energy_ctrl.common.validation import check_finite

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
        params = params.for_plant(plant)
        n = plant.num_velocities()
        self._params = params
        self._add_gravity = bool(add_gravity)
        self._kinematics = RobotKinematics(plant, LINK_NAMES, params.end_effector_frame)
        enabled = [t for t in TERMS if t.is_enabled(params)]
        self._systems = {t.key: t.make(params, n) for t in enabled}
        self._E_max = self._systems["energy"].E_max
        # (kernel, system, inputs as (input port, source), name, sign, "key.port" of the torque)
        self._torque_terms = [
            (t.kernel, self._systems[t.key], tuple(t.inputs.items()), t.name, t.sign, f"{t.key}.{t.torque}")
            for t in enabled if t.name is not None
        ]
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

    @property
    def systems(self) -> dict:
        """The term systems, by ``Term.key``, used as function objects."""
        return dict(self._systems)

    def _torques(self, kin, X_WD: RigidTransform) -> tuple[dict, dict]:
        """(torque of each term by name, every value a term may read by source name) at one state."""
        # The one coupling the registry's order cannot give: lambda (eq. 12) needs the spring's
        # unscaled energy U, and the spring's torque needs lambda.
        _, U, _ = self._systems["spring"].evaluate(kin, X_WD)
        sources = {"X_WD": X_WD, "energy.lambda": energy_scale(kin.T, U, self._E_max),
                   "spring.potential_energy": U}
        torques = {}
        for kernel, system, inputs, name, _, source in self._torque_terms:
            tau = kernel(system, kin, {port: sources[src] for port, src in inputs})
            torques[name] = sources[source] = tau
        return torques, sources

    def _sum(self, kin, torques: dict) -> np.ndarray:
        """Eq. (2): the terms added in the registry's order with their signs (and gravity when asked)."""
        raw = None
        for _, _, _, name, sign, _ in self._torque_terms:
            term = torques[name]
            raw = (term if sign > 0 else -term) if raw is None else (raw + term if sign > 0 else raw - term)
        if self._add_gravity:
            raw = raw - kin.tau_g
        return raw

    def terms(self, q, v, X_WD: RigidTransform | None = None) -> dict:
        """Every term of eq. (2) at one state, by the names of the diagram's outputs.

        ``X_WD`` None means manual guidance (the current end-effector pose).
        Returns each term's torque (``tau_motion``, ``tau_damping``, ``tau_walls``,
        ``tau_jla``, ``tau_coriolis``, and any other term switched on; n each,
        N m), ``tau_gravity``, ``lambda``, ``beta``, ``U``, ``T``, ``E_total``,
        ``P_motion`` and ``torque_commanded``.
        """
        kin = self._kinematics.compute(q, v)
        X_WD = kin.X_WE if X_WD is None else X_WD
        torques, sources = self._torques(kin, X_WD)
        lam, U = sources["energy.lambda"], sources["spring.potential_energy"]
        (beta, P_motion), _ = self._systems["damping"].scale(kin.v, torques["tau_motion"], M=kin.M)
        out = dict(torques)
        out.update({
            "tau_gravity": -kin.tau_g,
            "lambda": lam, "beta": beta, "U": U, "T": kin.T, "E_total": kin.T + lam * U, "P_motion": P_motion,
            "torque_commanded": self._command(self._sum(kin, torques)),
        })
        return out

    def _command(self, raw: np.ndarray, time: float | None = None) -> np.ndarray:
        if np.all(np.isfinite(raw)):
            return np.clip(raw, -self._effort, self._effort)
        if time is not None and not self._warned:
            _log.warning("monolithic controller: non-finite term at t=%.4f s; commanding zero torque", time)
            self._warned = True
        return np.zeros_like(raw)

    def _calc_torque(self, context, output):
        kin = self._kinematics.compute(self._q.Eval(context), self._v.Eval(context))
        X_WD = kin.X_WE if self._X_WD is None else self._X_WD.Eval(context)
        torques, _ = self._torques(kin, X_WD)
        output.SetFromVector(self._command(self._sum(kin, torques), context.get_time()))
