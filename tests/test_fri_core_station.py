"""The FRI station on the compiled core: what only the core client does (refusals, its counters)."""

import numpy as np

from pydrake.systems.analysis import Simulator

from drake_energy_ctrl.stations.fri.codec import SessionState
from drake_energy_ctrl.stations.fri.config import FriConfig
from test_fri_station import LockStepRobot, build, mon, outputs  # noqa: E402  (tests/ is on sys.path)

S = SessionState
TAU = np.full(7, 1.0)


def test_send_period_mismatch_refuses_to_command():
    """A robot at 2 ms against a 1 ms scenario: no torque ever, and the run stops with one line."""
    config = FriConfig(port=0, receive_timeout=0.5, startup_timeout=3.0, torque_ramp_time=0.0)
    diagram, station, _ = build(config, torque=TAU)
    script = [(mon(0, S.MONITORING_READY, send_period_ms=2, t=0.0), True)]
    script += [(mon(k, S.COMMANDING_ACTIVE, send_period_ms=2, t=0.002 * k), True) for k in range(1, 8)]
    robot = LockStepRobot(station.local_port(), script).start()
    simulator = Simulator(diagram)
    try:
        simulator.Initialize()
        simulator.AdvanceTo(0.003)
        robot.join()
        problem = station.run_problem(simulator.get_context())
    finally:
        station.close()
    assert problem is not None and "send period is 2 ms" in problem and "\n" not in problem
    torques = [r.joint_torque for r in robot.replies if r is not None and r.joint_torque is not None]
    assert torques and all(np.all(t == 0.0) for t in torques)


def test_core_counters_and_received_log_agree():
    config = FriConfig(port=0, await_command=10.0, receive_timeout=0.5, startup_timeout=3.0,
                       torque_ramp_time=0.0)
    diagram, station, _ = build(config, torque=TAU)
    script = [(mon(k, S.COMMANDING_ACTIVE), True) for k in range(6)]
    robot = LockStepRobot(station.local_port(), script).start()
    simulator = Simulator(diagram)
    try:
        simulator.Initialize()
        simulator.AdvanceTo(0.005)
        robot.join()
        final = outputs(station, simulator)
        log = station.received_log()
        counters = station.client.core_counters()
    finally:
        station.close()
    assert [r.reflected_sequence_counter for r in robot.replies] == list(range(6))
    np.testing.assert_allclose(robot.replies[-1].joint_torque, TAU)
    assert counters["sent"] == 6 and counters["stale_events"] == 0 and counters["foreign"] == 0
    assert final["status"]["used"] == len(log["sequence_counter"]) == 6
    assert np.all(log["reply_wall_time"] >= log["wall_time"])
