"""Closed loop over real UDP on 127.0.0.1: the controller drives fri-sim through the FRI station.

Scenario 1 (diagrams/scenario1_multi_wall.yaml), shortened to its first 3 s
(the end effector rises into the activation zone of C2), runs twice (and a
third time at time scale 1, the last test: what must hold in real time):

- pure simulation (``robot: !Sim``), and
- ``robot: !Fri``: the same diagram with the FRI station, against ``fri-sim``
  in a child process (the same plant, torque mode, 1 ms send period).

The same claims must hold with the same verdicts, and the trajectories must
match.  Tolerance, and why:

- compared at the same controller time (the station's clock counts the
  robot's messages);
- joint positions within 3 mrad + s h max|v|, end-effector position within
  1 mm + s h max|v_E|, where s is the number of robot cycles the client did
  not use (lost or skipped: each one leaves the robot on the previous torque
  for one more step and sets the controller's clock one period h behind the
  robot's) and v, v_E the reference joint and end-effector speeds; s must stay
  below 10 % of the cycles;
- the rest of the difference is the FRI path's velocity estimate (finite
  difference, 40 Hz low-pass, ~4 ms lag, where the simulation uses the exact
  velocity).  Measured on the 2-core development machine: 1.5 mrad and
  0.3-0.5 mm with s < 10; up to 9 mrad with s ~ 20 under load.

fri-sim runs in lockstep (``--lockstep``: each robot tick lasts until the
client's reply has arrived, and at least 2 ms of wall time, the physics and
timestamps still 1 ms per tick), so that a loaded machine slows the run down
instead of losing cycles: the result does not depend on how busy the machine
is.  (The Python controller needs about 1.2-1.4 ms per cycle on this machine,
p99 ~3 ms when it is shared, more than a 1 kHz robot allows;
``scripts/bench_fri.py`` measures that.)  Its abort thresholds are relaxed for
the same reason; the fault tests check the strict behaviour.
"""

import dataclasses
import json

import numpy as np
import pytest

from pydrake.systems.analysis import Simulator

from drake_energy_ctrl.wiring.builder import build_diagram
from drake_energy_ctrl.wiring.logs import collect_log
from drake_energy_ctrl.analysis.metrics import evaluate_claims
from drake_energy_ctrl.config.robot import NoFriction
from drake_energy_ctrl.config import Fri, load_scenario

SCENARIO = "diagrams/scenario1_multi_wall.yaml"
DURATION = 3.0


def scenario_path():
    from pathlib import Path

    return Path(__file__).resolve().parents[1] / SCENARIO


def run(scenario):
    built = build_diagram(scenario)
    simulator = Simulator(built.diagram)
    return built, simulator


def reference_run():
    """The pure simulation on fri-sim's plant (the simulated station without joint friction): log, claims."""
    reference = load_scenario(scenario_path())
    reference.duration = DURATION
    reference.robot = dataclasses.replace(reference.robot, friction=NoFriction())
    built, simulator = run(reference)
    simulator.AdvanceTo(DURATION)
    ref = collect_log(built, simulator.get_context())
    return ref, evaluate_claims(ref, ref.model, reference.claims)


def test_scenario1_over_fri_matches_the_simulation(fri_sim, tmp_path):
    # Pure simulation, on fri-sim's plant: the simulated station without joint friction.
    ref, ref_claims = reference_run()

    # The same scenario with one line changed: robot: !Fri.
    scenario = load_scenario(scenario_path())
    scenario.duration = DURATION
    scenario.robot = Fri(
        port=0,                # a free port; fri-sim is told which
        startup_timeout=30.0,  # fri-sim imports Drake first
        late_factor=10.0,      # lockstep: the robot waits for the client, so messages come late
        receive_timeout=5.0,   # lockstep: a loaded machine delays a message, it never loses one
        await_command=10.0,     # lockstep: each reply carries the command computed from its message
    )
    built = build_diagram(scenario)
    station = built.station
    try:
        robot = fri_sim(
            station.local_port(), "--send-period", scenario.robot.send_period,
            "--q0", ",".join(map(str, scenario.q0)), "--active-duration", DURATION + 20.0,
            "--lockstep", "--time-scale", "2", "--command-timeout", "0.4", "--fair-miss-share", "0.8")
        simulator = Simulator(built.diagram)
        simulator.Initialize()
        simulator.AdvanceTo(DURATION)
        robot.terminate()
        assert robot.wait(timeout=20) == 0
        fri = collect_log(built, simulator.get_context())
        context = station.GetMyContextFromRoot(simulator.get_context())
        status = station.status(station.GetOutputPort("fri_status").Eval(context))
        states = station.received_log()["session_state"]
    finally:
        station.close()
    fri_claims = evaluate_claims(fri, fri.model, scenario.claims)

    # The robot stayed in COMMANDING_ACTIVE throughout the run.
    assert status["missed"] == 0 and status["malformed"] == 0, status
    n = len(ref["time"])
    assert len(fri["time"]) == n
    assert np.all(states[-n:] == 4)

    # Same claims, same verdicts.
    assert [c.name for c in fri_claims] == [c.name for c in ref_claims]
    for a, b in zip(ref_claims, fri_claims):
        assert a.passed == b.passed, (a.to_dict(), b.to_dict())
    by_name = {c.name: (a, c) for a, c in zip(ref_claims, fri_claims)}
    sim_min, fri_min = by_name["min_wall_distance"]
    assert fri_min.value == pytest.approx(sim_min.value, abs=1e-3)

    # Trajectories.
    h = scenario.robot.send_period
    shift = status["lost"] + status["skipped"]
    assert shift < 0.1 * DURATION / h, status
    joint_speed = np.abs(ref["v"]).max()
    ee_speed = (np.linalg.norm(np.diff(ref["ee_position"], axis=0), axis=1) / np.diff(ref["time"])).max()
    joint_error = np.abs(fri["q"] - ref["q"]).max()
    ee_error = np.linalg.norm(fri["ee_position"] - ref["ee_position"], axis=1).max()
    moved = np.linalg.norm(ref["ee_position"][-1] - ref["ee_position"][0])
    assert moved > 0.1  # the run did something
    assert joint_error < 3e-3 + shift * h * joint_speed, (joint_error, shift, status)
    assert ee_error < 1e-3 + shift * h * ee_speed, (ee_error, shift, status)


def test_scenario1_over_fri_in_real_time_keeps_its_claims(fri_sim, tmp_path):
    """The same 3 s at time scale 1: fri-sim keeps the robot's clock (no lockstep), the core answers
    every message at once and the diagram runs at its own pace on the robot's clock.

    What is asserted holds however busy the machine is: a loaded machine makes the diagram miss
    ticks (the core answers with the held command meanwhile, and fades a command older than
    max_command_age) and fri-sim's own ticks late, but the session must stay in COMMANDING_ACTIVE,
    every claim the pure simulation passes must pass, the diagram must reach the run's end on the
    robot's clock, and every message the core used must have been answered.  The figures (share
    within 1 ms, latencies, misses) are ``scripts/bench_fri.py``'s, not a test's.
    """
    ref, ref_claims = reference_run()

    scenario = load_scenario(scenario_path())
    scenario.duration = DURATION
    scenario.robot = Fri(port=0, startup_timeout=30.0, receive_timeout=0.5, late_factor=10.0)
    built = build_diagram(scenario)
    station = built.station
    stats = tmp_path / "stats.json"
    try:
        robot = fri_sim(
            station.local_port(), "--send-period", scenario.robot.send_period,
            "--q0", ",".join(map(str, scenario.q0)), "--active-duration", DURATION + 20.0,
            "--time-scale", "1", "--command-timeout", "0.5", "--fair-miss-share", "1.0", stats=stats)
        simulator = Simulator(built.diagram)
        simulator.Initialize()
        simulator.AdvanceTo(DURATION)
        context = station.GetMyContextFromRoot(simulator.get_context())
        problem = station.run_problem(simulator.get_context())
        fri = collect_log(built, simulator.get_context())
        status = station.status(station.GetOutputPort("fri_status").Eval(context))
        counters = station.client.core_counters()
    finally:
        station.close()
        robot.terminate()
        robot.wait(timeout=20)
    robot_stats = json.loads(stats.read_text())
    assert problem is None and robot_stats["aborts"] == 0, (problem, robot_stats["aborts"])
    assert len(fri["time"]) == len(ref["time"]) and fri["time"][-1] == pytest.approx(DURATION)
    assert np.all(fri["session_state"] == 4)
    fri_claims = {c.name: c for c in evaluate_claims(fri, fri.model, scenario.claims)}
    for claim in ref_claims:
        if claim.passed:
            assert fri_claims[claim.name].passed, fri_claims[claim.name].to_dict()
    # Every message the core used was answered (the reply-side counters add up).
    assert counters["sent"] + counters["send_errors"] == counters["used"] - counters["skipped"], counters
    assert status["malformed"] == 0 and counters["foreign"] == 0
