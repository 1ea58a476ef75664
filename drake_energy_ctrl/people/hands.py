"""Simulated people: hands that pull a link point (or turn a joint) at a bounded speed and force.

A person is not a constant force source (docs/user/people.md):
a hand moves at a bounded speed and pushes with a bounded force.  Each hand
of a scenario (``scenario.CartesianHand`` or ``scenario.JointHand``) is
modelled as a spring-damper between the point it holds and a *target*, where
the person means the hand to be, that walks along a path::

    t < contact            no force; the hand has not touched the robot
    t = contact            the hand grips: the target starts at the held point
                           (p_c, or the joint angle q_c), so the force starts at 0
    contact <= t           the target walks from p_c through the waypoints of
                           ``path`` at ``speed`` (m/s, rad/s) and stays
                           at the last one; it waits while the
                           spring alone already pulls with ``max_force``
                           (|K (p_target - p)| >= max_force)
    t >= release           the force falls linearly to 0 over ``release_ramp``
                           (the hand lets go), then stays 0

    F = cap( K (p_target - p) + D (v_target - v),  max_force )

where ``p``, ``v`` are the held point's position and velocity in W (a
Cartesian hand, ``F`` in N, applied to the link at that point) or the joint's
angle and rate (a joint hand, ``F`` a joint torque in N m), ``v_target`` is
the target's velocity (``speed`` along the path while it walks, else 0) and
``cap`` scales the vector down to the norm ``max_force``.

So the target never moves faster than ``speed``, the force never exceeds
``max_force``, and when the robot resists (a wall, a joint limit, the motion
spring) the person presses with the capped force instead of running ahead:
the target leads the point by at most ``max_force / K``.  When the resistance
gives way, the hand's own spring releases at most ``max_force^2 / (2 K)`` of
energy, damped by D, and the target walks on at ``speed``: the robot is moved
about as fast as the hand, not thrown.

Waypoints are in W (m) or in rad, or, with ``relative: true``, offsets from
the held point's position (angle) at contact.

:class:`HumanHands` is the Drake system of all hands of a scenario;
:class:`AppliedForceAdder` merges its forces with those of the scripted
pushes (``pushes.ExternalPushes``) before they reach the station's
``applied_spatial_force`` and ``applied_generalized_force`` inputs.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pydrake.common.value import AbstractValue
from pydrake.multibody.math import SpatialForce
from pydrake.multibody.plant import ExternallyAppliedSpatialForce
from pydrake.systems.framework import BasicVector, LeafSystem, ValueProducer

#: Defaults of a Cartesian hand: stiffness N/m, damping N s/m, force cap N.  The
#: upper end of a person's hand impedance holding a posture (Tsuji et al. 1995:
#: stiffness 0.1-1 kN/m, viscosity 5-50 N s/m): a firm push.  The person's own
#: damping is low against the iiwa's inertia at its end effector (9-45 kg
#: effective mass, mostly the drives' reflected rotor inertia): 0.1-0.3 of
#: critical, so the hand does not hide ringing.
LINK_HAND_DEFAULTS = {"stiffness": 1000.0, "damping": 50.0, "max_force": 50.0}
#: Defaults of a joint hand: stiffness N m/rad, damping N m s/rad, torque cap N m
#: (the Cartesian values at a 0.3 m lever arm, rounded).
JOINT_HAND_DEFAULTS = {"stiffness": 100.0, "damping": 5.0, "max_force": 20.0}


def hand_parameter(hand, key: str) -> float:
    """The hand's ``stiffness``, ``damping`` or ``max_force`` (its kind's default unless given)."""
    return float(getattr(hand, key))


class TargetPath:
    """A polyline from a start point through waypoints, walked at ``speed``.

    Args:
        start: (m,) the held point at contact (m = 3 for a link, 1 for a joint).
        waypoints: (k, m) the points to pass through, absolute.
        speed: > 0, m/s or rad/s.
    """

    def __init__(self, start, waypoints, speed: float):
        pts = np.vstack(
            [np.atleast_1d(np.asarray(start, dtype=float)), np.atleast_2d(np.asarray(waypoints, dtype=float))]
        )
        if not speed > 0:
            raise ValueError(f"speed must be > 0, got {speed}")
        self._pts = pts
        seg = np.diff(pts, axis=0)
        self._len = np.linalg.norm(seg, axis=1)
        self._cum = np.concatenate([[0.0], np.cumsum(self._len)])
        self._speed = float(speed)

    @property
    def length(self) -> float:
        """Total length of the path, m or rad."""
        return float(self._cum[-1])

    @property
    def speed(self) -> float:
        return self._speed

    def point(self, s: float) -> tuple[np.ndarray, np.ndarray]:
        """The point at arc length ``s`` (clipped to the path) and the unit direction there (0 at the end)."""
        if s >= self._cum[-1]:
            return self._pts[-1].copy(), np.zeros(self._pts.shape[1])
        s = max(0.0, s)
        k = int(np.searchsorted(self._cum, s, side="right")) - 1
        k = min(max(k, 0), len(self._len) - 1)  # cum[k] <= s < cum[k + 1]: segment k has length > 0
        direction = (self._pts[k + 1] - self._pts[k]) / self._len[k]
        return self._pts[k] + (s - self._cum[k]) * direction, direction

    def at(self, tau: float) -> tuple[np.ndarray, np.ndarray]:
        """Target position and velocity ``tau`` s after contact when it never waits (tau < 0: the start)."""
        p, direction = self.point(self._speed * max(0.0, tau))
        return p, (self._speed * direction if tau > 0 else np.zeros_like(direction))


def cap_norm(f: np.ndarray, limit: float) -> np.ndarray:
    """``f`` scaled down to norm ``limit`` if it is longer."""
    n = float(np.linalg.norm(f))
    return f * (limit / n) if n > limit else f


def release_scale(t: float, release: float | None, ramp: float) -> float:
    """1 before ``release``, falling linearly to 0 over ``ramp`` s, then 0."""
    if release is None or t < release:
        return 1.0
    if ramp > 0 and t < release + ramp:
        return 1.0 - (t - release) / ramp
    return 0.0


#: Discrete state per hand: gripped flag, start point (3), arc length walked.
_STATE_SIZE = 5


@dataclass
class _HandValues:
    forces: np.ndarray  # (H, 3) N, in W; 0 for joint hands
    torques: np.ndarray  # (H,) N m; 0 for Cartesian hands
    targets: np.ndarray  # (H, 3) target in W (m); joint hands: [angle, 0, 0]
    tau: np.ndarray  # (n,) generalized force of the joint hands, N m
    spatial: list  # ExternallyAppliedSpatialForce of the Cartesian hands


class HumanHands(LeafSystem):
    """All hands of a scenario, acting on the simulated plant.

    .. pydrake_system::

        name: HumanHands
        input_ports:
        - body_poses
        - body_spatial_velocities
        - state
        output_ports:
        - applied_spatial_force
        - applied_generalized_force
        - hand_force
        - hand_torque
        - hand_target

    Inputs (from the simulated station): ``body_poses`` and
    ``body_spatial_velocities``, the plant's abstract outputs indexed by
    BodyIndex; ``state`` (2 n), q (rad) then v (rad/s) of the iiwa.

    Outputs: ``applied_spatial_force``, a list of
    ``ExternallyAppliedSpatialForce`` (one per Cartesian hand, in contact or
    not); ``applied_generalized_force`` (n), the joint hands' torques, N m;
    ``hand_force`` (3 H), each hand's force on its link in W, N (0 for joint
    hands); ``hand_torque`` (H), each joint hand's torque, N m (0 for
    Cartesian hands); ``hand_target`` (3 H), each target in W, m (a joint
    hand's angle, rad, in the first of its three entries).  Before contact a
    hand's target is the held point itself.

    State: one discrete group of 5 H values, per hand ``[gripped, start(3),
    s]``, advanced by a periodic update (period ``period``): at the first
    tick at or after ``contact`` the hand grips (``start`` is the held point;
    the force acts from the next tick on, at most one period late); on each
    later tick before ``release`` the target's arc length ``s`` grows by
    ``speed * period`` unless the spring alone pulls with ``max_force``.

    Args:
        plant: the simulated (finalized) plant; gives body and joint indices.
        hands: ``scenario.CartesianHand`` and ``scenario.JointHand`` entries (validated).
        period: the latch period, s (the plant's time step).
    """

    def __init__(self, plant, hands, period: float = 1e-3):
        super().__init__()
        self._hands = list(hands)
        self._n = plant.num_velocities()
        self._nq = plant.num_positions()
        H = len(self._hands)
        self._body = []
        self._point = []
        self._q_index = []
        self._v_index = []
        self._waypoints = []
        self._K, self._D, self._F = [], [], []
        for hand in self._hands:
            self._K.append(hand_parameter(hand, "stiffness"))
            self._D.append(hand_parameter(hand, "damping"))
            self._F.append(hand_parameter(hand, "max_force"))
            if hasattr(hand, "link"):  # a CartesianHand; a JointHand names a joint
                self._body.append(plant.GetBodyByName(hand.link).index())
                self._point.append(np.asarray(hand.point, dtype=float))
                self._q_index.append(None)
                self._v_index.append(None)
                self._waypoints.append(np.asarray(hand.path, dtype=float).reshape(-1, 3))
            else:
                joint = plant.GetJointByName(hand.joint)
                self._body.append(None)
                self._point.append(None)
                self._q_index.append(joint.position_start())
                self._v_index.append(joint.velocity_start())
                self._waypoints.append(np.asarray(hand.path, dtype=float).reshape(-1, 1))
        self._poses = self.DeclareAbstractInputPort("body_poses", plant.get_body_poses_output_port().Allocate())
        self._velocities = self.DeclareAbstractInputPort(
            "body_spatial_velocities", plant.get_body_spatial_velocities_output_port().Allocate()
        )
        self._state_in = self.DeclareVectorInputPort("state", self._nq + self._n)
        self._period = float(period)
        self._paths: dict[int, tuple[tuple, TargetPath]] = {}
        self._xd = self.DeclareDiscreteState(_STATE_SIZE * H)
        if H:
            self.DeclarePeriodicDiscreteUpdateEvent(self._period, 0.0, self._update)
        deps = {
            self.time_ticket(),
            self.xd_ticket(),
            self._poses.ticket(),
            self._velocities.ticket(),
            self._state_in.ticket(),
        }
        self._values = self.DeclareCacheEntry(
            "hand_values",
            ValueProducer(allocate=lambda: AbstractValue.Make(self._zero_values()), calc=self._calc_values),
            prerequisites_of_calc=deps,
        )
        cached = {self._values.ticket()}
        self.DeclareAbstractOutputPort(
            "applied_spatial_force",
            lambda: AbstractValue.Make([ExternallyAppliedSpatialForce()]),
            lambda context, out: out.set_value(self._values.Eval(context).spatial),
            prerequisites_of_calc=cached,
        )
        self.DeclareVectorOutputPort(
            "applied_generalized_force",
            self._n,
            lambda context, out: out.SetFromVector(self._values.Eval(context).tau),
            prerequisites_of_calc=cached,
        )
        self.DeclareVectorOutputPort(
            "hand_force",
            3 * H,
            lambda context, out: out.SetFromVector(self._values.Eval(context).forces.reshape(-1)),
            prerequisites_of_calc=cached,
        )
        self.DeclareVectorOutputPort(
            "hand_torque",
            H,
            lambda context, out: out.SetFromVector(self._values.Eval(context).torques),
            prerequisites_of_calc=cached,
        )
        self.DeclareVectorOutputPort(
            "hand_target",
            3 * H,
            lambda context, out: out.SetFromVector(self._values.Eval(context).targets.reshape(-1)),
            prerequisites_of_calc=cached,
        )

    @property
    def names(self) -> list[str]:
        return [h.name for h in self._hands]

    @property
    def hands(self) -> list:
        return list(self._hands)

    def _zero_values(self) -> _HandValues:
        H = len(self._hands)
        return _HandValues(np.zeros((H, 3)), np.zeros(H), np.zeros((H, 3)), np.zeros(self._n), [])

    # -- the held points -------------------------------------------------

    def _held(self, context, k: int) -> tuple[np.ndarray, np.ndarray]:
        """Position and velocity of what hand k holds: (3,) in W, or (1,) joint angle and rate."""
        if self._body[k] is None:
            x = self._state_in.Eval(context)
            return np.array([x[self._q_index[k]]]), np.array([x[self._nq + self._v_index[k]]])
        X_WB = self._poses.Eval(context)[int(self._body[k])]
        V_WB = self._velocities.Eval(context)[int(self._body[k])]
        r_W = X_WB.rotation() @ self._point[k]
        p = X_WB.translation() + r_W
        v = V_WB.translational() + np.cross(V_WB.rotational(), r_W)
        return p, v

    def path(self, k: int, start) -> TargetPath:
        """The target path of hand k from the held point ``start`` at contact."""
        start = np.atleast_1d(np.asarray(start, dtype=float))
        key = tuple(start.tolist())
        cached = self._paths.get(k)
        if cached is None or cached[0] != key:  # keyed on the value: safe for any number of contexts
            hand = self._hands[k]
            wp = self._waypoints[k] + (start if hand.relative else 0.0)
            cached = (key, TargetPath(start, wp, hand.speed))
            self._paths[k] = cached
        return cached[1]

    def _target(self, k: int, x: np.ndarray, p: np.ndarray, t: float):
        """Target position and velocity of gripped hand k (state row x), and whether it walks on."""
        path = self.path(k, x[1 : 1 + p.size])
        p_t, direction = path.point(x[4])
        hand = self._hands[k]
        walking = (
            x[4] < path.length
            and (hand.release is None or t < hand.release)
            and self._K[k] * float(np.linalg.norm(p_t - p)) < self._F[k]
        )
        return p_t, (path.speed * direction if walking else np.zeros_like(p_t)), walking

    def _update(self, context, discrete_state):
        t = context.get_time()
        x = np.array(context.get_discrete_state_vector().value(), copy=True).reshape(-1, _STATE_SIZE)
        for k, hand in enumerate(self._hands):
            if x[k, 0] < 0.5:
                if t >= hand.contact - 1e-12:
                    p, _ = self._held(context, k)
                    x[k] = 0.0
                    x[k, 0] = 1.0
                    x[k, 1 : 1 + p.size] = p
                continue
            p, _ = self._held(context, k)
            _, _, walking = self._target(k, x[k], p, t)
            if walking:
                x[k, 4] = min(x[k, 4] + hand.speed * self._period, self.path(k, x[k, 1 : 1 + p.size]).length)
        discrete_state.get_mutable_vector().SetFromVector(x.reshape(-1))

    def _calc_values(self, context, value):
        t = context.get_time()
        xd = np.asarray(context.get_discrete_state_vector().value()).reshape(-1, _STATE_SIZE)
        out = self._zero_values()
        for k, hand in enumerate(self._hands):
            p, v = self._held(context, k)
            m = p.size
            gripped = xd[k, 0] > 0.5
            scale = release_scale(t, hand.release, hand.release_ramp) if gripped else 0.0
            if gripped:
                p_t, v_t, _ = self._target(k, xd[k], p, t)
            else:
                p_t, v_t = p, np.zeros(m)
            out.targets[k, :m] = p_t
            f = np.zeros(m)
            if scale > 0.0:
                f = scale * cap_norm(self._K[k] * (p_t - p) + self._D[k] * (v_t - v), self._F[k])
            if self._body[k] is None:
                out.torques[k] = f[0]
                out.tau[self._v_index[k]] += f[0]
            else:
                out.forces[k] = f
                applied = ExternallyAppliedSpatialForce()
                applied.body_index = self._body[k]
                applied.p_BoBq_B = self._point[k]
                applied.F_Bq_W = SpatialForce(np.zeros(3), f)
                out.spatial.append(applied)
        value.set_value(out)


class AppliedForceAdder(LeafSystem):
    """Merges external forces from several sources for the plant's inputs.

    .. pydrake_system::

        name: AppliedForceAdder
        input_ports:
        - applied_spatial_force_0
        - applied_generalized_force_0
        - ...
        output_ports:
        - applied_spatial_force
        - applied_generalized_force

    ``applied_spatial_force_i``: lists of ``ExternallyAppliedSpatialForce``,
    concatenated; ``applied_generalized_force_i`` (n), N m, summed.

    Args:
        num_sources: how many (spatial, generalized) pairs to merge.
        num_velocities: n.
        prototype: an ``AbstractValue`` of the spatial-force list (from the
            plant's input port ``Allocate()``).
    """

    def __init__(self, num_sources: int, num_velocities: int, prototype=None):
        super().__init__()
        if prototype is None:
            prototype = AbstractValue.Make([ExternallyAppliedSpatialForce()])
        self._spatial = [
            self.DeclareAbstractInputPort(f"applied_spatial_force_{i}", prototype) for i in range(num_sources)
        ]
        self._generalized = [
            self.DeclareVectorInputPort(f"applied_generalized_force_{i}", num_velocities) for i in range(num_sources)
        ]
        self.DeclareAbstractOutputPort(
            "applied_spatial_force",
            lambda: AbstractValue.Make([ExternallyAppliedSpatialForce()]),
            self._calc_spatial,
            prerequisites_of_calc={p.ticket() for p in self._spatial},
        )
        self.DeclareVectorOutputPort(
            "applied_generalized_force",
            num_velocities,
            self._calc_generalized,
            prerequisites_of_calc={p.ticket() for p in self._generalized},
        )

    def _calc_spatial(self, context, output):
        forces = []
        for port in self._spatial:
            forces.extend(port.Eval(context))
        output.set_value(forces)

    def _calc_generalized(self, context, output: BasicVector):
        output.SetFromVector(np.sum([port.Eval(context) for port in self._generalized], axis=0))
