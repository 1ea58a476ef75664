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

The speed-aware brake (not in the paper; the shipped controller's, ``joint_limits.braking``
is its share rho of the effort limits, 0 = off).  The field of eqs. (23)-(24) is clipped to
the effort limit tau_max,i and can absorb at most about tau_max,i times its last few
hundredths of a radian: a joint thrown at it at 1.5-2.3 rad/s goes through.  The brake
starts as early as the joint's speed requires.  For joint i moving towards a limit, with
``s = distance - dq_min`` left to go, the joint's effective inertia ``m_i = 1 / (M(q)^-1)_ii``
(the inertia the joint's own torque meets when the others are free) and its kinetic energy
``T_i = m_i qdot_i^2 / 2``::

    r_i     = T_i / (rho tau_max,i s)                 (what rho tau_max,i can absorb over s)
    tau_b,i = -sign(qdot_i) min(tau_max,i, rho tau_max,i r_i w(r_i))
    w(r)    = smoothstep((r - 1/2) / (1 - 1/2))       (0 below r = 1/2, 1 from r = 1)

At r = 1 the brake is ``m_i qdot_i^2 / (2 s)``, the deceleration that stops the joint
exactly at dq_min; there ``dr/dt = 0``, so r never passes 1 and the brake stays at or below
rho tau_max,i, leaving (1 - rho) tau_max,i for the field and the rest of eq. (2).  It acts
only against a motion towards a limit, so it only removes energy; it is zero whenever
``T_i < rho tau_max,i s / 2``, i.e. for every motion slow enough for the field alone
(0.25 rad/s from 0.2 rad: r below 0.01).  The onset distance therefore grows with the
square of the approach speed, ``s_on = m_i qdot_i^2 / (rho tau_max,i)``: a joint at
``qdot`` starts braking that far from its limit, inside or outside the field's zone.
"""

from __future__ import annotations

import numpy as np

from pydrake.common.value import AbstractValue
from pydrake.systems.framework import LeafSystem

from drake_energy_ctrl.constraints import JointLimitParameters
from drake_energy_ctrl.kernels import jla
from drake_energy_ctrl.kernels.damping import inverse_diagonal
from drake_energy_ctrl.control.terms.base import Signal, Term
from drake_energy_ctrl.common.validation import ConfigError, check_positive


#: The brake's onset: the fraction of the absorbable energy at which it starts (w(r) rises from here to 1).
BRAKING_ONSET = 0.5


def joint_limit_field_torque(
    limits: JointLimitParameters,
    q: np.ndarray,
    v: np.ndarray,
    zone_damping: float = 0.0,
    braking: float = 0.0,
    effort=None,
    M=None,
) -> np.ndarray:
    """tau_JLA of eqs. (23)-(24) at (q, v), plus zone damping when ``zone_damping`` (c_joint) > 0, plus the
    speed-aware brake when ``braking`` (rho) > 0 (needs the effort limits and the mass matrix ``M``), N m."""
    tau = limits.torque(q)
    if zone_damping > 0.0:
        tau = tau + limits.zone_damping_torque(q, v, zone_damping)
    if braking > 0.0:
        tau = tau + braking_torque(limits, q, v, M, effort, braking)
    return tau


def braking_torque(limits: JointLimitParameters, q, v, M, effort, share: float) -> np.ndarray:
    """The speed-aware brake (module docstring) at (q, v) with mass matrix ``M``, N m (compiled)."""
    f = np.ascontiguousarray
    return jla.braking(
        f(q, dtype=float),
        f(v, dtype=float),
        inverse_diagonal(f(M, dtype=float)),
        f(limits.q_lower),
        f(limits.q_upper),
        float(limits.dq_min),
        f(effort, dtype=float),
        float(share),
        BRAKING_ONSET,
    )


class JointLimitField(LeafSystem):
    """Repelling torques that keep every joint inside its limits.

    .. pydrake_system::

        name: JointLimitField
        input_ports:
        - kinematics
        output_ports:
        - torque
        - joint_limit_distance

    ``torque`` (n): tau_JLA (plus zone damping, plus the speed-aware brake), N m.
    ``joint_limit_distance`` (n): min(q - q_min, q_max - q) to the
    controller's limits, rad, negative beyond a limit.

    Args:
        limits: ``JointLimitParameters`` (controller limits, activation
            distances, Omega, dq_min).
        zone_damping: c_joint, N m s/rad (0: off).
        braking: the brake's share rho of the effort limits, in [0, 1) (0: off).
        effort_limits: tau_max (n), N m; needed with ``braking``.
    """

    def __init__(
        self, limits: JointLimitParameters, zone_damping: float = 0.0, braking: float = 0.0, effort_limits=None
    ):
        super().__init__()
        self._limits = limits
        self._c = check_positive("joint_limits.zone_damping", zone_damping, strict=False)
        self._rho = check_positive("joint_limits.braking", braking, strict=False)
        if self._rho >= 1.0:
            raise ConfigError(f"joint_limits.braking: a share of the effort limits below 1, got {braking!r}")
        if self._rho > 0.0 and (limits.omega == 0.0):
            self._rho = 0.0  # the field is off: so is its brake
        if self._rho > 0.0:
            if effort_limits is None:
                raise ConfigError("joint_limits.braking: the brake needs the effort limits")
            effort = np.asarray(effort_limits, dtype=float).ravel()
            if effort.shape != (limits.num_joints,) or not np.all(np.isfinite(effort)) or np.any(effort <= 0):
                raise ConfigError(f"effort_limits: {limits.num_joints} finite values > 0, got {effort_limits!r}")
            self._effort = np.ascontiguousarray(effort)
        else:
            self._effort = None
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

    @property
    def braking(self) -> float:
        """The brake's share rho of the effort limits (0: off)."""
        return self._rho

    @property
    def effort_limits(self):
        return self._effort

    def torque(self, q: np.ndarray, v: np.ndarray, M: np.ndarray | None = None) -> np.ndarray:
        """``joint_limit_field_torque`` at (q, v) with this system's limits, zone damping and brake (which needs
        the mass matrix ``M``), compiled, N m."""
        tau = jla.torque(q, v, *self._args)
        if self._rho > 0.0:
            tau = tau + braking_torque(self._limits, q, v, M, self._effort, self._rho)
        return tau

    def distance(self, q: np.ndarray) -> np.ndarray:
        """``joint_limit_distance`` to this system's limits, compiled, rad."""
        return jla.distance(q, *self._bounds)

    def _calc_torque(self, context, output):
        kin = self._kin.Eval(context)
        output.SetFromVector(self.torque(kin.q, kin.v, kin.M))

    def _calc_distance(self, context, output):
        output.SetFromVector(self.distance(self._kin.Eval(context).q))


TERM = Term(
    key="jla",
    system_name="joint_limit_field",
    make=lambda params, n: JointLimitField(
        params.joint_limits, params.joint_zone_damping, params.joint_braking, params.effort_limits
    ),
    name="tau_jla",
    sign=+1.0,
    signals=(Signal("joint_limit_distance", "joint_limit_distance"),),
    kernel=lambda jla, kin, inputs: joint_limit_field_torque(
        jla.limits, kin.q, kin.v, jla.zone_damping, jla.braking, jla.effort_limits, kin.M
    ),
)
