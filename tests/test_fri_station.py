"""FriStation over real UDP on 127.0.0.1.

Two kinds of robot peer:

- :class:`LockStepRobot`, a scripted robot in a thread that sends one
  hand-made monitoring message, waits for the reply, then sends the next: the
  replies can be checked field by field and timing plays no role;
- the real ``fri-sim`` (``python -m drake_energy_ctrl.fri_sim``) in a
  child process, for the handshake and the open-loop physics.
"""

import json
import math
import socket
import threading
import time

import numpy as np
import pytest

from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource

from drake_energy_ctrl.stations.fri.codec import (
    CommandMessage,
    ConnectionQuality,
    FriV1Codec,
    MonitoringMessage,
    SessionState,
)
from drake_energy_ctrl.stations.fri.config import FriConfig
from drake_energy_ctrl.stations.fri.station import (
    FRI_STATUS_FIELDS,
    LOG_SCALARS,
    FriStation,
    add_fri_station,
)
from drake_energy_ctrl.stations.interface import check_station_ports

# The robot peers here wait for each reply (lockstep): the core holds each COMMANDING_ACTIVE
# reply until the diagram's command for that message came, so the replies are deterministic.
LOCKSTEP = 10.0  # s; generous, so a loaded machine only slows a test down

CODEC = FriV1Codec()
Q0 = np.array([0.0, 0.5, 0.0, -1.0, 0.0, 1.0, 0.0])
IPO = Q0 + 0.01
CMD_POS = Q0 - 0.02
H = 0.001


def mon(seq, state, quality=ConnectionQuality.EXCELLENT, q=Q0, t=None, **kw):
    """A monitoring message as the robot sends it in ``state``."""
    commanding = state in (SessionState.COMMANDING_WAIT, SessionState.COMMANDING_ACTIVE)
    t = seq * H if t is None else t
    sec = 1_700_000_000 + int(t)
    fields = dict(
        sequence_counter=seq, reflected_sequence_counter=0, session_state=state, quality=quality,
        send_period_ms=1, measured_joint_position=np.asarray(q, float),
        measured_torque=np.arange(7.0), external_torque=-np.arange(7.0),
        commanded_joint_position=CMD_POS, commanded_torque=np.zeros(7),
        timestamp=(sec, int(round((t - int(t)) * 1e9))),
        ipo_joint_position=IPO if commanding else None)
    fields.update(kw)
    return MonitoringMessage(**fields)


class LockStepRobot:
    """A scripted robot: send a datagram, wait for the answer, send the next."""

    def __init__(self, station, script, reply_timeout=2.0, silence=0.03, host="127.0.0.1", codec=CODEC):
        # The station answers from Simulator.Initialize on (after the controller's first call):
        # the script starts once it does, so no scripted message falls before that.
        self.answering = lambda: station.answering
        client_port = station.local_port()
        self.codec = codec
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind((host, 0))
        self.client = ("127.0.0.1", client_port)
        # (item, expect_reply): item a MonitoringMessage, raw bytes, a list of
        # messages (a burst), a float (pause, s) or a callable (run it).
        self.script = script
        self.replies = []     # CommandMessage or None, one per script entry
        self.reply_timeout, self.silence = reply_timeout, silence
        self.thread = threading.Thread(target=self._run, daemon=True)

    def _run(self):
        deadline = time.monotonic() + 30.0
        while not self.answering() and time.monotonic() < deadline:
            time.sleep(0.001)
        for item, expect in self.script:
            if isinstance(item, float):  # a pause, s
                time.sleep(item)
                self.replies.append(None)
                continue
            if callable(item):  # e.g. a datagram from another socket
                item()
                self.replies.append(None)
                continue
            if isinstance(item, list):  # a burst, sent back to back
                for message in item:
                    self.sock.sendto(self.codec.encode_monitoring(message), self.client)
                item = None
            data = self.codec.encode_monitoring(item) if isinstance(item, MonitoringMessage) else item
            if data is not None:
                self.sock.sendto(data, self.client)
            self.sock.settimeout(self.reply_timeout if expect else self.silence)
            try:
                reply, _ = self.sock.recvfrom(2048)
                self.replies.append(self.codec.decode_command(reply))
            except socket.timeout:
                self.replies.append(None)

    def start(self):
        self.thread.start()
        return self

    def join(self):
        self.thread.join(timeout=10)
        self.sock.close()


def build(config=None, torque=None):
    config = config or FriConfig(port=0, await_command=LOCKSTEP, receive_timeout=0.5, startup_timeout=3.0)
    builder = DiagramBuilder()
    station = add_fri_station(builder, config)
    source = builder.AddSystem(ConstantVectorSource(np.zeros(7) if torque is None else np.asarray(torque)))
    builder.Connect(source.get_output_port(), station.GetInputPort("torque_commanded"))
    diagram = builder.Build()
    return diagram, station, source


def outputs(station, simulator):
    context = station.GetMyContextFromRoot(simulator.get_context())
    out = {name: station.GetOutputPort(name).Eval(context).copy()
           for name in ("position_measured", "velocity_estimated", "torque_measured", "torque_external",
                        "session_state", "connection_quality", "torque_scale", "torque_sent")}
    out["status"] = FriStation.status(station.GetOutputPort("fri_status").Eval(context))
    return out


@pytest.fixture
def closing():
    items = []
    yield items
    for item in items:
        item.close()


# --------------------------------------------------------------------------- structure


def test_ports_match_the_station_interface(closing):
    diagram, station, _ = build()
    closing.append(station)
    check_station_ports(station)
    assert station.compensates_gravity is True
    assert station.get_name() == "station"
    extra = {station.get_output_port(i).get_name() for i in range(station.num_output_ports())}
    assert {"session_state", "connection_quality", "torque_scale", "torque_sent", "fri_status"} <= extra
    assert station.GetOutputPort("session_state").size() == 1
    assert station.GetOutputPort("connection_quality").size() == 1
    assert station.GetOutputPort("fri_status").size() == len(FRI_STATUS_FIELDS)
    assert station.local_port() > 0
    # Outputs depend on the state only: no algebraic loop through the controller.
    assert not station.HasAnyDirectFeedthrough()


def test_config_validation():
    with pytest.raises(ValueError, match="send_period"):
        FriConfig(send_period=0.0005)
    with pytest.raises(ValueError, match="whole number of ms"):
        FriConfig(send_period=0.0015)
    with pytest.raises(ValueError, match="protocol"):
        FriConfig(protocol="fri3")
    with pytest.raises(ValueError, match="max_torque"):
        FriConfig(max_torque=[1.0])
    with pytest.raises(ValueError, match="host"):
        FriConfig(host="robot.local")
    assert FriConfig(host="192.170.10.2").resolved_bind_host() == "0.0.0.0"
    assert FriConfig().resolved_bind_host() == "127.0.0.1"


def test_config_loads_from_yaml():
    from pydrake.common.yaml import yaml_load_typed

    config = yaml_load_typed(schema=FriConfig, data="host: 192.170.10.2\nport: 30201\nsend_period: 0.005\n")
    assert (config.host, config.port, config.send_period) == ("192.170.10.2", 30201, 0.005)
    with pytest.raises(RuntimeError, match="unknown"):
        yaml_load_typed(schema=FriConfig, data="prot: 1\n")


# --------------------------------------------------------------------------- replies, field by field


def test_replies_follow_the_state_table(closing):
    tau = np.array([1.0, -2.0, 3.0, -4.0, 5.0, -6.0, 7.0])
    config = FriConfig(port=0, await_command=LOCKSTEP, receive_timeout=0.5, startup_timeout=3.0, torque_ramp_time=0.004)
    diagram, station, _ = build(config, torque=tau)
    closing.append(station)
    S = SessionState
    script = [
        (mon(0, S.MONITORING_WAIT, ConnectionQuality.FAIR), True),
        (mon(1, S.MONITORING_READY), True),
        (mon(2, S.COMMANDING_WAIT), True),
        (mon(3, S.COMMANDING_ACTIVE), True),  # answered by the first periodic update
        (mon(4, S.COMMANDING_ACTIVE), True),
        (mon(5, S.COMMANDING_ACTIVE), True),
        (mon(6, S.COMMANDING_ACTIVE), True),
        (mon(7, S.COMMANDING_ACTIVE), True),
        (mon(8, S.COMMANDING_ACTIVE), True),
        (mon(9, S.IDLE), False),
    ]
    robot = LockStepRobot(station, script).start()
    simulator = Simulator(diagram)
    simulator.Initialize()
    first = outputs(station, simulator)
    simulator.AdvanceTo(7 * H)  # periodic updates at 0, 1, ..., 7 ms
    robot.join()
    replies = robot.replies

    np.testing.assert_array_equal(first["position_measured"], Q0)
    assert first["session_state"][0] == S.COMMANDING_ACTIVE

    # Client counter from 0, +1 per command sent; reflected = the message answered.
    for k in range(9):
        assert replies[k] is not None, k
        assert replies[k].sequence_counter == k
        assert replies[k].reflected_sequence_counter == k
    assert replies[9] is None  # IDLE: nothing is sent
    # Monitoring: mirror commandedJointPosition, no torque.
    for k in (0, 1):
        np.testing.assert_array_equal(replies[k].joint_position, CMD_POS)
        assert replies[k].joint_torque is None
    # COMMANDING_WAIT: ipo position and zero torque (sent, as the SDK requires).
    np.testing.assert_array_equal(replies[2].joint_position, IPO)
    np.testing.assert_array_equal(replies[2].joint_torque, np.zeros(7))
    # COMMANDING_ACTIVE: ipo position and the torque faded in over 4 cycles.
    for k, gate in zip(range(3, 9), (0.25, 0.5, 0.75, 1.0, 1.0, 1.0)):
        np.testing.assert_array_equal(replies[k].joint_position, IPO)
        np.testing.assert_allclose(replies[k].joint_torque, gate * tau, rtol=1e-12)

    final = outputs(station, simulator)
    assert final["session_state"][0] == S.IDLE
    status = final["status"]
    assert status["sent"] == 9 and status["received"] == 10 and status["malformed"] == 0
    np.testing.assert_array_equal(final["torque_measured"], -np.arange(7.0))  # the iiwa's sign undone
    np.testing.assert_array_equal(final["torque_external"], -np.arange(7.0))

    log = station.received_log()
    assert log["sequence_counter"].tolist() == list(range(10))
    assert np.all(log["disposition"] == 0)
    assert log["reply_sequence_counter"][:9].tolist() == list(range(9))
    assert math.isnan(log["reply_sequence_counter"][9])
    np.testing.assert_allclose(log["torque_sent"][8], tau)
    np.testing.assert_array_equal(log["position_measured"][0], Q0)


@pytest.mark.parametrize("protocol", ["fri2.5", "fri2.7"])
def test_fri2_replies_header_only_while_monitoring(closing, protocol):
    from drake_energy_ctrl.stations.fri.codec import make_codec

    codec = make_codec(protocol)
    config = FriConfig(port=0, await_command=LOCKSTEP, receive_timeout=0.5, startup_timeout=3.0, torque_ramp_time=0.0,
                       protocol=protocol)
    tau = np.full(7, 0.5)
    diagram, station, _ = build(config, torque=tau)
    closing.append(station)
    S = SessionState
    script = [(mon(0, S.MONITORING_READY, commanded_joint_position=None), True),
              (mon(1, S.COMMANDING_WAIT, commanded_joint_position=None), True),
              (mon(2, S.COMMANDING_ACTIVE, commanded_joint_position=None), True),
              (mon(3, S.COMMANDING_ACTIVE, commanded_joint_position=None), False)]
    robot = LockStepRobot(station, script, codec=codec).start()
    simulator = Simulator(diagram)
    simulator.Initialize()
    simulator.AdvanceTo(1 * H)
    robot.join()
    r = robot.replies
    assert not r[0].has_command_data  # SDK 2.x: header only while monitoring
    np.testing.assert_array_equal(r[1].joint_position, IPO)
    np.testing.assert_array_equal(r[1].joint_torque, np.zeros(7))
    np.testing.assert_allclose(r[2].joint_torque, tau)
    assert [x.sequence_counter for x in r[:3]] == [0, 1, 2]


def test_receive_multiplier_and_measured_position_option(closing):
    config = FriConfig(port=0, await_command=LOCKSTEP, receive_timeout=0.5, startup_timeout=3.0,
                       joint_position_command="measured", position_filter_cutoff=1e6)
    diagram, station, _ = build(config)
    closing.append(station)
    S = SessionState
    q1 = Q0 + 0.001  # 1 rad/s: within every joint's speed limit
    script = [(mon(0, S.COMMANDING_WAIT, receive_multiplier=2), False),  # counter 1 < 2: silent
              (mon(1, S.COMMANDING_WAIT, receive_multiplier=2, q=q1), True),
              (mon(2, S.COMMANDING_ACTIVE, receive_multiplier=2, q=q1), False),
              (mon(3, S.COMMANDING_ACTIVE, receive_multiplier=2, q=q1), True)]
    robot = LockStepRobot(station, script).start()
    simulator = Simulator(diagram)
    simulator.Initialize()
    simulator.AdvanceTo(2 * H)
    robot.join()
    r = robot.replies
    assert r[0] is None and r[2] is None
    assert (r[1].sequence_counter, r[1].reflected_sequence_counter) == (0, 1)
    assert (r[3].sequence_counter, r[3].reflected_sequence_counter) == (1, 3)
    # "measured": the low-passed measured position (cutoff huge: the measurement itself).
    np.testing.assert_allclose(r[1].joint_position, q1, atol=1e-12)
    np.testing.assert_allclose(r[3].joint_position, q1, atol=1e-12)


def test_velocity_filter_matches_its_formula(closing):
    fc = 40.0
    config = FriConfig(port=0, await_command=LOCKSTEP, receive_timeout=0.5, startup_timeout=3.0, velocity_filter_cutoff=fc)
    diagram, station, _ = build(config)
    closing.append(station)
    rate = np.array([0.1, -0.2, 0.3, 0.0, 0.5, 1.0, -1.0])  # rad/s
    n = 40
    S = SessionState
    script = [(mon(k, S.COMMANDING_ACTIVE, q=Q0 + rate * k * H), True) for k in range(n)]
    # One lost message (seq n: never sent), then the next: dt = 2 ms from the timestamps.
    script.append((mon(n + 1, S.COMMANDING_ACTIVE, q=Q0 + rate * (n + 1) * H), False))
    robot = LockStepRobot(station, script).start()
    simulator = Simulator(diagram)
    simulator.Initialize()
    v_init = outputs(station, simulator)["velocity_estimated"]
    velocities = {}
    for k in range(1, n + 1):
        simulator.AdvanceTo(k * H)  # k periodic updates: k differences taken
        velocities[k] = outputs(station, simulator)["velocity_estimated"]
    robot.join()
    np.testing.assert_array_equal(v_init, np.zeros(7))  # first sample: v = 0
    a = 1.0 - math.exp(-2 * math.pi * fc * H)
    for k in range(1, n):
        np.testing.assert_allclose(velocities[k], rate * (1.0 - (1.0 - a) ** k), rtol=1e-6, atol=1e-9)
    # Across the gap the raw difference is still the true rate (dt = 2 ms).
    a2 = 1.0 - math.exp(-2 * math.pi * fc * 2 * H)
    before = velocities[n - 1]
    np.testing.assert_allclose(velocities[n], before + a2 * (rate - before), rtol=1e-6, atol=1e-9)
    status = outputs(station, simulator)["status"]
    assert status["lost"] == 1


def test_startup_timeout_without_robot_does_not_raise(closing, caplog):
    config = FriConfig(port=0, await_command=LOCKSTEP, receive_timeout=0.02, startup_timeout=0.1)
    diagram, station, _ = build(config)
    closing.append(station)
    simulator = Simulator(diagram)
    t0 = time.perf_counter()
    simulator.Initialize()
    simulator.AdvanceTo(2 * H)
    assert time.perf_counter() - t0 < 2.0
    out = outputs(station, simulator)
    assert out["status"]["missed"] == 2 and out["status"]["sent"] == 0  # updates at 0 and 1 ms
    assert out["torque_scale"][0] == 0.0
    assert "did not reach COMMANDING_ACTIVE" in caplog.text


# --------------------------------------------------------------------------- against fri-sim


def test_open_loop_torque_matches_the_simulated_station(closing, fri_sim, tmp_path):
    """A constant torque through fri-sim moves the arm as the simulated station does."""
    from drake_energy_ctrl.stations.sim_station import add_simulated_iiwa_station

    tau = np.array([0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.5])
    duration = 0.5
    # 5 ms (KUKA's torque example app), fri-sim in lockstep: each tick waits
    # for the reply, so a loaded machine slows the run down instead of losing
    # cycles (long receive timeout for the same reason).
    h = 0.005
    config = FriConfig(port=0, await_command=LOCKSTEP, startup_timeout=20.0, torque_ramp_time=0.0, send_period=h,
                       receive_timeout=5.0, late_factor=10.0)
    diagram, station, _ = build(config, torque=tau)
    closing.append(station)
    stats = tmp_path / "stats.json"
    fri_sim(
        station.local_port(), "--q0", ",".join(map(str, Q0)), "--active-duration", str(duration + 5.0),
        "--send-period", str(h), "--lockstep", "--command-timeout", "0.4", stats=stats)
    simulator = Simulator(diagram)
    simulator.Initialize()
    assert outputs(station, simulator)["session_state"][0] == SessionState.COMMANDING_ACTIVE
    simulator.AdvanceTo(duration)
    fri_sim.processes[0].terminate()  # ends the session at once (IDLE), before it sees missing replies
    fri = outputs(station, simulator)
    assert fri_sim.processes[0].wait(timeout=20) == 0
    robot_stats = json.loads(stats.read_text())

    # The robot's clock: its plant advanced one step per tick since the first
    # COMMANDING_ACTIVE message, and the timestamps count those ticks.
    log = station.received_log()
    assert len(log["sequence_counter"]) == fri["status"]["received"]
    used = log["disposition"] == 0
    active = used & (log["session_state"] == SessionState.COMMANDING_ACTIVE)
    t_robot = log["robot_time"][active]
    plant_time = round((t_robot[-1] - t_robot[0]) / h) * h

    builder = DiagramBuilder()
    sim_station = add_simulated_iiwa_station(builder, q0=Q0, time_step=h)
    source = builder.AddSystem(ConstantVectorSource(tau))
    builder.Connect(source.get_output_port(), sim_station.GetInputPort("torque_commanded"))
    reference = Simulator(builder.Build())
    reference.AdvanceTo(plant_time)
    ref_context = sim_station.GetMyContextFromRoot(reference.get_context())
    q_ref = sim_station.GetOutputPort("position_measured").Eval(ref_context)

    assert robot_stats["aborts"] == 0, (robot_stats["transitions"], robot_stats)
    status = fri["status"]
    assert status["malformed"] == 0 and status["stale"] == 0 and status["missed"] == 0
    assert abs(q_ref[6] - Q0[6]) > 0.005  # it moved
    # Same physics, same zero-order hold; only a reply that missed its tick
    # (the robot then holds the previous torque) makes a difference.
    np.testing.assert_allclose(log["position_measured"][active][-1], q_ref, atol=1e-3)
    np.testing.assert_allclose(fri["position_measured"], q_ref, atol=1e-3)
    # Measured torque: negated on the wire like a real iiwa, back in Drake's sign here.
    tau_ref = sim_station.GetOutputPort("torque_measured").Eval(ref_context)
    np.testing.assert_allclose(fri["torque_measured"], tau_ref, atol=0.02 * np.linalg.norm(tau_ref))
    np.testing.assert_allclose(log["torque_measured"][active][-1], -fri["torque_measured"])


def test_fri27_session_against_fri_sim(closing, fri_sim, tmp_path):
    """The framed 2.7 generation end to end: handshake, commanding, no rejects."""
    h = 0.005
    config = FriConfig(port=0, startup_timeout=20.0, send_period=h, protocol="fri2.7")  # real time
    diagram, station, _ = build(config, torque=np.zeros(7))
    closing.append(station)
    stats = tmp_path / "stats.json"
    fri_sim(station.local_port(), "--protocol", "fri2.7", "--send-period", str(h),
                                   "--quality-window", "40", "--active-duration", "10", stats=stats)
    simulator = Simulator(diagram)
    simulator.Initialize()
    simulator.AdvanceTo(0.2)
    fri_sim.processes[0].terminate()
    assert fri_sim.processes[0].wait(timeout=20) == 0
    out = outputs(station, simulator)
    robot = json.loads(stats.read_text())
    assert out["session_state"][0] == SessionState.COMMANDING_ACTIVE
    assert out["status"]["malformed"] == 0 and out["status"]["sent"] > 40
    assert robot["invalid_replies"] == 0 and robot["aborts"] == 0
