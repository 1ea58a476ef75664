"""The compiled core's thread on real UDP sockets (127.0.0.1, free ports).

The test plays the robot with the Python codec: it sends each monitoring
message and blocks for the reply (generous time-outs, so a loaded machine
only makes the test slower, never wrong).
"""

import socket
import threading
import time

import numpy as np
import pytest

from drake_energy_ctrl.stations.fri import _core
from drake_energy_ctrl.stations.fri.codec import MonitoringMessage, make_codec
from drake_energy_ctrl.stations.fri.config import FriConfig
from drake_energy_ctrl.stations.fri.core import FOREIGN, USED, FriCore, session_kwargs

Q0 = np.array([0.0, 0.5, 0.0, -1.0, 0.0, 1.0, 0.0])
TIMEOUT = 10.0


class Robot:
    def __init__(self, port, protocol="fri1", host="127.0.0.1"):
        self.codec = make_codec(protocol)
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind((host, 0))
        self.sock.settimeout(TIMEOUT)
        self.target = ("127.0.0.1", port)
        self.seq = 0

    def send(self, state=4):
        m = MonitoringMessage(sequence_counter=self.seq, session_state=state, quality=3, send_period_ms=1,
                              measured_joint_position=Q0, ipo_joint_position=Q0,
                              timestamp=(1000 + self.seq // 1000, (self.seq % 1000) * 1_000_000))
        self.seq += 1
        self.sock.sendto(self.codec.encode_monitoring(m), self.target)

    def exchange(self, state=4):
        self.send(state)
        data, _ = self.sock.recvfrom(2048)
        return self.codec.decode_command(data)

    def close(self):
        self.sock.close()


@pytest.fixture
def core():
    c = FriCore(FriConfig(port=0, torque_ramp_time=0.0, fade_out_cycles=5))
    c.start()
    yield c
    c.stop(0.0)
    c.close()


@pytest.mark.parametrize("protocol", ["fri1", "fri2.7"])
def test_answers_each_message_with_the_published_command(protocol):
    core = FriCore(FriConfig(port=0, protocol=protocol, torque_ramp_time=0.0))
    core.start()
    robot = Robot(core.local_port, protocol)
    try:
        for k in range(30):
            count, snap = core.snapshot()
            if snap is not None:
                core.publish([1.0] * 7, snap["robot_time"])
            reply = robot.exchange()
            assert reply.reflected_sequence_counter == k
            assert reply.sequence_counter == k          # the client's own counter, from 0
        np.testing.assert_allclose(reply.joint_torque, 1.0)
        np.testing.assert_array_equal(reply.joint_position, Q0)
        log = core.drain()
        for _ in range(1000):  # the last record lands just after its reply left
            if len(log["disposition"]) >= 30:
                break
            time.sleep(0.01)
            more = core.drain()
            log = {k: np.concatenate([log[k], more[k]]) for k in log}
        assert len(log["disposition"]) == 30 and np.all(log["disposition"] == USED)
        assert np.all(log["reply_time"] >= log["arrival_time"])
        np.testing.assert_array_equal(log["sequence_counter"], np.arange(30))
        assert core.counters()["sent"] == 30
    finally:
        robot.close()
        core.stop(0.0)
        core.close()


def test_foreign_datagrams_dropped_and_counted(core):
    stranger = Robot(core.local_port, host="127.0.0.2")
    robot = Robot(core.local_port)
    try:
        stranger.send()
        robot.exchange()  # the robot's own message is answered; by then the stranger's was handled
        with pytest.raises(socket.timeout):
            stranger.sock.settimeout(0.2)
            stranger.sock.recvfrom(2048)
        assert core.counters()["foreign"] == 1
        log = core.drain()
        assert list(log["disposition"]) == [FOREIGN, USED]
    finally:
        stranger.close()
        robot.close()


def test_wait_snapshot_wakes_on_a_new_message(core):
    robot = Robot(core.local_port)
    try:
        seen, _ = core.snapshot()
        assert core.wait(seen, 0.01) == seen        # nothing came: times out with the same count
        robot.send()
        assert core.wait(seen, TIMEOUT) != seen
        count, snap = core.snapshot()
        np.testing.assert_array_equal(snap["q"], Q0)
        assert snap["session_state"] == 4
    finally:
        robot.close()


def test_stop_fades_the_torque_out():
    core = FriCore(FriConfig(port=0, torque_ramp_time=0.0, fade_out_cycles=5))
    core.start()
    robot = Robot(core.local_port)
    torques = []
    try:
        for _ in range(5):
            _, snap = core.snapshot()
            if snap is not None:
                core.publish([2.0] * 7, snap["robot_time"])
            robot.exchange()
        done = []
        stopper = threading.Thread(target=lambda: done.append(core.stop(TIMEOUT)))
        stopper.start()
        robot.sock.settimeout(1.0)  # once the thread has stopped, nobody answers
        while stopper.is_alive():
            try:
                torques.append(robot.exchange().joint_torque[0])
            except socket.timeout:
                break
        stopper.join()
        assert done == [True]
        # replies before the thread saw the stop request still carry the full 2 N m
        fade = [t for t in torques if t < 2.0]
        assert torques[:len(torques) - len(fade)] == [2.0] * (len(torques) - len(fade))
        assert fade[:5] == pytest.approx([1.6, 1.2, 0.8, 0.4, 0.0]) and fade[-1] == 0.0
    finally:
        robot.close()
        core.close()


def test_realtime_refused_is_one_line():
    kwargs = session_kwargs(FriConfig(port=0))
    core = _core.Core(**kwargs, host="127.0.0.1", bind_host="127.0.0.1", port=0, realtime_priority=100)
    with pytest.raises(RuntimeError) as error:
        core.start()
    assert "SCHED_FIFO priority 100 refused" in str(error.value) and "\n" not in str(error.value)
    core.close()


def test_port_in_use_is_one_line(core):
    with pytest.raises(OSError, match="cannot listen on 127.0.0.1:"):
        FriCore(FriConfig(port=core.local_port))
