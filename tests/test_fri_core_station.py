"""The FRI station on the compiled core: what only the core client does (refusals, its counters)."""

import socket
import threading
import time

import numpy as np

from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder, LeafSystem

from drake_energy_ctrl.stations.fri.codec import SessionState
from drake_energy_ctrl.stations.fri.config import FriConfig
from drake_energy_ctrl.stations.fri.station import add_fri_station
from test_fri_station import CODEC, LockStepRobot, build, mon, outputs  # noqa: E402  (tests/ is on sys.path)

S = SessionState
TAU = np.full(7, 1.0)


def test_send_period_mismatch_refuses_to_command():
    """A robot at 2 ms against a 1 ms scenario: no torque ever, and the run stops with one line."""
    config = FriConfig(port=0, receive_timeout=0.5, startup_timeout=3.0, torque_ramp_time=0.0)
    diagram, station, _ = build(config, torque=TAU)
    script = [(mon(0, S.MONITORING_READY, send_period_ms=2, t=0.0), True)]
    script += [(mon(k, S.COMMANDING_ACTIVE, send_period_ms=2, t=0.002 * k), True) for k in range(1, 8)]
    robot = LockStepRobot(station, script).start()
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
    robot = LockStepRobot(station, script).start()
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


class _SlowFirstCall(LeafSystem):
    """A torque source whose first evaluation lasts until the robot has sent ``hold`` messages (a cold compile)."""

    def __init__(self, robot_sent, hold):
        super().__init__()
        self._robot_sent, self._hold = robot_sent, hold
        self.sent_before_done = None  # messages the robot had sent when the first call returned
        self.DeclareVectorOutputPort("torque", 7, self._calc)

    def _calc(self, context, output):
        if self.sent_before_done is None:
            deadline = time.monotonic() + 20.0
            while self._robot_sent() < self._hold and time.monotonic() < deadline:
                time.sleep(0.001)
            self.sent_before_done = self._robot_sent()
        output.SetFromVector(np.zeros(7))


def test_the_robot_hears_no_client_until_the_controllers_first_call_is_done():
    """Issue: no start-of-commanding stall. The core answers nothing before Simulator.Initialize
    has evaluated the controller once; what the robot sent meanwhile is counted before_start, not lost."""
    config = FriConfig(port=0, receive_timeout=0.5, startup_timeout=0.3)
    builder = DiagramBuilder()
    station = add_fri_station(builder, config)
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind(("127.0.0.1", 0))
    sock.setblocking(False)
    sent, answered, stop = [0], [], threading.Event()

    def robot():  # MONITORING_READY every ms, from before the controller's first call on
        k = 0
        while not stop.is_set():
            sock.sendto(CODEC.encode_monitoring(mon(k, S.MONITORING_READY)), ("127.0.0.1", station.local_port()))
            sent[0] = k = k + 1
            try:
                while True:
                    answered.append(CODEC.decode_command(sock.recv(2048)).reflected_sequence_counter)
            except BlockingIOError:
                pass
            time.sleep(0.001)

    source = builder.AddSystem(_SlowFirstCall(lambda: sent[0], hold=30))
    builder.Connect(source.get_output_port(), station.GetInputPort("torque_commanded"))
    simulator = Simulator(builder.Build())
    thread = threading.Thread(target=robot, daemon=True)
    thread.start()
    try:
        simulator.Initialize()  # the first call, then no COMMANDING_ACTIVE within startup_timeout
        deadline = time.monotonic() + 10.0
        while len(answered) < 5 and time.monotonic() < deadline:
            time.sleep(0.01)
        counters = station.client.core_counters()
    finally:
        stop.set()
        thread.join(timeout=5)
        station.close(fade_out=False)
        sock.close()
    before = source.sent_before_done
    assert before >= 30 and answered, (before, answered)
    # Not one message the robot sent before the first call returned was answered ...
    assert min(answered) >= before, (min(answered), before)
    # ... they were read off unanswered (before_start), not handled as this session's: the session
    # begins with the first message after the start, so none of them is a cycle, lost or skipped.
    assert counters["before_start"] >= before and counters["lost"] == 0, counters
    assert counters["received"] == counters["used"], counters
