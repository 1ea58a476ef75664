"""The measured edge: how hard and how fast a wall (or a joint limit) can be hit and still hold.

With Table I gains the motion spring holds at most
``sqrt(2 E_max Kt)`` = 89 N; above that a constant force makes it give way at
once and the links fall into the walls' zones.  Hands moving at 0.03-0.25 m/s
with 30-100 N never crossed a wall.  The edge between the two is a property to
measure, not to hide.  For one constraint of a scenario, with the scenario's
own controller (its gains, mode and zone damping), this module finds by
bisection over short simulations:

``force``
    the largest constant force (N) on the link's origin, normal to the wall and
    into it, that the wall holds: the link starts at rest 5 mm outside the
    activation zone (d = x + 5 mm) with the desired pose at the start pose, the
    force ramps up over ``ramp`` s and is held for ``hold`` s; the wall holds
    when no point it acts on reaches d <= 0.  Measured twice: leaning in
    (``ramp`` = 1 s, slow against the spring's natural period, so what gives
    way is the spring's static limit and the wall then holds what the drives
    can) and shoved (a step, ``ramp`` = 0: the spring overshoots and gives
    way early, the link falls into the zone).
``speed``
    the largest entry speed (m/s) of the link into the zone that the wall
    stops: the link starts at the edge of the zone (d = x) moving straight at
    the wall (the minimum-norm joint velocity that gives the link that
    velocity), no external force; stopped when no point reaches d <= 0 within
    ``watch`` s.

and for a joint limit the same with a constant joint torque (N m) and an entry
rate (rad/s) of that joint alone, judged as the claim ``joint_limits`` judges
it (no pass of the controller limit, no touch of the hard stop).

The start pose is the scenario's q0 moved with Drake's ``InverseKinematics``
so that the link's origin sits at the start distance (nearest solution to q0,
joints outside their zones).  A run stops as soon as the constraint is
crossed (a simulator monitor), so failing runs are short.
"""

from __future__ import annotations

import copy
import math
import time
from dataclasses import dataclass, field

import numpy as np

from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.inverse_kinematics import InverseKinematics
from pydrake.solvers import Solve
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import EventStatus

from drake_energy_ctrl.robot.kinematics import RobotKinematics
from drake_energy_ctrl.robot.model import JOINT_NAMES, LINK_NAMES, joint_limits, make_controller_plant
from drake_energy_ctrl.config import CartesianPush, JointPush, Scenario, Sim, wall_shapes

#: Start distance outside the zone for the force edge, m (rad for a joint).
FORCE_START_MARGIN = 0.005
#: The constant force ramps up over this time, s: a person leaning in, slow
#: against the spring's natural period (about 0.4 s at the end effector), so
#: the spring's static limit is what gives way, not an overshoot.
RAMP = 1.0


@dataclass
class EdgeCase:
    """One constraint of one scenario to measure: a (wall, link) pair or a joint limit."""

    scenario: Scenario
    label: str  # e.g. "scenario 1: C1"
    wall: str | None = None
    link: str | None = None
    joint: int | None = None  # 1-7
    side: str = "upper"  # the joint limit: "upper" or "lower"


@dataclass
class EdgeResult:
    """The largest value that held, the smallest that did not, and what was tried."""

    label: str
    quantity: str  # "force_lean", "force_step" (torque for joints) or "speed"
    unit: str
    held: float  # the largest value that held (m/s, N, N m, rad/s)
    failed: float  # the smallest value that did not hold (inf: the top of the range held)
    trials: list = field(default_factory=list)  # (value, held, closest distance or margin)
    wall_time_s: float = 0.0

    def text(self) -> str:
        if math.isinf(self.failed):
            return f">= {self.held:.3g} {self.unit} (the top of the range held)"
        return f"{self.held:.3g} {self.unit} (held; {self.failed:.3g} {self.unit} crossed)"

    def to_dict(self) -> dict:
        return {
            "label": self.label,
            "quantity": self.quantity,
            "unit": self.unit,
            "held": self.held,
            "failed": None if math.isinf(self.failed) else self.failed,
            "trials": [list(t) for t in self.trials],
            "wall_time_s": self.wall_time_s,
        }


# ----------------------------------------------------------------------------
# Start poses


def _wall(scenario: Scenario, name: str):
    for shape, links in wall_shapes(scenario):
        if shape.name == name:
            return shape, links
    raise ValueError(f"scenario {scenario.name!r} has no wall {name!r}")


def _link_distance(kin, shape, link: str, q) -> tuple[float, np.ndarray, np.ndarray]:
    k = kin.compute(np.asarray(q, dtype=float), np.zeros(7))
    p = k.p_WL[LINK_NAMES.index(link)]
    d, u = shape.distance_and_direction(p[None, :])
    return float(np.ravel(d)[0]), np.asarray(u).reshape(3), p


def wall_start_pose(scenario: Scenario, wall: str, link: str, distance: float) -> np.ndarray:
    """q near the scenario's q0 with ``link``'s origin ``distance`` in front of ``wall`` (IK)."""
    plant = make_controller_plant()
    kin = RobotKinematics(plant, LINK_NAMES, scenario.controller.end_effector_frame)
    shape, _ = _wall(scenario, wall)
    q0 = np.asarray(scenario.q0, dtype=float)
    d0, u, p0 = _link_distance(kin, shape, link, q0)
    target = p0 - (d0 - distance) * u  # along the repelling direction, towards the wall
    # Only the distance is constrained: the link's origin on the plane through
    # `target` parallel to the wall (frame A: z along u), anywhere on it.
    R_WA = RotationMatrix.MakeFromOneVector(u, 2)
    c = float(u @ target)
    ik = InverseKinematics(plant)
    q = ik.q()
    prog = ik.get_mutable_prog()
    ik.AddPositionConstraint(
        plant.GetFrameByName(link),
        np.zeros(3),
        plant.world_frame(),
        RigidTransform(R_WA),
        np.array([-np.inf, -np.inf, c - 1e-5]),
        np.array([np.inf, np.inf, c + 1e-5]),
    )
    limits = joint_limits(plant)
    jl = scenario.joint_limits
    lo = limits.lower + jl.margin + jl.activation_lower + 0.02
    hi = limits.upper - jl.margin - jl.activation_upper - 0.02
    prog.AddBoundingBoxConstraint(np.minimum(lo, q0), np.maximum(hi, q0), q)
    prog.AddQuadraticErrorCost(np.eye(7), q0, q)
    prog.SetInitialGuess(q, q0)
    result = Solve(prog)
    if not result.is_success():
        raise RuntimeError(f"{scenario.name}: no pose with {link} {distance} m from {wall}")
    qs = result.GetSolution(q)
    d, _, _ = _link_distance(kin, shape, link, qs)
    if abs(d - distance) > 1e-4:
        raise RuntimeError(f"{scenario.name}: IK put {link} {d:.4f} m from {wall}, wanted {distance}")
    return qs


def _base(case: EdgeCase, q0, duration: float) -> Scenario:
    """The scenario's controller and constraints, holding the start pose, nothing else."""
    s = copy.deepcopy(case.scenario)
    s.q0 = [float(x) for x in q0]
    s.duration = duration
    s.trajectory.waypoints = []
    s.hands = []
    s.pushes = []
    s.claims = []
    if not s.simulated:
        s.robot = Sim()
    return s


# ----------------------------------------------------------------------------
# One trial


def _trial(s: Scenario, v0, watch) -> tuple[bool, float]:
    """Run ``s`` from velocity v0 (7,); ``watch(built, root_context)`` gives the margin (> 0: holding)."""
    from drake_energy_ctrl.wiring.builder import build_diagram

    built = build_diagram(s, log=False)
    sim = Simulator(built.diagram)
    root = sim.get_mutable_context()
    if v0 is not None:
        plant = built.station.plant
        plant.SetVelocities(plant.GetMyMutableContextFromRoot(root), np.asarray(v0, dtype=float))
    worst = [math.inf]

    def monitor(context):
        m = watch(built, context)
        worst[0] = min(worst[0], m)
        if m <= 0.0:
            return EventStatus.ReachedTermination(built.diagram, "crossed")
        return EventStatus.DidNothing()

    sim.set_monitor(monitor)
    sim.Initialize()
    sim.AdvanceTo(s.duration)
    return worst[0] > 0.0, worst[0]


def _wall_watch(wall: str):
    def watch(built, context):
        ctrl = built.controller
        d = ctrl.GetOutputPort("wall_distance").Eval(ctrl.GetMyContextFromRoot(context))
        model = built.model
        d = np.asarray(d).reshape(len(model.point_names), len(model.walls))
        w = model.wall_names.index(wall)
        mine = model.acts_on[:, w]
        return float(np.min(d[mine, w]))

    return watch


def _joint_watch(j: int, touch_tol: float = 1e-3):
    def watch(built, context):
        st = built.station
        q = st.GetOutputPort("position_measured").Eval(st.GetMyContextFromRoot(context))
        model = built.model
        lo, hi = model.joint_limits.q_lower[j], model.joint_limits.q_upper[j]
        hlo, hhi = model.hard_lower[j], model.hard_upper[j]
        margin = min(q[j] - lo, hi - q[j])  # to the controller limit (<= 0: passed it)
        hard = min(q[j] - hlo, hhi - q[j]) - touch_tol  # to the hard stop, less the touch tolerance
        return float(min(margin, hard))

    return watch


# ----------------------------------------------------------------------------
# Bisection


def _bisect(label, quantity, unit, top, steps, held_at) -> EdgeResult:
    start = time.perf_counter()
    result = EdgeResult(label, quantity, unit, held=0.0, failed=math.inf)
    ok, m = held_at(top)
    result.trials.append((top, ok, m))
    if ok:
        result.held = top
    else:
        lo, hi = 0.0, top
        for _ in range(steps):
            mid = 0.5 * (lo + hi)
            ok, m = held_at(mid)
            result.trials.append((mid, ok, m))
            lo, hi = (mid, hi) if ok else (lo, mid)
        result.held, result.failed = lo, hi
    result.wall_time_s = time.perf_counter() - start
    return result


def wall_force_edge(
    case: EdgeCase, *, steps: int = 6, top: float = 400.0, hold: float = 2.0, ramp: float = RAMP
) -> EdgeResult:
    """The largest constant force (N) into ``case.wall`` on ``case.link`` that the wall holds."""
    x = _activation(case)
    q0 = wall_start_pose(case.scenario, case.wall, case.link, x + FORCE_START_MARGIN)
    shape, _ = _wall(case.scenario, case.wall)
    kin = RobotKinematics(make_controller_plant(), LINK_NAMES, case.scenario.controller.end_effector_frame)
    _, u, _ = _link_distance(kin, shape, case.link, q0)

    def held_at(force):
        s = _base(case, q0, ramp + hold)
        s.pushes = [
            CartesianPush(
                name="edge",
                link=case.link,
                force=(-force * u).tolist(),
                start=0.0,
                ramp=ramp,
                hold=10.0 * hold,
                release=0.0,
            )
        ]
        return _trial(s, None, _wall_watch(case.wall))

    return _bisect(case.label, "force_lean" if ramp > 0 else "force_step", "N", top, steps, held_at)


def wall_speed_edge(case: EdgeCase, *, steps: int = 6, top: float = 3.0, watch: float = 1.0) -> EdgeResult:
    """The largest speed (m/s) at which ``case.link`` enters ``case.wall``'s zone and is stopped."""
    x = _activation(case)
    q0 = wall_start_pose(case.scenario, case.wall, case.link, x)
    shape, _ = _wall(case.scenario, case.wall)
    kin = RobotKinematics(make_controller_plant(), LINK_NAMES, case.scenario.controller.end_effector_frame)
    _, u, p = _link_distance(kin, shape, case.link, q0)
    k = kin.compute(q0, np.zeros(7))
    i = LINK_NAMES.index(case.link)
    Jv = k.translational_jacobians(np.array([i]), p[None, :])[0]
    direction = np.linalg.pinv(Jv) @ (-u)  # joint velocity giving the link unit speed into the wall

    def held_at(speed):
        return _trial(_base(case, q0, watch), speed * direction, _wall_watch(case.wall))

    return _bisect(case.label, "speed", "m/s", top, steps, held_at)


def _activation(case: EdgeCase) -> float:
    for w in case.scenario.walls:
        if w.name == case.wall:
            return float(
                w.activation_distance
                if w.activation_distance is not None
                else case.scenario.wall_field.activation_distance
            )
    raise ValueError(f"scenario {case.scenario.name!r} has no wall {case.wall!r}")


def _joint_start(case: EdgeCase, distance: float) -> tuple[np.ndarray, float]:
    """q0 with joint ``case.joint`` ``distance`` inside its zone boundary side; and the sign towards the limit."""
    plant = make_controller_plant()
    limits = joint_limits(plant)
    jl = case.scenario.joint_limits
    j = case.joint - 1
    q0 = np.asarray(case.scenario.q0, dtype=float).copy()
    if case.side == "upper":
        q0[j] = (jl.upper[j] if jl.upper is not None else limits.upper[j] - jl.margin) - distance
        return q0, 1.0
    q0[j] = (jl.lower[j] if jl.lower is not None else limits.lower[j] + jl.margin) + distance
    return q0, -1.0


def joint_torque_edge(
    case: EdgeCase, *, steps: int = 6, top: float = 200.0, hold: float = 2.0, ramp: float = RAMP
) -> EdgeResult:
    """The largest constant torque (N m) towards a joint limit that the limit field holds."""
    act = (
        case.scenario.joint_limits.activation_upper
        if case.side == "upper"
        else case.scenario.joint_limits.activation_lower
    )
    q0, sign = _joint_start(case, act + FORCE_START_MARGIN)

    def held_at(torque):
        s = _base(case, q0, ramp + hold)
        s.pushes = [
            JointPush(
                name="edge",
                joint=JOINT_NAMES[case.joint - 1],
                torque=sign * torque,
                start=0.0,
                ramp=ramp,
                hold=10.0 * hold,
                release=0.0,
            )
        ]
        return _trial(s, None, _joint_watch(case.joint - 1))

    return _bisect(case.label, "force_lean" if ramp > 0 else "force_step", "N m", top, steps, held_at)


def joint_speed_edge(case: EdgeCase, *, steps: int = 6, top: float = 3.0, watch: float = 1.0) -> EdgeResult:
    """The largest rate (rad/s) at which a joint enters its limit zone and is stopped."""
    act = (
        case.scenario.joint_limits.activation_upper
        if case.side == "upper"
        else case.scenario.joint_limits.activation_lower
    )
    q0, sign = _joint_start(case, act)
    e = np.zeros(7)
    e[case.joint - 1] = sign

    def held_at(rate):
        return _trial(_base(case, q0, watch), rate * e, _joint_watch(case.joint - 1))

    return _bisect(case.label, "speed", "rad/s", top, steps, held_at)


def measure(case: EdgeCase, *, steps: int = 6) -> list[EdgeResult]:
    """The edges of one case: [force (torque) leaning in, force (torque) as a step, entry speed]."""
    if case.joint is not None:
        return [
            joint_torque_edge(case, steps=steps),
            joint_torque_edge(case, steps=steps, ramp=0.0),
            joint_speed_edge(case, steps=steps),
        ]
    return [
        wall_force_edge(case, steps=steps),
        wall_force_edge(case, steps=steps, ramp=0.0),
        wall_speed_edge(case, steps=steps),
    ]
