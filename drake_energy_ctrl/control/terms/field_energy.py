"""The energy the repelling fields store, and the energy of the whole controller.

Eq. 10 counts the kinetic energy and the spring, ``E_total = T + lambda U``;
the wall fields (eqs. 16-22) and the joint-limit field (eqs. 23-24) store
energy too, which the paper leaves out.  ``FieldEnergy`` computes, each tick::

    V_walls  = sum over (point, wall) pairs the wall acts on of V_wall(d)
    V_jla    = sum over joints and both limits of V_jla(q)
    E_fields = T + lambda U + V_walls + V_jla

with the closed-form potentials of ``constraints.potential``: ``wall_potential``
(the integral of eq. 20's force ``sigma(d) l d`` along the distance, linear below
``d_min`` where the force is held) and ``JointLimitParameters.potential``
(``(Omega / 2) (1/d - 1/qJ)^2``, linear below ``dq_min``).  Their negative
gradients are the fields' forces, so ``E_fields`` is the mechanical energy of
the closed loop with every conservative part of eq. 2 counted; what changes it
is damping (``-beta tau_damping``, zone damping, friction), the moving desired
pose, lambda itself and what people do.

The wall part reads only the ``wall_distance`` output of ``WallFields`` (the
signed distance of each of its P rows to each of the W walls) with the
walls' per-wall stiffness and activation distance, eq. 19's gamma and
``d_min``, and the acts-on mask (P, W) of that system: it does not care what
a row is (a constrained point, or a link's body).  Zone damping is not
conservative and has no potential.

``V_fields = V_walls + V_jla`` is an output of its own, so that the energy
scaler can count the fields (``energy: {count_fields: true}``,
``terms/energy_scaler.py``) without an algebraic loop: it depends on the
kinematics and the wall distances, not on lambda.  Only ``E_fields`` reads
lambda.  Nothing here is evaluated unless a logger or the scaler asks.
"""

from __future__ import annotations

import numpy as np

from pydrake.common.value import AbstractValue
from pydrake.systems.framework import LeafSystem, ValueProducer

from drake_energy_ctrl.constraints import JointLimitParameters
from drake_energy_ctrl.constraints.potential import SERIES_TERMS
from drake_energy_ctrl.kernels.walls import walls_potential
from drake_energy_ctrl.kernels import jla
from drake_energy_ctrl.common.validation import ConfigError, check_positive


class FieldEnergy(LeafSystem):
    """V_walls, V_jla, their sum V_fields and E_fields = T + lambda U + V_fields.

    .. pydrake_system::

        name: FieldEnergy
        input_ports:
        - kinematics
        - wall_distance
        - potential_energy
        - lambda
        output_ports:
        - V_walls
        - V_jla
        - V_fields
        - E_fields

    ``wall_distance`` (P W, row-major by row of ``acts_on``): ``WallFields``'
    output, m.  ``potential_energy`` (1): the spring's unscaled U, J.
    ``lambda`` (1): the energy scale.  Every output has size 1, J.

    Args:
        acts_on: (P, W) bool, which wall acts on which row of ``wall_distance``.
        stiffness, activation_distance: (W,) or scalar l (N/m) and x (m).
        gamma, d_min: eq. 19's exponent and the saturation distance (m).
        limits: the controller's ``JointLimitParameters`` (omega = 0: V_jla = 0).
    """

    def __init__(
        self, acts_on, stiffness, activation_distance, gamma: float, d_min: float, limits: JointLimitParameters
    ):
        super().__init__()
        self._mask = np.array(acts_on, dtype=bool)  # writable and contiguous, as the kernels take it
        if self._mask.ndim != 2:
            raise ConfigError(f"field energy: acts_on must be (rows, walls), got shape {self._mask.shape}")
        P, W = self._mask.shape
        self._l = np.broadcast_to(np.asarray(stiffness, dtype=float), (W,)).copy()
        self._x = np.broadcast_to(np.asarray(activation_distance, dtype=float), (W,)).copy()
        self._gamma = check_positive("wall_field.gamma", gamma)
        self._d_min = check_positive("wall_field.d_min", d_min)
        self._limits = limits
        self._jla_args = (
            np.ascontiguousarray(limits.q_lower),
            np.ascontiguousarray(limits.q_upper),
            1.0 / np.asarray(limits.q_activation_lower),
            1.0 / np.asarray(limits.q_activation_upper),
            limits.omega,
            limits.dq_min,
        )
        self._any_wall = bool(np.any(self._mask))
        self._kin = self.DeclareAbstractInputPort("kinematics", AbstractValue.Make(object()))
        self._d = self.DeclareVectorInputPort("wall_distance", P * W)
        self._U = self.DeclareVectorInputPort("potential_energy", 1)
        self._lambda = self.DeclareVectorInputPort("lambda", 1)
        self._values = self.DeclareCacheEntry(
            "field_potentials",
            ValueProducer(allocate=lambda: AbstractValue.Make((0.0, 0.0)), calc=self._calc_values),
            prerequisites_of_calc={self._kin.ticket(), self._d.ticket()},
        )
        cached = {self._values.ticket()}
        self.DeclareVectorOutputPort("V_walls", 1, self._out(0), prerequisites_of_calc=cached)
        self.DeclareVectorOutputPort("V_jla", 1, self._out(1), prerequisites_of_calc=cached)
        self.DeclareVectorOutputPort("V_fields", 1, self._calc_V_fields, prerequisites_of_calc=cached)
        self.DeclareVectorOutputPort(
            "E_fields",
            1,
            self._calc_E_fields,
            prerequisites_of_calc=cached | {self._kin.ticket(), self._U.ticket(), self._lambda.ticket()},
        )

    def wall_energy(self, distance) -> float:
        """V_walls at wall distances ``distance`` (P, W), J."""
        if not self._any_wall:
            return 0.0
        d = np.ascontiguousarray(np.asarray(distance, dtype=float).reshape(self._mask.shape))
        # Only the pairs inside a zone (or not finite) hold energy; the rest are exactly 0.  The sum of
        # wall_potential over them, compiled (kernels.walls.walls_potential).
        return float(
            walls_potential(d, self._mask, self._x, self._l, float(self._gamma), float(self._d_min), SERIES_TERMS)
        )

    def joint_limit_energy(self, q) -> float:
        """V_jla at joint positions ``q``, J."""
        if self._limits.omega == 0.0:
            return 0.0
        return jla.potential(np.asarray(q, dtype=float), *self._jla_args)  # the sum of JointLimitParameters.potential

    def _calc_values(self, context, value):
        d = self._d.Eval(context)
        value.set_value((self.wall_energy(d), self.joint_limit_energy(self._kin.Eval(context).q)))  # (V_walls, V_jla)

    def _out(self, i: int):
        def calc(context, output):
            output.SetAtIndex(0, self._values.Eval(context)[i])

        return calc

    def _calc_V_fields(self, context, output):
        V_walls, V_jla = self._values.Eval(context)
        output.SetAtIndex(0, V_walls + V_jla)

    def _calc_E_fields(self, context, output):
        lam = float(self._lambda.Eval(context)[0])
        U = float(self._U.Eval(context)[0])
        V_walls, V_jla = self._values.Eval(context)
        output.SetAtIndex(0, self._kin.Eval(context).T + lam * U + (V_walls + V_jla))


def make_field_energy(params, walls) -> FieldEnergy:
    """The system for ``ControllerParameters`` ``params`` and the controller's ``WallFields`` ``walls``.

    The acts-on mask is the wall system's own (its rows are what its
    ``wall_distance`` output measures); the per-wall parameters are the
    parameters it was built from.
    """
    return FieldEnergy(
        walls.acts_on,
        params.wall_stiffness,
        params.activation_distance,
        params.gamma,
        params.d_min,
        params.joint_limits,
    )
