#!/usr/bin/env python3
"""Closed-loop benchmark: this project's controller against Drake's C++ InverseDynamicsController.

One process, one run, every figure measured against a baseline of the same run
(issue 5).  Closed-loop cases, each a Simulator on a 1 ms discrete iiwa plant:

- ``plant``: the simulated station (``stations.sim_station``: discrete
  MultibodyPlant, SceneGraph, the drives that add gravity compensation) with a
  constant zero command: what the plant alone costs;
- ``idc``: the same station driven by Drake's C++ ``InverseDynamicsController``
  holding the start pose (its controller plant has no gravity, since the
  station compensates gravity itself) -- the baseline (a);
- ``idc_bare``: the bare discrete plant (no station) driven by the C++
  ``InverseDynamicsController`` with gravity: no Python anywhere in the loop;
- ``project``: the same station with this project's ``EnergyAwareController``
  on scenario 1's walls (7 links x 2 walls, JLA, every term of eq. 2, the
  parameters of ``run_model.controller_parameters``), holding the start pose from
  a C++ constant source as (a) does -- (b);
- ``monolithic``: ``MonolithicController`` of ``tests/reference_controller.py``
  (the test oracle, imported by putting ``tests/`` on ``sys.path``), the same
  control law in one LeafSystem, from the same term kernels, the same
  parameters and pose -- (c);
- ``scenario`` and ``scenario_logged``: scenario 1 as ``drake-energy-ctrl
  simulate`` runs it (``builder.build_diagram``: its Python trajectory source,
  with and without the run loggers, which evaluate every exported output each
  step);
- three floors that say what limits (b): ``python_floor`` (an empty Python
  LeafSystem as the controller), ``python_kinematics`` (a Python LeafSystem
  that only runs the controller's kinematics pass) and ``project_wiring``
  ((b) with its numerical kernels replaced by constants).

Every case that holds the start pose gets the same small joint-torque
disturbance on the plant (``DISTURBANCE_NM``: a C++ ``Sine`` per joint, 0.5-1.1
Hz, on the station's ``applied_generalized_force``), so that the robot never sits
bitwise still: a controller at exact rest sees the same (q, v) every step, and
the controller's memos (``RobotKinematics``, ``WallFields``) would then skip its
numerics entirely, which no real robot's noisy sensors allow.

Each repetition advances every case by the same simulated time from the same
initial state; the order of the cases rotates from one repetition to the
next, so drift and other load hit all alike.  Reported: medians over the
repetitions and the spread (min-max); ratios are per-repetition ratios of
paired runs, then the median.  ``tick`` is the controller's share of a step:
step time of the case minus that of ``plant`` in the same repetition.

Direct ticks (no plant): the controller alone in a small diagram fed by C++
sources, one ``Eval`` of ``torque_commanded`` per tick after moving time (so
every cache is stale), minus the cost of the sources, in thread CPU time.  The scaling run does
this for 1, 3, 10, 30, 100 walls and 1, 4, 16 constrained points per link.

The full controller of issue 10 (``full_scenario``): scenario 1 with a third
wall, C3, a vertical side wall at y = -0.35 m (x from -0.2 to 0.8 m, z from 0
to 1.2 m, the allowed side y > -0.35 m), so 7 links x 3 walls in body contact
(the scenario's ``contact: body``), JLA and every term of eq. 2.  Its direct
tick is timed tick by tick over at least 1000 ticks (``tick_us_median``,
``tick_us_p99`` in ``--json``: per-tick thread CPU time of ``torque_commanded``,
the logging outputs not evaluated), and broken down per piece
(``piece_breakdown``: each system of the controller alone, its inputs fixed to
the values they have on the same ticks, on the torque path and with every
output evaluated as the loggers do).

Before timing, the monolithic reference is checked against the diagram on a
few states (torques equal to 1e-9 N m); the run stops if they differ.

Usage::

    .venv/bin/python scripts/bench.py            # full run, a few minutes
    .venv/bin/python scripts/bench.py --quick    # under 60 s
    .venv/bin/python scripts/bench.py --json     # one JSON object on stdout
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import sys
import time
from pathlib import Path

import numpy as np

# This checkout's package, and the monolithic reference, a test oracle that lives in tests/
# (tests/reference_controller.py), not in the package.
ROOT = Path(__file__).resolve().parent.parent
sys.path[:0] = [str(ROOT), str(ROOT / "tests")]

from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform
from pydrake.multibody.plant import AddMultibodyPlant, MultibodyPlant, MultibodyPlantConfig
from pydrake.systems.analysis import Simulator
from pydrake.systems.controllers import InverseDynamicsController
from pydrake.systems.framework import DiagramBuilder, LeafSystem
from pydrake.systems.primitives import ConstantValueSource, ConstantVectorSource, Sine, TrajectorySource
from pydrake.trajectories import PiecewisePolynomial

from drake_energy_ctrl.wiring.builder import build_diagram, desired_trajectory
from drake_energy_ctrl.wiring.run_model import controller_parameters
from drake_energy_ctrl.constraints import RectangleWall, WallSet
from drake_energy_ctrl.control.controller import ControllerParameters, EnergyAwareController
from drake_energy_ctrl.robot.kinematics import RobotKinematics
from drake_energy_ctrl.robot.model import LINK_NAMES, NUM_JOINTS, add_iiwa, make_controller_plant
from drake_energy_ctrl.config import load_scenario, loads_scenario
from drake_energy_ctrl.stations.interface import POSITION_MEASURED, TORQUE_COMMANDED, VELOCITY_ESTIMATED
from drake_energy_ctrl.stations.sim_station import APPLIED_GENERALIZED_FORCE, STATE, add_simulated_iiwa_station
from drake_energy_ctrl.control.terms.wall_fields import ConstrainedPoint
from reference_controller import MonolithicController

SCENARIO = ROOT / "diagrams" / "scenario1_multi_wall.yaml"
#: IDC gains: about 1.6 Hz, critically damped, on the joint accelerations.
IDC_KP, IDC_KD = 100.0, 20.0
SCALING_WALLS = (1, 3, 10, 30, 100)
SCALING_POINTS_PER_LINK = (1, 4, 16)
#: The goals of issue 5.
GOAL_VS_IDC = 0.6
GOAL_VS_MONOLITHIC = 1.0 / 1.3
GOAL_TICK_100_WALLS_US = 1000.0
EQUALITY_TOL = 1e-9


#: The third wall of the full controller (module docstring), in scenario 1's file form.
THIRD_WALL = """
  - name: C3          # vertical side wall at y = -0.35 m: restricts y (the full controller of bench.py)
    shape: !Rectangle
      corners: [[0.8, -0.35, 0.0], [-0.2, -0.35, 0.0], [-0.2, -0.35, 1.2], [0.8, -0.35, 1.2]]
      allowed_point: [0.0, 0.0, 0.5]
"""
#: Direct ticks timed one by one for tick_us_median and tick_us_p99.
FULL_TICKS = 1000


def full_scenario(path: Path = SCENARIO):
    """Scenario 1 with ``THIRD_WALL`` added to its walls: 7 links x 3 walls in body contact."""
    text = Path(path).read_text()
    head, sep, tail = text.partition("\njoint_limits:")
    if not sep:
        raise ValueError(f"{path}: no joint_limits section to put the third wall before")
    return loads_scenario(head.rstrip("\n") + "\n" + THIRD_WALL.strip("\n") + "\n" + sep + tail, source=str(path))


#: Amplitude of the joint-torque disturbance of the hold cases (module docstring), N m.
DISTURBANCE_NM = 0.05


def _disturb(builder, port) -> None:
    """Feed the hold cases' small sinusoidal joint-torque disturbance (C++ ``Sine``) to ``port``."""
    k = np.arange(NUM_JOINTS, dtype=float)
    sine = builder.AddNamedSystem("disturbance", Sine(np.full(NUM_JOINTS, DISTURBANCE_NM),
                                                      2.0 * np.pi * (0.5 + 0.1 * k), 0.9 * k))
    builder.Connect(sine.get_output_port(0), port)


def log(msg: str) -> None:
    print(msg, file=sys.stderr, flush=True)


# --------------------------------------------------------------------------
# Closed-loop cases
# --------------------------------------------------------------------------


def _idc(plant: MultibodyPlant) -> InverseDynamicsController:
    n = plant.num_positions()
    return InverseDynamicsController(plant, [IDC_KP] * n, [0.0] * n, [IDC_KD] * n, False)


def case_plant(scenario):
    b = DiagramBuilder()
    station = add_simulated_iiwa_station(b, q0=np.asarray(scenario.q0), time_step=scenario.robot.control_period)
    _disturb(b, station.GetInputPort(APPLIED_GENERALIZED_FORCE))
    zero = b.AddSystem(ConstantVectorSource(np.zeros(NUM_JOINTS)))
    b.Connect(zero.get_output_port(), station.GetInputPort(TORQUE_COMMANDED))
    return b.Build(), None


def case_idc(scenario):
    b = DiagramBuilder()
    q0 = np.asarray(scenario.q0, dtype=float)
    station = add_simulated_iiwa_station(b, q0=q0, time_step=scenario.robot.control_period)
    _disturb(b, station.GetInputPort(APPLIED_GENERALIZED_FORCE))
    plant = MultibodyPlant(0.0)
    add_iiwa(plant)
    plant.mutable_gravity_field().set_gravity_vector([0.0, 0.0, 0.0])  # the station adds gravity itself
    plant.Finalize()
    idc = b.AddSystem(_idc(plant))
    desired = b.AddSystem(ConstantVectorSource(np.concatenate([q0, np.zeros(NUM_JOINTS)])))
    b.Connect(station.GetOutputPort(STATE), idc.get_input_port_estimated_state())
    b.Connect(desired.get_output_port(), idc.get_input_port_desired_state())
    b.Connect(idc.get_output_port_control(), station.GetInputPort(TORQUE_COMMANDED))
    return b.Build(), plant


def case_idc_bare(scenario):
    b = DiagramBuilder()
    q0 = np.asarray(scenario.q0, dtype=float)
    sim_plant, _ = AddMultibodyPlant(MultibodyPlantConfig(time_step=scenario.robot.control_period), b)
    iiwa = add_iiwa(sim_plant)
    sim_plant.Finalize()
    sim_plant.SetDefaultPositions(iiwa, q0)
    _disturb(b, sim_plant.get_applied_generalized_force_input_port())
    plant = make_controller_plant()
    idc = b.AddSystem(_idc(plant))
    desired = b.AddSystem(ConstantVectorSource(np.concatenate([q0, np.zeros(NUM_JOINTS)])))
    b.Connect(sim_plant.get_state_output_port(iiwa), idc.get_input_port_estimated_state())
    b.Connect(desired.get_output_port(), idc.get_input_port_desired_state())
    b.Connect(idc.get_output_port_control(), sim_plant.get_actuation_input_port(iiwa))
    return b.Build(), plant


class ZeroController(LeafSystem):
    """The least a Python controller can do: read q and v, command zero torque (the floor of any Python system)."""

    def __init__(self, n: int = NUM_JOINTS):
        super().__init__()
        self._q = self.DeclareVectorInputPort("position", n)
        self._v = self.DeclareVectorInputPort("velocity", n)
        self._zero = np.zeros(n)
        self.DeclareVectorOutputPort("torque_commanded", n, self._calc,
                                     prerequisites_of_calc={self._q.ticket(), self._v.ticket()})

    def _calc(self, context, output):
        self._q.Eval(context)
        self._v.Eval(context)
        output.SetFromVector(self._zero)


class KinematicsOnlyController(ZeroController):
    """Reads q and v, runs the controller's kinematics pass (``RobotKinematics.compute``), commands zero torque.

    The floor of any Python controller that needs what eq. (2) needs from Drake
    each tick: link poses, two Jacobians, mass matrix, bias term, gravity.
    """

    def __init__(self):
        super().__init__()
        self._kinematics = RobotKinematics(make_controller_plant(), LINK_NAMES, "iiwa_link_7")

    def _calc(self, context, output):
        self._kinematics.compute(self._q.Eval(context), self._v.Eval(context))
        output.SetFromVector(self._zero)


def case_python_floor(scenario, controller=ZeroController):
    b = DiagramBuilder()
    station = add_simulated_iiwa_station(b, q0=np.asarray(scenario.q0), time_step=scenario.robot.control_period)
    _disturb(b, station.GetInputPort(APPLIED_GENERALIZED_FORCE))
    ctrl = b.AddNamedSystem("controller", controller())
    b.Connect(station.GetOutputPort(POSITION_MEASURED), ctrl.GetInputPort("position"))
    b.Connect(station.GetOutputPort(VELOCITY_ESTIMATED), ctrl.GetInputPort("velocity"))
    b.Connect(ctrl.GetOutputPort("torque_commanded"), station.GetInputPort(TORQUE_COMMANDED))
    return b.Build(), None


def _controller_case(scenario, make_controller):
    """A controller on the station with scenario 1's walls, holding the start pose (a C++ constant source, as (a))."""
    b = DiagramBuilder()
    q0 = np.asarray(scenario.q0, dtype=float)
    station = add_simulated_iiwa_station(b, q0=q0, time_step=scenario.robot.control_period)
    _disturb(b, station.GetInputPort(APPLIED_GENERALIZED_FORCE))
    plant = make_controller_plant()
    params = controller_parameters(scenario, plant)
    ctrl = b.AddNamedSystem("controller", make_controller(plant, params, not station.compensates_gravity))
    X_WE0 = RobotKinematics(plant, LINK_NAMES, params.end_effector_frame).compute(q0, np.zeros(NUM_JOINTS)).X_WE
    desired = b.AddNamedSystem("desired_pose", ConstantValueSource(AbstractValue.Make(X_WE0)))
    b.Connect(station.GetOutputPort(POSITION_MEASURED), ctrl.GetInputPort("position"))
    b.Connect(station.GetOutputPort(VELOCITY_ESTIMATED), ctrl.GetInputPort("velocity"))
    b.Connect(desired.get_output_port(), ctrl.GetInputPort("X_WD"))
    b.Connect(ctrl.GetOutputPort("torque_commanded"), station.GetInputPort(TORQUE_COMMANDED))
    return b.Build(), (plant, ctrl)


def case_project(scenario):
    return _controller_case(scenario, lambda plant, params, g: EnergyAwareController(plant, params, add_gravity=g))


def case_monolithic(scenario):
    return _controller_case(scenario, lambda plant, params, g: MonolithicController(plant, params, add_gravity=g))


def case_project_wiring(scenario):
    """(b) with its numerical kernels replaced by constants: what the diagram's wiring alone costs.

    Kinematics, spring, wall field and joint-limit field return their values at
    the start state (instance attributes shadow the methods, so no other case is
    touched); the ports, caches and the small terms (lambda, beta,
    compensation, the sum) still run.  No numerics can make (b) faster than this.
    """
    diagram, (plant, ctrl) = case_project(scenario)
    s = ctrl.systems
    q0 = np.asarray(scenario.q0, dtype=float)
    kin = s["kinematics"].compute(q0, np.zeros(NUM_JOINTS))
    walls_context = s["walls"].CreateDefaultContext()  # the initial side state (every point on the allowed face)
    spring = s["spring"].evaluate(kin, kin.X_WE)
    walls = s["walls"].evaluate(kin, s["walls"]._side(walls_context), s["walls"]._body_side(walls_context))
    tau_jla, d_jla = s["jla"].limits.torque(q0), s["jla"].limits.distance(q0)
    s["kinematics"].compute = lambda q, v: kin
    s["spring"].evaluate = lambda k, X, *scale: spring  # (kin, X_WD, Kt_scale)
    s["walls"].evaluate = lambda k, *state, **scale: walls  # (kin, side, body_side, stiffness_scale)
    s["jla"].torque = lambda q, v: tau_jla
    s["jla"].distance = lambda q: d_jla
    return diagram, (plant, ctrl)


def case_scenario(scenario, log_signals=False):
    """Scenario 1 as ``drake-energy-ctrl simulate`` builds it: its trajectory source, optionally its loggers."""
    built = build_diagram(scenario, log=log_signals)
    return built.diagram, built


CASES = {
    "plant": case_plant,
    "idc": case_idc,
    "idc_bare": case_idc_bare,
    "python_floor": case_python_floor,
    "python_kinematics": lambda s: case_python_floor(s, KinematicsOnlyController),
    "project_wiring": case_project_wiring,
    "project": case_project,
    "monolithic": case_monolithic,
    "scenario": case_scenario,
    "scenario_logged": lambda s: case_scenario(s, log_signals=True),
}


def run_closed_loop(diagram, duration: float) -> tuple[float, float]:
    """Wall and CPU seconds to advance a fresh simulator by ``duration`` s."""
    sim = Simulator(diagram)
    sim.Initialize()
    w0, c0 = time.perf_counter(), time.process_time()
    sim.AdvanceTo(duration)
    return time.perf_counter() - w0, time.process_time() - c0


# --------------------------------------------------------------------------
# Direct controller ticks (no plant)
# --------------------------------------------------------------------------


def _state_trajectory(q0: np.ndarray, ticks: int, dt: float):
    """A smooth joint path around q0 (and its velocity), one knot per tick."""
    t = np.arange(ticks + 1) * dt
    k = np.arange(1, NUM_JOINTS + 1)
    phase = 2.0 * np.pi * np.outer(0.5 + 0.1 * k, t)  # (n, N)
    q = q0[:, None] + 0.15 * np.sin(phase)
    v = 0.15 * 2.0 * np.pi * (0.5 + 0.1 * k)[:, None] * np.cos(phase)
    return t, q, v


class TickTimer:
    """The controller alone in a diagram fed by C++ sources; times one full evaluation per tick."""

    def __init__(self, controller, q0, X_WD: RigidTransform, ticks: int = 500, dt: float = 1e-3):
        b = DiagramBuilder()
        ctrl = b.AddSystem(controller)
        t, q, v = _state_trajectory(np.asarray(q0, dtype=float), ticks, dt)
        qs = b.AddSystem(TrajectorySource(PiecewisePolynomial.FirstOrderHold(t, q)))
        vs = b.AddSystem(TrajectorySource(PiecewisePolynomial.FirstOrderHold(t, v)))
        b.Connect(qs.get_output_port(), ctrl.GetInputPort("position"))
        b.Connect(vs.get_output_port(), ctrl.GetInputPort("velocity"))
        if ctrl.HasInputPort("X_WD"):
            xs = b.AddSystem(ConstantValueSource(AbstractValue.Make(X_WD)))
            b.Connect(xs.get_output_port(), ctrl.GetInputPort("X_WD"))
        b.ExportOutput(qs.get_output_port(), "q_source")
        b.ExportOutput(vs.get_output_port(), "v_source")
        for i in range(ctrl.num_output_ports()):
            b.ExportOutput(ctrl.get_output_port(i), f"c{i}")
        self.diagram = b.Build()
        self.context = self.diagram.CreateDefaultContext()
        self.times = t[:-1]
        self._n_ctrl = ctrl.num_output_ports()

    def _loop(self, ports) -> float:
        # Thread CPU time: a tick is short, and on a shared machine wall time mostly measures the others.
        ctx = self.context
        t0 = time.thread_time()
        for t in self.times:
            ctx.SetTime(t)
            for p in ports:
                p.Eval(ctx)
        return (time.thread_time() - t0) / len(self.times) * 1e6

    def tick_us(self, all_outputs: bool = False) -> float:
        """Microseconds per tick: torque_commanded (or every output) minus the sources alone."""
        d = self.diagram
        first = d.GetOutputPort("c0")  # torque_commanded is each controller's first output
        ports = [d.GetOutputPort(f"c{i}") for i in range(self._n_ctrl)] if all_outputs else [first]
        sources = [d.GetOutputPort("q_source"), d.GetOutputPort("v_source")]
        self._loop(ports)  # warm up
        return self._loop(ports) - self._loop(sources)


    def tick_samples_us(self) -> np.ndarray:
        """Per-tick thread CPU times (us) of ``torque_commanded``, each less the sources' median per-tick cost."""
        d, ctx = self.diagram, self.context
        first = d.GetOutputPort("c0")
        sources = [d.GetOutputPort("q_source"), d.GetOutputPort("v_source")]
        clock = time.thread_time_ns

        def samples(ports):
            out = np.empty(len(self.times))
            for i, t in enumerate(self.times):
                t0 = clock()
                ctx.SetTime(t)
                for p in ports:
                    p.Eval(ctx)
                out[i] = clock() - t0
            return out * 1e-3

        samples([first])  # warm up
        return samples([first]) - float(np.median(samples(sources)))


#: The per-piece breakdown: each system of the controller (``EnergyAwareController.systems``) and the
#: outputs it computes on the torque path, in the order of a tick.
PIECES = (
    ("kinematics", ("kinematics",)),
    ("spring", ("potential_energy", "torque")),
    ("energy", ("lambda",)),
    ("damping", ("torque",)),
    ("walls", ("torque",)),
    ("jla", ("torque",)),
    ("compensation", ("coriolis",)),
    ("sum", ("torque_commanded",)),
    ("field_energy", ()),  # read only by the loggers (and the scaler with count_fields)
)


def piece_breakdown(controller, q0, X_WD: RigidTransform, ticks: int = 500) -> dict:
    """Thread CPU us per tick of each system of ``controller`` alone: {key: (torque path, every output)}.

    Each system gets a context of its own whose inputs are fixed, tick by tick, to the values
    they have in the controller diagram on the direct-tick path (``TickTimer``); a tick sets the
    new input values (which makes the system's caches stale) and evaluates the system's outputs
    on the torque path (``PIECES``), or every output (as the loggers do).  The cost of setting
    the inputs alone is subtracted.  What the pieces do not add up to is the diagram's own routing.
    """
    timer = TickTimer(controller, q0, X_WD, ticks=ticks)
    d, root = timer.diagram, timer.context
    systems = controller.systems
    pieces = [(key, systems[key], outs) for key, outs in PIECES if key in systems]
    ports = {key: [p for p in (s.get_input_port(i) for i in range(s.num_input_ports()))] for key, s, _ in pieces}
    inputs = {key: [] for key, _, _ in pieces}  # per tick: [(port index, AbstractValue)]
    for t in timer.times:
        root.SetTime(t)
        d.GetOutputPort("c0").Eval(root)
        for key, s, _ in pieces:
            sub = s.GetMyContextFromRoot(root)
            inputs[key].append([(i, p.EvalAbstract(sub).Clone()) for i, p in enumerate(ports[key]) if p.HasValue(sub)])
    result = {}
    for key, s, outs in pieces:
        ctx = s.CreateDefaultContext()
        fixed = [(ports[key][i].FixValue(ctx, v), ) for i, v in inputs[key][0]]
        fixed = [f for (f,) in fixed]
        torque_path = [s.GetOutputPort(o) for o in outs]
        every = [s.get_output_port(i) for i in range(s.num_output_ports())]

        def loop(evaluated):
            t0 = time.thread_time()
            for values in inputs[key]:
                for f, (_, v) in zip(fixed, values):
                    f.GetMutableData().SetFrom(v)
                for p in evaluated:
                    p.Eval(ctx)
            return (time.thread_time() - t0) / len(inputs[key]) * 1e6

        loop(every)  # warm up
        base = loop([])
        result[key] = (loop(torque_path) - base, loop(every) - base)
    return result


def scaling_walls(count: int) -> WallSet:
    """``count`` rectangles around the robot, facing it, 0.45-0.95 m from the base axis."""
    walls = []
    for k in range(count):
        a = 2.0 * np.pi * k / max(count, 1) + 0.3
        radial = np.array([np.cos(a), np.sin(a), 0.0])
        n = -radial  # the allowed side is the robot's
        a1 = np.array([-np.sin(a), np.cos(a), 0.0])
        a2 = np.cross(n, a1)
        centre = (0.45 + 0.5 * ((k * 0.618) % 1.0)) * radial + np.array([0.0, 0.0, 0.4 + 0.1 * (k % 5)])
        walls.append(RectangleWall(centre, np.column_stack([a1, a2, n]), (0.3, 0.4), f"S{k}"))
    return WallSet(walls)


def scaling_points(per_link: int) -> list[ConstrainedPoint]:
    """Each link's origin, then ``per_link - 1`` points spread over the link."""
    points = []
    for i, name in enumerate(LINK_NAMES):
        points.append(ConstrainedPoint(name, i))
        for k in range(1, per_link):
            s = k / per_link
            p = (0.04 * np.cos(7.0 * s), 0.04 * np.sin(7.0 * s), 0.18 * s)
            points.append(ConstrainedPoint(f"{name}/p{k}", i, p))
    return points


def scaling_run(plant, q0, X_WD, reps: int, ticks: int):
    """Direct controller tick (us) for every (walls, points per link) pair: {(W, k): [us per rep]}."""
    timers = {}
    for W in SCALING_WALLS:
        for k in SCALING_POINTS_PER_LINK:
            params = ControllerParameters(walls=scaling_walls(W), points=scaling_points(k))
            timers[(W, k)] = TickTimer(EnergyAwareController(plant, params), q0, X_WD, ticks=ticks)
    results = {key: [] for key in timers}
    for r in range(reps):
        keys = list(timers)
        keys = keys[r % len(keys):] + keys[: r % len(keys)]
        for key in keys:
            results[key].append(timers[key].tick_us())
    return results


# --------------------------------------------------------------------------
# The monolithic reference equals the diagram
# --------------------------------------------------------------------------


def check_monolithic(scenario, count: int = 6) -> float:
    """Largest |torque difference| between the diagram and the monolithic reference, N m."""
    plant = make_controller_plant()
    params = controller_parameters(scenario, plant)
    diagram = EnergyAwareController(plant, params)
    mono = MonolithicController(plant, params)
    traj = desired_trajectory(scenario, plant)
    rng = np.random.default_rng(5)
    lo, hi = plant.GetPositionLowerLimits(), plant.GetPositionUpperLimits()
    q0 = np.asarray(scenario.q0, dtype=float)
    worst = 0.0
    for k in range(count):
        # Near the start pose, then anywhere (links behind walls, joints near limits).
        q = q0 + rng.normal(scale=0.3, size=NUM_JOINTS) if k % 2 else rng.uniform(0.95 * lo, 0.95 * hi)
        v = rng.normal(scale=0.1 + 0.5 * k, size=NUM_JOINTS)
        X_WD = traj.value(20.0 * k / count)
        taus = []
        for system in (diagram, mono):
            ctx = system.CreateDefaultContext()
            system.GetInputPort("position").FixValue(ctx, q)
            system.GetInputPort("velocity").FixValue(ctx, v)
            system.GetInputPort("X_WD").FixValue(ctx, AbstractValue.Make(X_WD))
            taus.append(np.array(system.GetOutputPort("torque_commanded").Eval(ctx)))
        worst = max(worst, float(np.max(np.abs(taus[0] - taus[1]))))
    return worst


# --------------------------------------------------------------------------
# Statistics and report
# --------------------------------------------------------------------------


def summary(values) -> dict:
    v = sorted(values)
    return {"median": statistics.median(v), "min": v[0], "max": v[-1], "n": len(v)}


def spread_pct(s: dict) -> float:
    return 100.0 * (s["max"] - s["min"]) / s["median"] if s["median"] else float("nan")


def fmt_range(s: dict, digits: int = 1) -> str:
    return f"{s['median']:.{digits}f} [{s['min']:.{digits}f}-{s['max']:.{digits}f}]"


def fit_linear(results) -> tuple[float, float]:
    """Least-squares tick = a + b * (points x walls); returns (a us, b us per pair)."""
    x = np.array([W * 7 * k for (W, k) in results], dtype=float)
    y = np.array([statistics.median(v) for v in results.values()])
    b, a = np.polyfit(x, y, 1)
    return float(a), float(b)


def plot_scaling(results, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    path.parent.mkdir(parents=True, exist_ok=True)
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(11, 4.2))
    for k in SCALING_POINTS_PER_LINK:
        med = [statistics.median(results[(W, k)]) for W in SCALING_WALLS]
        lo = [min(results[(W, k)]) for W in SCALING_WALLS]
        hi = [max(results[(W, k)]) for W in SCALING_WALLS]
        ax1.errorbar(SCALING_WALLS, med, yerr=[np.subtract(med, lo), np.subtract(hi, med)], marker="o",
                     capsize=3, label=f"{k} point{'s' if k > 1 else ''} per link ({7 * k} points)")
        ax2.plot([W * 7 * k for W in SCALING_WALLS], med, "o", label=f"{7 * k} points")
    a, b = fit_linear(results)
    x = np.linspace(0, 7 * max(SCALING_WALLS) * max(SCALING_POINTS_PER_LINK), 50)
    ax2.plot(x, a + b * x, "k--", lw=1, label=f"fit {a:.0f} us + {1e3 * b:.1f} ns x pairs")
    for ax in (ax1, ax2):
        ax.axhline(GOAL_TICK_100_WALLS_US, color="r", lw=1, ls=":", label="1 ms (FRI cycle)")
        ax.set_ylabel("controller tick, us")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    ax1.set_xscale("log")
    ax1.set_xlabel("walls")
    ax1.set_title("EnergyAwareController tick vs walls")
    ax2.set_xlabel("point-wall pairs")
    ax2.set_title("tick vs pairs (median)")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="fewer, shorter repetitions (under 60 s)")
    ap.add_argument("--json", action="store_true", help="print one JSON object on stdout (tables go to stderr)")
    ap.add_argument("--reps", type=int, help="closed-loop repetitions (default 7, quick 3)")
    ap.add_argument("--duration", type=float, help="simulated seconds per repetition (default 2.0, quick 0.5)")
    ap.add_argument("--scenario", type=Path, default=SCENARIO)
    ap.add_argument("--plot", type=Path, default=ROOT / "out" / "bench" / "scaling.png",
                    help="scaling plot (PNG); '' for none")
    ap.add_argument("--no-scaling", action="store_true", help="skip the scaling run")
    args = ap.parse_args(argv)
    reps = args.reps or (3 if args.quick else 7)
    duration = args.duration or (0.5 if args.quick else 2.0)
    tick_reps, ticks = (3, 150) if args.quick else (5, 500)
    out = (lambda m: log(m)) if args.json else print
    started = time.perf_counter()

    scenario = load_scenario(args.scenario)
    dt = scenario.robot.control_period
    worst = check_monolithic(scenario)
    out(f"monolithic reference vs diagram: max |torque difference| {worst:.2e} N m on 6 states "
        f"({'ok' if worst <= EQUALITY_TOL else 'FAIL'}, tolerance {EQUALITY_TOL:g})")
    if not worst <= EQUALITY_TOL:
        log("error: the monolithic reference does not compute the diagram's torques; not benchmarking")
        return 1

    log("building the closed-loop cases ...")
    built = {name: make(scenario) for name, make in CASES.items()}
    for name, (diagram, _) in built.items():
        run_closed_loop(diagram, 0.02)  # warm up (first-call costs, allocations)

    log(f"closed loop: {reps} interleaved repetitions x {duration} s simulated per case ...")
    names = list(built)
    wall = {name: [] for name in names}
    cpu = {name: [] for name in names}
    for r in range(reps):
        order = names[r % len(names):] + names[: r % len(names)]
        for name in order:
            w, c = run_closed_loop(built[name][0], duration)
            wall[name].append(w)
            cpu[name].append(c)
    steps = round(duration / dt)
    rtf = {n: summary([duration / w for w in wall[n]]) for n in names}
    rtf_cpu = {n: summary([duration / c for c in cpu[n]]) for n in names}
    step_us = {n: summary([w / steps * 1e6 for w in wall[n]]) for n in names}
    tick = {n: summary([(w - p) / steps * 1e6 for w, p in zip(wall[n], wall["plant"])]) for n in names}
    pairs = (("project", "idc"), ("project", "monolithic"), ("project", "idc_bare"), ("scenario", "idc"),
             ("scenario_logged", "idc"), ("monolithic", "idc"), ("project_wiring", "idc"),
             ("python_kinematics", "idc"))
    # RTF(a) / RTF(b) = time(b) / time(a), per repetition (the paired runs of one round).
    ratio = {f"{a}_vs_{b}": summary([wb / wa for wa, wb in zip(wall[a], wall[b])]) for a, b in pairs}
    ratio_cpu = {f"{a}_vs_{b}": summary([cb / ca for ca, cb in zip(cpu[a], cpu[b])]) for a, b in pairs}

    log("direct controller ticks (no plant) ...")
    plant = make_controller_plant()
    params = controller_parameters(scenario, plant)
    q0 = np.asarray(scenario.q0, dtype=float)
    X_WD = desired_trajectory(scenario, plant).value(5.0)
    timers = {
        "project": TickTimer(EnergyAwareController(plant, params), q0, X_WD, ticks=ticks),
        "monolithic": TickTimer(MonolithicController(plant, params), q0, X_WD, ticks=ticks),
    }
    direct = {"project": [], "project_all_outputs": [], "monolithic": []}
    for _ in range(tick_reps):
        direct["project"].append(timers["project"].tick_us())
        direct["project_all_outputs"].append(timers["project"].tick_us(all_outputs=True))
        direct["monolithic"].append(timers["monolithic"].tick_us())
    direct = {k: summary(v) for k, v in direct.items()}
    trajectory = desired_trajectory(scenario, plant)
    sweep = np.linspace(0.0, scenario.duration, ticks)
    pose_us = []
    for _ in range(tick_reps):
        t0 = time.thread_time()
        for t in sweep:
            trajectory.value(t)
        pose_us.append((time.thread_time() - t0) / len(sweep) * 1e6)
    direct["desired_pose"] = summary(pose_us)

    log(f"full controller (7 links x 3 walls, body contact): {FULL_TICKS} direct ticks, per-piece breakdown ...")
    full_params = controller_parameters(full_scenario(args.scenario), plant)
    full_samples = TickTimer(EnergyAwareController(plant, full_params), q0, X_WD, ticks=FULL_TICKS).tick_samples_us()
    full_tick = {"median": float(np.median(full_samples)), "p99": float(np.percentile(full_samples, 99)),
                 "mean": float(np.mean(full_samples)), "n": int(full_samples.size)}
    pieces = piece_breakdown(EnergyAwareController(plant, full_params), q0, X_WD, ticks=ticks)

    scaling = None
    if not args.no_scaling:
        log("scaling run ...")
        scaling = scaling_run(plant, q0, X_WD, tick_reps, ticks)
        if args.plot and str(args.plot):
            plot_scaling(scaling, args.plot)

    # ---------------------------------------------------------------- report
    lines = []
    lines.append(f"Closed loop, 1 ms discrete iiwa plant; {reps} interleaved repetitions of {duration:g} s "
                 f"simulated ({steps} steps); median [min-max]")
    lines.append("")
    lines.append("| case | RTF | RTF in CPU time | us per step | controller us per tick (step - plant) |")
    lines.append("|---|---|---|---|---|")
    labels = {
        "plant": "plant alone (station, zero command)",
        "idc_bare": "C++ InverseDynamicsController, bare plant",
        "idc": "(a) C++ InverseDynamicsController, station",
        "python_floor": "one empty Python LeafSystem (reads q, v; zero command)",
        "python_kinematics": "one Python LeafSystem doing only the kinematics pass (zero command)",
        "project": "(b) EnergyAwareController, scenario 1 walls, holding the start pose",
        "scenario": "scenario 1 as simulated: (b) following its trajectory",
        "scenario_logged": "scenario 1 as simulated, with the run loggers",
        "monolithic": "(c) monolithic reference",
        "project_wiring": "(b) with its numerics replaced by constants (the wiring alone)",
    }
    for n in ("plant", "idc_bare", "idc", "python_floor", "python_kinematics", "project_wiring", "project",
              "monolithic", "scenario", "scenario_logged"):
        t = "-" if n == "plant" else (fmt_range(tick[n]) if n != "idc_bare" else "n/a (other plant)")
        lines.append(f"| {labels[n]} | {fmt_range(rtf[n], 2)} | {fmt_range(rtf_cpu[n], 2)} | "
                     f"{fmt_range(step_us[n])} | {t} |")
    lines.append("")
    lines.append("| ratio of RTFs (paired repetitions) | wall clock | CPU time | goal |")
    lines.append("|---|---|---|---|")
    rows = (("project_vs_idc", "(b)/(a) project / IDC", f">= {GOAL_VS_IDC}"),
            ("project_vs_monolithic", "(b)/(c) project / monolithic", f">= {GOAL_VS_MONOLITHIC:.3f} (within 1.3 x)"),
            ("project_vs_idc_bare", "(b) / IDC on the bare plant", "-"),
            ("scenario_vs_idc", "scenario 1 run / (a)", "-"),
            ("scenario_logged_vs_idc", "scenario 1 run, logged / (a)", "-"),
            ("project_wiring_vs_idc", "(b) wiring alone / (a): the bound for any numerics", "-"),
            ("python_kinematics_vs_idc", "kinematics pass alone / (a)", "-"))
    for key, label, goal in rows:
        lines.append(f"| {label} | {fmt_range(ratio[key], 3)} | {fmt_range(ratio_cpu[key], 3)} | {goal} |")
    lines.append("")
    lines.append("Direct controller tick, no plant (us, median [min-max]):")
    lines.append(f"  EnergyAwareController, torque_commanded: {fmt_range(direct['project'])}; "
                 f"every output (as logged): {fmt_range(direct['project_all_outputs'])}; "
                 f"monolithic: {fmt_range(direct['monolithic'])}; scenario 1's desired pose "
                 f"(DesiredPoseTrajectory.value, per step of the scenario runs): {fmt_range(direct['desired_pose'])}")
    lines.append("")
    lines.append(f"Full controller (scenario 1 + C3: 7 links x 3 walls, body contact, JLA, every term), direct tick "
                 f"over {full_tick['n']} ticks, per-tick thread CPU time: median {full_tick['median']:.1f} us, "
                 f"p99 {full_tick['p99']:.1f} us (goal: median <= 100, p99 <= 250)")
    lines.append("")
    lines.append("| piece (each system alone, us per tick) | torque path | every output (as logged) |")
    lines.append("|---|---|---|")
    for key, (path_us, every_us) in pieces.items():
        lines.append(f"| {key} | {path_us:.1f} | {every_us:.1f} |")
    lines.append(f"| sum of the pieces | {sum(p for p, _ in pieces.values()):.1f} | "
                 f"{sum(e for _, e in pieces.values()):.1f} |")
    noise = max(spread_pct(s) for s in step_us.values())
    lines.append(f"Noise: the largest min-max spread of a case's us per step is {noise:.0f}% of its median "
                 f"(2 shared cores; load average {os.getloadavg()[0]:.2f} at the end).")
    if scaling is not None:
        lines.append("")
        lines.append("Scaling: EnergyAwareController tick (us, direct, median over "
                     f"{tick_reps} repetitions) vs walls and constrained points per link (7 links)")
        lines.append("")
        lines.append("| walls | " + " | ".join(f"{k} per link ({7 * k} points)" for k in SCALING_POINTS_PER_LINK) + " |")
        lines.append("|---|" + "---|" * len(SCALING_POINTS_PER_LINK))
        for W in SCALING_WALLS:
            cells = [f"{statistics.median(scaling[(W, k)]):.0f}" for k in SCALING_POINTS_PER_LINK]
            lines.append(f"| {W} | " + " | ".join(cells) + " |")
        a, b = fit_linear(scaling)
        lines.append("")
        lines.append(f"Linear fit: tick = {a:.0f} us + {1e3 * b:.1f} ns x (points x walls)"
                     + (f"; plot: {args.plot}" if args.plot and str(args.plot) else ""))
    lines.append(f"Wall time of the benchmark: {time.perf_counter() - started:.0f} s")
    out("\n".join(lines))

    if args.json:
        tick_100 = statistics.median(scaling[(100, 1)]) if scaling else None
        result = {
            "rtf_baseline_idc": rtf["idc"]["median"],
            "rtf_project": rtf["project"]["median"],
            "rtf_monolithic": rtf["monolithic"]["median"],
            "ratio_project_vs_idc": ratio["project_vs_idc"]["median"],
            "ratio_project_vs_monolithic": ratio["project_vs_monolithic"]["median"],
            "tick_us_project": tick["project"]["median"],
            "tick_us_100_walls": tick_100,
            "rtf_idc_bare_plant": rtf["idc_bare"]["median"],
            "rtf_plant": rtf["plant"]["median"],
            "rtf_python_floor": rtf["python_floor"]["median"],
            "rtf_python_kinematics": rtf["python_kinematics"]["median"],
            "rtf_project_wiring": rtf["project_wiring"]["median"],
            "rtf_scenario": rtf["scenario"]["median"],
            "rtf_scenario_logged": rtf["scenario_logged"]["median"],
            "tick_us_project_direct": direct["project"]["median"],
            "tick_us_project_all_outputs_direct": direct["project_all_outputs"]["median"],
            "tick_us_monolithic_direct": direct["monolithic"]["median"],
            "tick_us_monolithic": tick["monolithic"]["median"],
            "tick_us_median": full_tick["median"],
            "tick_us_p99": full_tick["p99"],
            "tick_full_controller_us": full_tick,
            "tick_pieces_us": {k: {"torque_path": a, "all_outputs": b} for k, (a, b) in pieces.items()},
            "rtf": rtf,
            "rtf_cpu_time": rtf_cpu,
            "step_us": step_us,
            "tick_us": {n: tick[n] for n in names if n not in ("plant", "idc_bare")},
            "ratios": ratio,
            "ratios_cpu_time": ratio_cpu,
            "direct_tick_us": direct,
            "scaling_tick_us": (
                {f"{W}x{k}": summary(v) for (W, k), v in scaling.items()} if scaling else None
            ),
            "monolithic_max_abs_difference": worst,
            "goals": {"ratio_project_vs_idc": GOAL_VS_IDC, "ratio_project_vs_monolithic": GOAL_VS_MONOLITHIC,
                      "tick_us_100_walls": GOAL_TICK_100_WALLS_US},
            "config": {"quick": args.quick, "reps": reps, "duration_s": duration, "time_step_s": dt,
                       "scenario": str(args.scenario), "python": platform.python_version(),
                       "machine": platform.machine(), "cpus": os.cpu_count(),
                       "load_average": os.getloadavg()[0],
                       "wall_time_s": time.perf_counter() - started},
        }
        print(json.dumps(result))
    return 0


if __name__ == "__main__":
    sys.exit(main())
