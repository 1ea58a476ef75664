"""Joint friction of the simulated iiwa: viscous plus regularised Coulomb, as a generalized force.

The law, per joint i, with v_i the joint velocity (rad/s)::

    tau_f,i = -(Fv_i v_i + Fs_i tanh(v_i / v_s))        N m

- ``Fv`` (N m s/rad): viscous friction; ``Fs`` (N m): Coulomb friction.
- ``v_s`` (rad/s): the regularisation speed. A true Coulomb term
  ``Fs sign(v)`` jumps at v = 0 and needs a stiction (complementarity) model;
  ``tanh(v / v_s)`` replaces the jump by a slope ``Fs / v_s`` through zero.
  Above a few ``v_s`` it is the Coulomb force (``tanh(3) = 0.995``,
  ``tanh(4) = 0.9993``); below, it acts as a stiff viscous damper, so a joint
  held by a small torque creeps at a speed below ``v_s`` instead of sticking.

The torque is zero at v = 0, always opposes v (``v tau_f <= 0``, strictly
below zero for v != 0 when ``Fv + Fs > 0``), and ``|tau_f,i| <= Fs_i + Fv_i
|v_i|``. It only removes energy.

Stability. The discrete plant applies a generalized-force input as a force
held over the step, from the velocity at the step's start (explicit), so the
slope ``c = Fs / v_s + Fv`` acts like an explicit damper: a joint of
inertia m is damped without overshoot while ``h c / m < 1`` (h the step). The
iiwa's joint inertias are at least the reflected rotor inertias (1.39 kg m^2
on joints 5-7, 1.84 kg m^2 on joint 1, gear ratio 160), the largest published
``Fs`` 0.319 N m (joint 1), so with the default ``v_s = 0.01 rad/s`` ``h c / m``
is below 0.02 at 1 ms and below 0.2 at 10 ms, the longest step a scenario may
use: the friction is stable for every allowed step. ``v_s = 0.001 rad/s``
would still be stable at 1 ms (``h c / m < 0.2``) but overshoot at 10 ms.

:data:`PUBLISHED_VISCOUS` and :data:`PUBLISHED_COULOMB` are the values
identified on the LBR iiwa 14 R820 by Stuerz, Affolter and Smith, "Parameter
identification of the KUKA LBR iiwa robot including constraints on physical
feasibility", IFAC-PapersOnLine 50(1), 2017, Table 3; they are used for the
iiwa 7 R800 until values identified on it are known.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pydrake.systems.framework import BasicVector, LeafSystem

NUM_JOINTS = 7

#: Viscous friction Fv of the LBR iiwa 14 R820 (Stuerz et al. 2017, Table 3), N m s/rad.
PUBLISHED_VISCOUS = (0.2415, 0.3733, 0.1103, 0.100, 0.100, 0.1248, 0.100)
#: Coulomb friction Fs of the LBR iiwa 14 R820 (Stuerz et al. 2017, Table 3), N m.
PUBLISHED_COULOMB = (0.3191, 0.1813, 0.0730, 0.1767, 0.0346, 0.1339, 0.0871)
#: Default regularisation speed v_s of the Coulomb term, rad/s.
REGULARISATION_SPEED = 0.01


@dataclass(frozen=True)
class FrictionLaw:
    """Viscous plus regularised Coulomb friction per joint (see the module docstring).

    Attributes:
        viscous: Fv, 7 values >= 0, N m s/rad.
        coulomb: Fs, 7 values >= 0, N m.
        regularisation_speed: v_s > 0, rad/s.
    """

    viscous: tuple
    coulomb: tuple
    regularisation_speed: float = REGULARISATION_SPEED

    def __post_init__(self):
        for name in ("viscous", "coulomb"):
            a = np.asarray(getattr(self, name), dtype=float).reshape(-1)
            if a.shape != (NUM_JOINTS,) or not np.all(np.isfinite(a)) or np.any(a < 0):
                raise ValueError(f"{name}: must be {NUM_JOINTS} finite values >= 0, got {a.tolist()}")
            object.__setattr__(self, name, tuple(float(x) for x in a))
        v_s = float(self.regularisation_speed)
        if not (np.isfinite(v_s) and v_s > 0):
            raise ValueError(f"regularisation_speed: must be > 0 rad/s, got {v_s}")
        object.__setattr__(self, "regularisation_speed", v_s)
        # The law's arrays, made once: torque() runs at every plant step.
        object.__setattr__(self, "_fv", np.array(self.viscous))
        object.__setattr__(self, "_fs", np.array(self.coulomb))

    @classmethod
    def published(cls, regularisation_speed: float = REGULARISATION_SPEED) -> "FrictionLaw":
        """The iiwa 14 R820 values of Stuerz et al. (2017), Table 3."""
        return cls(PUBLISHED_VISCOUS, PUBLISHED_COULOMB, regularisation_speed)

    def torque(self, v) -> np.ndarray:
        """The friction torque on the joints at joint velocities ``v`` (7, rad/s), N m."""
        v = np.asarray(v, dtype=float)
        return -(self._fv * v + self._fs * np.tanh(v / self.regularisation_speed))


class JointFriction(LeafSystem):
    """Adds the joint friction of a :class:`FrictionLaw` to the plant's applied generalized force.

    .. pydrake_system::

        name: JointFriction
        input_ports:
        - state
        - applied_generalized_force (optional)
        output_ports:
        - generalized_force
        - friction_torque

    - ``state`` (14): q (rad) then v (rad/s) of the iiwa.
    - ``applied_generalized_force`` (7, N m): the environment's joint torques;
      unconnected counts as zero.
    - ``friction_torque`` (7, N m): ``law.torque(v)``.
    - ``generalized_force`` (7, N m): ``friction_torque`` plus the applied
      torque, for the plant's ``applied_generalized_force`` input (which takes
      one signal).

    No state; both outputs are direct feedthrough. The plant's state output
    does not depend on its force inputs, so there is no algebraic loop.
    """

    def __init__(self, law: FrictionLaw):
        super().__init__()
        self._law = law
        self._state = self.DeclareVectorInputPort("state", 2 * NUM_JOINTS)
        self._applied = self.DeclareVectorInputPort("applied_generalized_force", NUM_JOINTS)
        self.DeclareVectorOutputPort(
            "generalized_force",
            NUM_JOINTS,
            self._calc_total,
            prerequisites_of_calc={self._state.ticket(), self._applied.ticket()},
        )
        self.DeclareVectorOutputPort(
            "friction_torque", NUM_JOINTS, self._calc_friction, prerequisites_of_calc={self._state.ticket()}
        )

    @property
    def law(self) -> FrictionLaw:
        """The friction law applied."""
        return self._law

    def _friction(self, context) -> np.ndarray:
        return self._law.torque(self._state.Eval(context)[NUM_JOINTS:])

    def _calc_friction(self, context, output: BasicVector):
        output.SetFromVector(self._friction(context))

    def _calc_total(self, context, output: BasicVector):
        tau = self._friction(context)
        if self._applied.HasValue(context):
            tau = tau + self._applied.Eval(context)
        output.SetFromVector(tau)


__all__ = [
    "FrictionLaw",
    "JointFriction",
    "PUBLISHED_COULOMB",
    "PUBLISHED_VISCOUS",
    "REGULARISATION_SPEED",
]
