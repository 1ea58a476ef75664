"""Repelling potential fields of the Cartesian virtual walls (eqs. 16-22).

For every constrained point P (a link-frame origin, optionally more points on
a link) and every wall C that acts on its link, with signed distance ``d`` and
repelling direction ``u`` from ``constraints.WallSet`` (the paper's eqs. 17-20)::

    sigma = (1/gamma) (1/d - 1/x)^gamma          for d <= x, else 0     (eq. 19)
    f_P   = sigma(d) l d u                      (isotropic L = l I, eqs. 17-20)

Below ``d_min`` and behind the wall the force is held at its value at
``d_min``: it keeps pushing out and never divides by zero.

Which face of a finite wall each point is on is discrete state of this system
(``side``, one +1/-1 per wall and point, +1 at the start), updated after every
simulator step (at each controller tick when a zero-order hold sets the
controller's period, ``command_hold.py``) by the rule of ``constraints/rectangle.py``: it follows the point
around an edge and never changes while the point is over the rectangle.  So a
point that reaches the back of a wall around its edge is pushed away from the
back face, and ``d``, sigma and the force are continuous in the configuration.
Walls without edges (planes, spheres) need no state, and a set of them declares none.

The forces are mapped to joints with each point's translational Jacobian and
summed over all points and walls (eq. 22)::

    tau_walls = sum_P Jv_WP^T sum_C f_PC

The isotropic spring gives no moment (eq. 18 vanishes for L = l I), so only
the translational Jacobian is needed.  The paper writes this term as
``-tau_CC`` in eq. (2); here ``tau_walls`` is the torque that pushes away from
the walls and enters the sum with a plus sign.

Zone damping (off by default): ``-c_wall w(d) (v_P . u) u`` on a point inside
an activation zone moving towards the wall, with the ramp ``w`` of
``constraints.potential.zone_ramp`` rising smoothly from 0 at the activation
distance to 1 half way in (no step at the zone's edge).  It only removes energy.

The speed-aware brake (not in the paper; the shipped controller's, ``wall_field.braking``
is its share rho, 0 = off).  The field's force is bounded by the drives: along a wall's
normal u the joints can push a point P at most with ``F_drive = min_j tau_max,j / |g_j|``,
``g = Jv_WP^T u``, and the field takes out at most the energy of that force over its
zone, so a link thrown at a wall fast enough goes through.  The brake starts as early as
the point's approach speed requires, as the joint-limit brake does
(``terms/joint_limit_field.py``).  For a pair whose point moves towards the wall,
``v_u = u . v_P = g . qdot < 0``, with the point's effective mass along u ``m_u = 1 / (g^T M(q)^-1 g)``
(what a force along u meets when the joints are otherwise free), its kinetic energy along
u ``T_u = m_u v_u^2 / 2`` and ``s = max(d - d_min, d_min)`` left to go::

    r   = T_u / (rho F_drive s)                   (what rho F_drive can absorb over s)
    f_b = min(F_drive, rho F_drive r w(r)) u       w(r) = smoothstep((r - 1/2) / (1 - 1/2))

At r = 1 the brake is ``m_u v_u^2 / (2 s)``, the deceleration that stops the point at
d_min, and r does not grow past 1 under the brake alone, so it stays at rho F_drive and
leaves (1 - rho) F_drive for the field.  It acts only against an approach, so it only
removes energy; it is exactly zero while ``T_u < rho F_drive s / 2`` (every motion of the
shipped scenarios: their links approach at centimetres per second), and its onset distance
grows with the square of the approach speed, ``s_on = m_u v_u^2 / (rho F_drive)``, inside
or outside the field's zone.  ``s`` is held at d_min or more so that the brake stays a
continuous function of the velocity at and behind d_min (there it reaches the whole
``F_drive`` for an approach above about ``sqrt(2 rho F_drive d_min / m_u)``).  ``v_u`` is
computed as ``g . qdot`` with the same ``g`` as ``m_u`` and ``F_drive`` (so ``T_u`` never
exceeds the arm's kinetic energy, also where ``g`` is round-off: a point on a joint axis),
and a pair with ``|g|`` under 1e-6 N m/N (the joints cannot move the point along u) is not
braked.  It acts at
the same point as the field (the witness point in body contact) and is computed in
``kernels.walls.pair_field``; ``control/envelope.py`` credits it in the envelope.

Body contact (``wall_field: {contact: body}``, per wall ``contact``).  The paper
constrains link-frame origins (``origins``: its exact behaviour, the code path
above).  With ``body`` a wall acts on each link's body, the capsules of
``body_geometry.py`` (the model's collision geometry): for every (capsule, wall)
pair the signed distance ``d`` between the two shapes and the witness point W on
the capsule (its point nearest the wall) come from ``Wall.capsule_distance``, and
the field of eqs. 16-22 acts at W on that distance, mapped with W's Jacobian::

    tau_walls = sum_{capsule k, wall C} Jv_{W_kC}^T sigma(d_kC) l d_kC u_kC

``d`` is the minimum over the capsule's points of their distance to the wall, so
its gradient in q is ``u^T Jv_W`` at the minimiser (W held fixed to the link):
the torque is ``-dV/dq`` of ``V = sum_kC v(d_kC)`` with ``v'(d) = -sigma l d``, and
the field stays conservative while the witness point slides over the capsule.

Except where a capsule lies flat to a rectangle or plane: turning through
parallel, its nearest point jumps from one end to the other (every point is
equally near), so the torque of the force at W steps by the force times the
capsule's length in one tick (28 N m measured in a randomized trial, a
link sliding along a wall face under a push).  So, within a wall's reach
(``d`` below its activation distance), the force acts at W spread along the
capsule's axis where the axis lies (nearly) flat (``kernels.walls._spread_lambda``:
a weighted mean of 33 axis points within one sample spacing ``h`` of the
pair's distance), a continuous function of the pose.  Its distance, direction
and magnitude stay W's; the moment arm moves by less than ``h`` (1/32 of the
capsule) where the axis is steep, and the torque then differs from ``-dV/dq``
by that moment arm times the force (``spread_force=False``: the force at W,
exactly ``-dV/dq``, with the jump; ``tests/test_body_contact.py`` checks both).
Zone damping acts at the same point.  Extra points
(``wall_field.extra_points``) stay points in both modes.  The rows of
``wall_distance`` and ``sigma`` are then the capsules (named after their links),
then the extra points (``body_contact.py``); ``witness_points`` (P W 3) says
where each pair's force acts (in origins mode: the point itself).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pydrake.common.value import AbstractValue
from pydrake.systems.framework import LeafSystem, ValueProducer

from drake_energy_ctrl.constraints import WallSet
from drake_energy_ctrl.kernels.walls import pair_field
from drake_energy_ctrl.robot.kinematics import KinematicsData
from drake_energy_ctrl.control.terms.base import Signal, Term, port_scale
from drake_energy_ctrl.control.terms.body_contact import BodyContact
from drake_energy_ctrl.control.terms.joint_limit_field import BRAKING_ONSET
from drake_energy_ctrl.common.validation import ConfigError, check_positive


@dataclass(frozen=True)
class ConstrainedPoint:
    """A point the walls act on: ``link_index`` (0 = first moving link), ``p_LP`` (m, in the link frame)."""

    name: str
    link_index: int
    p_LP: tuple[float, float, float] = (0.0, 0.0, 0.0)


@dataclass
class WallFieldValues:
    """One tick of the wall field: all shapes use P points and W walls."""

    torque: np.ndarray  # (n,) N m
    distance: np.ndarray  # (P, W) m
    sigma: np.ndarray  # (P, W)
    forces: np.ndarray  # (P, 3) total repelling (+ zone damping) force on each point, N, in W
    p_WP: np.ndarray  # (P, 3) m (a capsule row: the origin of its link)
    side: np.ndarray | float = 1.0  # (W, P) side state after this tick (+1 allowed face, -1 back face)
    witness: np.ndarray | None = None  # (P, W, 3) where each pair's force acts, m; None: at p_WP
    body_side: np.ndarray | None = None  # (Wb, K) side state of the capsule pairs (body contact)


def field_rows(points, capsules=None, body=None) -> tuple:
    """The wall field's rows (``name``, ``link_index``): the points (origins only), or the capsules, then the extra points."""
    if capsules is None or body is None or not np.any(body):
        return tuple(points)
    from drake_energy_ctrl.control.terms.body_contact import body_rows

    return tuple(body_rows(points, capsules))


def field_row_names(points, walls=None, capsules=None, body=None) -> tuple[str, ...]:
    """Names of the wall field's rows (``field_rows``)."""
    return tuple(r.name for r in field_rows(points, capsules, body))


#: The lowest factor ``stiffness_scale`` can put on the wall stiffness.
MIN_STIFFNESS_SCALE = 0.5


class WallFields(LeafSystem):
    """All walls acting on all constrained points.

    .. pydrake_system::

        name: WallFields
        input_ports:
        - kinematics
        - stiffness_scale (optional)
        output_ports:
        - torque
        - wall_distance
        - sigma
        - point_forces
        - point_positions

    ``torque`` (n): tau_walls, N m.  ``wall_distance`` and ``sigma`` (P W):
    per (row, wall) pair, row-major by row, m and 1/m^gamma; sigma is 0
    for pairs whose wall does not act on the row's link.  ``point_forces``
    (3 P): repelling force on each row in W, N.  ``point_positions`` (3 P):
    p_WP (a capsule row: its link's origin), m.  ``witness_points`` (P W 3):
    where each pair's force acts, m.  A row is a point (origins mode) or a link
    capsule (body contact, see the module docstring).  ``stiffness_scale`` (1,
    optional): a factor on every wall's stiffness clamped to
    [``MIN_STIFFNESS_SCALE``, 1]: never stiffer than the scenario, never so soft
    that a wall vanishes; the walls themselves never move (unconnected: the
    scenario's stiffness).

    Args:
        walls: the walls (``constraints.WallSet``).
        points: the constrained points.
        acts_on: (P, W) bool, whether wall w acts on point p.
        stiffness: (W,) or scalar l, N/m (L = l I).
        activation_distance: (W,) or scalar x, m.
        gamma: exponent of eq. 19.
        d_min: saturation distance, m, 0 < d_min < x.
        zone_damping: c_wall, N s/m (0: off).
        num_joints: n.
        capsules: the link capsules (``body_geometry.LinkCapsules``) for body contact, or None.
        body: (W,) bool, the walls in body mode (None: all in origins mode).  With any,
            the rows (and ``acts_on``) are ``field_row_names``'s.
        ticks: the controller's ticks (``command_hold.ControllerTicks``) when it runs behind a
            zero-order hold: the sides update at those plant steps only; None: after every step.
        spread_force: body contact: the force of a capsule lying flat to a rectangle or plane
            acts at its spread witness point (the default; see the module docstring), or
            (False) at the witness point itself.
        braking: the speed-aware brake's share rho of the drives' force along u, in [0, 1)
            (0: off, the paper's field; see the module docstring).
        effort_limits: tau_max (n), N m; needed with ``braking``.
    """

    def __init__(
        self,
        walls: WallSet,
        points,
        acts_on,
        stiffness=10.0,
        activation_distance=0.05,
        gamma=2.0,
        d_min=1e-3,
        zone_damping=0.0,
        num_joints=7,
        capsules=None,
        body=None,
        ticks=None,
        spread_force: bool = True,
        braking: float = 0.0,
        effort_limits=None,
    ):
        super().__init__()
        self._ticks = ticks
        self._walls = walls
        self._body = None
        if capsules is not None and body is not None and np.any(body):
            reach = np.broadcast_to(np.asarray(activation_distance, dtype=float), (len(walls),))
            self._body = BodyContact(walls, points, capsules, body, reach=reach if spread_force else None)
            points = self._body.rows
        self._points = tuple(points)
        P, W = len(self._points), len(walls)
        self._mask = np.asarray(acts_on, dtype=bool).reshape(P, W)
        self._l = np.broadcast_to(np.asarray(stiffness, dtype=float), (W,)).copy()
        self._x = np.broadcast_to(np.asarray(activation_distance, dtype=float), (W,)).copy()
        self._gamma = check_positive("wall_field.gamma", gamma)
        self._d_min = check_positive("wall_field.d_min", d_min)
        self._c = check_positive("wall_field.zone_damping", zone_damping, strict=False)
        self._rho = check_positive("wall_field.braking", braking, strict=False)
        if self._rho >= 1.0:
            raise ConfigError(f"wall_field.braking: a share of the drives' force below 1, got {braking!r}")
        self._effort = np.zeros(num_joints)
        if self._rho > 0.0:
            if effort_limits is None:
                raise ConfigError("wall_field.braking: the brake needs the effort limits")
            self._effort = np.array(effort_limits, dtype=float).reshape(num_joints)
            if np.any(~np.isfinite(self._effort)) or np.any(self._effort <= 0.0):
                raise ConfigError(
                    f"wall_field.braking: effort limits must be finite and > 0, got {self._effort.tolist()}"
                )
        self._no_minv = np.zeros((num_joints, num_joints))
        if np.any(~np.isfinite(self._l)) or np.any(self._l < 0):
            raise ConfigError(f"wall stiffness must be >= 0, got {self._l.tolist()}")
        if np.any(~np.isfinite(self._x)) or np.any(self._x <= self._d_min):
            raise ConfigError(f"activation distances must exceed d_min {self._d_min}, got {self._x.tolist()}")
        self._link_index = np.array([p.link_index for p in self._points], dtype=np.int64)
        self._p_LP = np.array([p.p_LP for p in self._points], dtype=float).reshape(P, 3)
        self._n = num_joints
        # Walls x rows layout of the kernels.
        self._mask_T = np.ascontiguousarray(self._mask.T)
        # The default points (every link origin, base to tip) are the link poses themselves.
        self._origins_in_order = (
            P == num_joints and np.array_equal(self._link_index, np.arange(P)) and not np.any(self._p_LP)
        )
        self._kin = self.DeclareAbstractInputPort("kinematics", AbstractValue.Make(object()))
        self._stiffness_scale = self.DeclareVectorInputPort("stiffness_scale", 1)
        deps = {self._kin.ticket(), self._stiffness_scale.ticket()}
        # The face each point is on, walls-major (W, P) as the fast path computes it.
        self._side_state = None
        self._body_side_state = None
        if self._body is not None:
            self._mask_T &= self._body.valid
            self._mask = np.ascontiguousarray(self._mask_T.T)
        if walls.has_edges and P * W > 0:
            self._side_state = self.DeclareDiscreteState(np.ones(W * P))
            deps.add(self.discrete_state_ticket(self._side_state))
            if self._body is not None and self._body.has_edges:
                self._body_side_state = self.DeclareDiscreteState(np.ones(len(self._body.body_cols) * self._body.K))
                deps.add(self.discrete_state_ticket(self._body_side_state))
            self.DeclarePerStepDiscreteUpdateEvent(self._update_sides)
        self._memo_kin = self._memo_key = self._memo = None  # _calc_values' last inputs and result
        self._values = self.DeclareCacheEntry(
            "wall_field_values",
            ValueProducer(allocate=lambda: AbstractValue.Make(self._zero_values()), calc=self._calc_values),
            prerequisites_of_calc=deps,
        )
        cached = {self._values.ticket()}
        self.DeclareVectorOutputPort("torque", num_joints, self._calc_torque, prerequisites_of_calc=cached)
        self.DeclareVectorOutputPort("wall_distance", P * W, self._out("distance"), prerequisites_of_calc=cached)
        self.DeclareVectorOutputPort("sigma", P * W, self._out("sigma"), prerequisites_of_calc=cached)
        self.DeclareVectorOutputPort("point_forces", 3 * P, self._out("forces"), prerequisites_of_calc=cached)
        self.DeclareVectorOutputPort("point_positions", 3 * P, self._out("p_WP"), prerequisites_of_calc=cached)
        self.DeclareVectorOutputPort("witness_points", 3 * P * W, self._calc_witness, prerequisites_of_calc=cached)

    @property
    def point_names(self) -> tuple[str, ...]:
        return tuple(p.name for p in self._points)

    @property
    def wall_names(self) -> tuple[str, ...]:
        return self._walls.names

    @property
    def acts_on(self) -> np.ndarray:
        return self._mask.copy()

    @property
    def body_contact(self) -> np.ndarray:
        """(W,) bool: the walls that act on the link bodies (capsules) rather than on link origins."""
        return np.zeros(len(self._walls), bool) if self._body is None else self._body.body.copy()

    def _zero_values(self) -> WallFieldValues:
        P, W = self._mask.shape
        return WallFieldValues(
            np.zeros(self._n), np.zeros((P, W)), np.zeros((P, W)), np.zeros((P, 3)), np.zeros((P, 3))
        )

    def evaluate(self, kin: KinematicsData, side=None, body_side=None, stiffness_scale: float = 1.0) -> WallFieldValues:
        """The field at one kinematic state (the cache entry's calc).

        ``side`` (W, P) is the side state (see the module docstring); None: every
        point on the allowed face of every wall (right for a state that never
        went around an edge).  The returned ``side`` is the state after this tick.
        ``body_side`` (Wb, K) is the side state of the capsule pairs (body contact).

        The directions stay in the wall frames, the forces are summed over walls
        with one product and mapped to joints without forming the point
        Jacobians (O(points + joints), see ``kinematics``);
        ``tests/test_fast_paths.py`` checks the result against the formulas with
        the plant's own point Jacobians.  sigma needs no mask for d >= x: there
        d_eff = x and 1/d_eff - 1/x is exactly 0.  (A non-finite state gives NaN
        distances and sigmas, and a NaN torque, which ``TorqueSum`` turns into
        zero torque and a fault.)
        """
        P, W = self._mask.shape
        if P == 0:
            return self._zero_values()
        if self._body is not None:
            return self._evaluate_body(kin, side, body_side, stiffness_scale)
        if self._origins_in_order:
            p_WP = kin.p_WL
        else:
            p_WP = kin.point_positions(self._link_index, self._p_LP)
        if W == 0:
            values = self._zero_values()
            values.p_WP = p_WP
            return values
        walls = self._walls
        p_WP = np.ascontiguousarray(p_WP, dtype=float)
        d, u, new_side = walls.point_distances_in_world(p_WP, side)  # (W, P), (W, P, 3), (W, P)
        sig, forces, torque = self._pair_field(
            kin, d, u, np.broadcast_to(p_WP, (W, P, 3)), self._link_index, stiffness_scale
        )
        return WallFieldValues(torque, d.T, sig.T, forces, p_WP, new_side)

    def _evaluate_body(self, kin: KinematicsData, side, body_side, stiffness_scale: float = 1.0) -> WallFieldValues:
        """Body contact: every (row, wall) pair on one (W, P) layout with its own application point."""
        body = self._body
        d, u, p, p_rows, new_side, new_body_side = body.evaluate(kin, side, body_side)
        sig, forces, torque = self._pair_field(kin, d, u, p, body.link_index, stiffness_scale)
        return WallFieldValues(torque, d.T, sig.T, forces, p_rows, new_side, p.transpose(1, 0, 2), new_body_side)

    def _pair_field(self, kin: KinematicsData, d, u, p, link, stiffness_scale: float) -> tuple:
        """``kernels.walls.pair_field`` on (W, R) pairs: sigma (W, R), the forces (R, 3) and the torque (n,)."""
        W, R = d.shape
        sig, forces, torque = np.empty((W, R)), np.empty((R, 3)), np.empty(self._n)
        pair_field(
            np.ascontiguousarray(d),
            np.ascontiguousarray(u),
            np.ascontiguousarray(p),
            self._mask_T,
            link,
            self._x,
            stiffness_scale * self._l,
            self._gamma,
            self._d_min,
            self._c,
            np.ascontiguousarray(kin._axes()),
            np.ascontiguousarray(kin.v, dtype=float),
            sig,
            forces,
            torque,
            *self._brake_args(kin),
        )
        return sig, forces, torque

    def _brake_args(self, kin: KinematicsData) -> tuple:
        """The brake's arguments of ``kernels.walls.pair_field``: rho, its onset, the effort limits, M(q)^-1."""
        if self._rho == 0.0:
            return 0.0, BRAKING_ONSET, self._effort, self._no_minv
        return self._rho, BRAKING_ONSET, self._effort, np.linalg.inv(np.asarray(kin.M, dtype=float))

    @property
    def braking(self) -> float:
        """The brake's share rho of the drives' force along each wall's normal (0: off)."""
        return self._rho

    def _side(self, context):
        if self._side_state is None:
            return None
        return context.get_discrete_state(self._side_state).get_value().reshape(self._mask_T.shape)

    def _body_side(self, context):
        if self._body_side_state is None:
            return None
        return context.get_discrete_state(self._body_side_state).get_value().reshape(len(self._body.body_cols), -1)

    def _calc_values(self, context, value):
        scale = port_scale(self._stiffness_scale, context, MIN_STIFFNESS_SCALE)
        kin, side, body_side = self._kin.Eval(context), self._side(context), self._body_side(context)
        # Copies: the values may keep the side they were given, and the memo outlives this context's state.
        side = None if side is None else side.copy()
        body_side = None if body_side is None else body_side.copy()
        # Memo on the inputs (the kinematics object, which RobotKinematics reuses for an unchanged
        # state, the side states' values and the scale), so safe for any number of contexts: the
        # side update of a simulator step and the next tick read the same state (see
        # RobotKinematics._calc_kinematics) and, while no side changes, get one evaluation.
        key = (None if side is None else side.tobytes(), None if body_side is None else body_side.tobytes(), scale)
        if kin is not self._memo_kin or key != self._memo_key:
            self._memo = self.evaluate(kin, side, body_side, scale)
            self._memo_kin, self._memo_key = kin, key
        value.set_value(self._memo)

    def _update_sides(self, context, discrete_state):
        if self._ticks is not None and not self._ticks.precedes_tick(context.get_time()):
            return  # behind a hold the controller sees the state at its ticks only: the sides keep
        values = self._values.Eval(context)
        discrete_state.get_mutable_vector(self._side_state).SetFromVector(np.reshape(values.side, -1))
        if self._body_side_state is not None:
            discrete_state.get_mutable_vector(self._body_side_state).SetFromVector(np.reshape(values.body_side, -1))

    def _calc_witness(self, context, output):
        values = self._values.Eval(context)
        if values.witness is None:
            W = len(self._walls)
            output.SetFromVector(np.repeat(values.p_WP[:, None, :], W, axis=1).reshape(-1))
        else:
            output.SetFromVector(values.witness.reshape(-1))

    def _calc_torque(self, context, output):
        output.SetFromVector(self._values.Eval(context).torque)

    def _out(self, attr: str):
        def calc(context, output):
            output.SetFromVector(getattr(self._values.Eval(context), attr).reshape(-1))

        return calc


def _make(params, n: int) -> WallFields:
    P, W = len(field_row_names(params.points, params.walls, params.capsules, params.body_contact)), len(params.walls)
    acts_on = np.ones((P, W), dtype=bool) if params.acts_on is None else params.acts_on
    return WallFields(
        params.walls,
        params.points,
        acts_on,
        params.wall_stiffness,
        params.activation_distance,
        params.gamma,
        params.d_min,
        params.wall_zone_damping,
        n,
        capsules=params.capsules,
        body=params.body_contact,
        ticks=params.ticks,
        braking=params.wall_braking,
        effort_limits=params.effort_limits if params.wall_braking > 0.0 else None,
    )


TERM = Term(
    key="walls",
    system_name="wall_fields",
    make=_make,
    name="tau_walls",
    sign=+1.0,
    signals=(
        Signal("wall_distance", "wall_distance"),
        Signal("sigma", "sigma"),
        Signal("point_forces", "point_forces", log="wall_force"),
        Signal("point_positions", "point_positions", log="link_positions"),
        Signal("witness_points", "witness_points"),
    ),
    kernel=lambda walls, kin, inputs: walls.evaluate(kin).torque,
    optional_inputs=("stiffness_scale",),
)
