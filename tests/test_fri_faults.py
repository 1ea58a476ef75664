"""Faults: the injector itself, and each fault's documented reaction of the FRI station.

The station's reactions are checked two ways: with the scripted lock-step
robot of test_fri_station (exact, timing-free), and with the real fri-sim
child process injecting faults on the wire, in lockstep: each robot tick
waits for the reply to what the client was sent, and the injected latencies
are robot time, so what the client sees depends on the seed and the ticks,
not on how busy the machine is.  The runs last a number of client ticks, not
of seconds; where a wall-clock bound remains it is a lower bound that a slow
machine only makes larger.  In every case no exception escapes, and the
station's record keeps every received message.
"""

import json
import math
import socket
import time

import numpy as np
import pytest

from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder, LeafSystem

from drake_energy_ctrl.stations.fri.codec import (
    CommandMessage,
    ConnectionQuality,
    FriDecodeError,
    FriV1Codec,
    MonitoringMessage,
    SessionState,
)
from drake_energy_ctrl.stations.fri.config import FriConfig
from drake_energy_ctrl.fri_sim.faults import MALFORMED_KINDS, FaultConfig, FaultInjector
from drake_energy_ctrl.stations.fri.station import add_fri_station
from test_fri_station import (  # noqa: E402  (tests/ is on sys.path under pytest)

    CODEC,
    H,
    Q0,
    LockStepRobot,
    build,
    mon,
    outputs,
)

# The robot peers here wait for each reply (lockstep): the core holds each COMMANDING_ACTIVE
# reply until the diagram's command for that message came, so the replies are deterministic.
LOCKSTEP = 10.0  # s; generous, so a loaded machine only slows a test down

S = SessionState
TAU = np.array([2.0, -2.0, 1.0, -1.0, 0.5, -0.5, 0.2])


# --------------------------------------------------------------------------- the injector


def run_injector(config, n=2000, period=0.001):
    injector = FaultInjector(config)
    out = []
    for k in range(n):
        now = k * period
        injector.send(b"m%d" % k, now, now, tag=k)
        out.extend(injector.pop_sends(now + 0.5 * period))
    out.extend(injector.pop_sends(1e9))
    return injector, out


def test_injector_is_deterministic_and_loses_at_its_rate():
    config = FaultConfig(seed=7, loss_rate=0.1)
    a, out_a = run_injector(config)
    b, out_b = run_injector(FaultConfig(seed=7, loss_rate=0.1))
    assert [tag for _, _, tag in out_a] == [tag for _, _, tag in out_b]
    # 2000 trials at 10 %: 200 +- 4.5 sigma.
    assert abs(a.counts.lost - 200) < 60 and len(out_a) == 2000 - a.counts.lost
    c, out_c = run_injector(FaultConfig(seed=8, loss_rate=0.1))
    assert [tag for _, _, tag in out_c] != [tag for _, _, tag in out_a]
    _, clean = run_injector(FaultConfig())
    assert [tag for _, _, tag in clean] == list(range(2000))
    assert not FaultConfig().any and config.any


def test_duplicates_reorders_delays_and_disconnect():
    inj, out = run_injector(FaultConfig(seed=1, duplicate_rate=0.2), n=200)
    tags = [tag for _, _, tag in out]
    assert len(tags) == 200 + inj.counts.duplicated and inj.counts.duplicated > 10
    assert sorted(set(tags)) == list(range(200))

    inj, out = run_injector(FaultConfig(seed=2, reorder_rate=0.2), n=200)
    tags = [tag for _, _, tag in out]
    assert sorted(tags) == list(range(200)) and inj.counts.reordered > 10
    swaps = [i for i in range(199) if tags[i] > tags[i + 1]]
    assert len(swaps) == inj.counts.reordered
    assert all(tags[i] == tags[i + 1] + 1 for i in swaps)  # swapped with the next one only

    injector = FaultInjector(FaultConfig(delay=0.002, jitter=0.001, reply_delay=0.003))
    injector.send(b"x", 1.0, 0.0, tag=1)
    assert injector.pop_sends(1.0019) == []
    (due, data, tag), = injector.pop_sends(1.0031)
    assert 1.002 <= due <= 1.003 and (data, tag) == (b"x", 1)
    injector.receive(b"r", 2.0, 0.0, tag="r")
    assert injector.next_due() == pytest.approx(2.003)
    assert injector.pop_receives(2.0029) == [] and injector.pop_receives(2.0030)[0][1] == b"r"

    injector = FaultInjector(FaultConfig(disconnect_at=1.0, reconnect_at=2.0))
    assert [injector.disconnected(t) for t in (0.5, 1.0, 1.5, 2.0)] == [False, True, True, False]
    injector.send(b"x", 0.0, 1.5)
    injector.receive(b"r", 0.0, 1.5)
    assert injector.pop_sends(10) == [] and injector.pop_receives(10) == []
    assert injector.counts.disconnected == 2
    forever = FaultInjector(FaultConfig(disconnect_at=1.0))
    assert forever.disconnected(1e6)


def test_malformed_kinds_are_rejected_by_the_codec():
    good = CODEC.encode_monitoring(mon(5, S.COMMANDING_ACTIVE))
    for kind in MALFORMED_KINDS:
        injector = FaultInjector(FaultConfig(seed=3, malformed_rate=1.0, malformed_kinds=[kind]))
        for k in range(50):
            injector.send(good, 0.0, 0.0, wrong_id=lambda: CODEC.encode_monitoring(
                MonitoringMessage(message_identifier=0x34001)), tag=k)
        datagrams = [d for _, d, _ in injector.pop_sends(1.0)]
        assert len(datagrams) == 50 and injector.counts.malformed == 50
        rejected = 0
        for data in datagrams:
            assert data != good
            try:
                CODEC.decode_monitoring(data)
            except FriDecodeError:
                rejected += 1
        if kind in ("random", "wrong_id"):
            assert rejected == 50, kind
        elif kind == "truncate":  # a cut at a field boundary is a shorter valid message
            assert rejected >= 40, kind
        else:  # a flipped bit inside a double can still parse: counted, never raised
            assert rejected >= 10, kind


def test_fault_config_validation():
    with pytest.raises(ValueError, match="probability"):
        FaultConfig(loss_rate=1.5).validate()
    with pytest.raises(ValueError, match=">= 0 s"):
        FaultConfig(jitter=-1.0).validate()
    with pytest.raises(ValueError, match="malformed_kinds"):
        FaultConfig(malformed_kinds=["garbage"]).validate()


# --------------------------------------------------------------------------- station, lock-step


def run_lockstep(script, config=None, torque=TAU, wall_limit=60.0):
    """Run the station against a scripted robot until the script is done.

    The client waits up to 0.5 s for each message: the robot sends the next
    one as soon as it has the reply, so only a stall that long could make a
    cycle "missed" that the script did not mean to miss.
    """
    config = config or FriConfig(port=0, await_command=LOCKSTEP, receive_timeout=0.5, startup_timeout=3.0,
                                 torque_ramp_time=0.004)
    diagram, station, source = build(config, torque=torque)
    robot = LockStepRobot(station, script).start()
    simulator = Simulator(diagram)
    trace = []
    try:
        simulator.Initialize()
        t0 = time.perf_counter()
        k = 0
        while robot.thread.is_alive() and time.perf_counter() - t0 < wall_limit:
            k += 1
            simulator.AdvanceTo(k * H)
            trace.append(outputs(station, simulator))
        # The reply to the last message left in the publish event that ended
        # the last step; its bookkeeping (gate, sent torque, counters) reaches
        # the Context with the next update, which then waits in vain.
        simulator.AdvanceTo((k + 1) * H)
        trace.append(outputs(station, simulator))
        robot.join()
        final = outputs(station, simulator)
        log = station.received_log()
    finally:
        station.close()
    return robot.replies, trace, final, log, station


def assert_no_torque_jump(replies, ramp_step, scale=TAU):
    """Consecutive sent torques differ by at most one gate step (or drop to none)."""
    torques = [r.joint_torque for r in replies if r is not None and r.joint_torque is not None]
    for a, b in zip(torques, torques[1:]):
        assert np.all(np.abs(b - a) <= ramp_step * np.abs(scale) + 1e-12), (a, b)


def test_malformed_datagrams_are_counted_and_skipped():
    # The Python client's one-exchange-per-tick semantics (queue drained per update, outage
    # fade); the core's versions of these faults are in test_fri_core_session.py.
    bad = [
        CODEC.encode_monitoring(mon(3, S.COMMANDING_ACTIVE))[:-7],                 # truncated
        bytes(range(7, 90)),                                                       # random bytes
        CODEC.encode_monitoring(mon(3, S.COMMANDING_ACTIVE, message_identifier=0x34001)),  # wrong id
        CODEC.encode_monitoring(mon(3, S.COMMANDING_ACTIVE, session_state=None, quality=None)),
        CODEC.encode_monitoring(mon(3, S.COMMANDING_ACTIVE, measured_joint_position=None)),
        b"",
        b"\x0a" * 1600,                                                            # oversize
    ]
    script = [(mon(0, S.COMMANDING_ACTIVE), True), (mon(1, S.COMMANDING_ACTIVE), True)]
    script += [(data, False) for data in bad]
    script += [(mon(2, S.COMMANDING_ACTIVE), True), (mon(3, S.COMMANDING_ACTIVE), True)]
    replies, trace, final, log, station = run_lockstep(script, config=FriConfig(port=0, engine="python", receive_timeout=0.5, startup_timeout=3.0,
                                                                   torque_ramp_time=0.004))
    assert final["status"]["malformed"] == len(bad)
    assert all(r is None for r in replies[2:2 + len(bad)])  # never answered
    assert [r.reflected_sequence_counter for r in replies if r is not None] == [0, 1, 2, 3]
    assert final["session_state"][0] == S.COMMANDING_ACTIVE
    assert final["status"]["received"] == 4 and len(log["sequence_counter"]) == 4
    reasons = [reason for _, _, reason in station.malformed_samples()]
    assert len(reasons) == len(bad)
    assert any("identifier" in r for r in reasons) and any("connectionInfo" in r for r in reasons)
    assert any("measuredJointPosition" in r for r in reasons) and any("exceeds" in r for r in reasons)


def test_missing_messages_hold_the_measurement_and_fade_the_torque():
    # The Python client's one-exchange-per-tick semantics (queue drained per update, outage
    # fade); the core's versions of these faults are in test_fri_core_session.py.
    q_moved = np.full(7, 0.001)  # 1 rad/s: within every joint's speed limit
    script = [(mon(k, S.COMMANDING_ACTIVE, q=q_moved * k), True) for k in range(8)]
    # Silence: 1 s of wall time without a message, at most 10 updates of
    # 100 ms (fewer only if the machine stalls the client for long).
    script += [(1.0, False)]
    script += [(mon(k, S.COMMANDING_ACTIVE, q=q_moved * k), True) for k in range(8, 16)]
    config = FriConfig(port=0, engine="python", await_command=LOCKSTEP, receive_timeout=0.1, startup_timeout=3.0, torque_ramp_time=0.004)
    replies, trace, final, log, station = run_lockstep(script, config=config)
    missed = [i for i, out in enumerate(trace) if i > 0 and
              out["status"]["missed"] > trace[i - 1]["status"]["missed"]]
    assert len(missed) >= 3
    first = missed[0]
    held = trace[first]
    np.testing.assert_array_equal(held["position_measured"], trace[first - 1]["position_measured"])
    np.testing.assert_array_equal(held["velocity_estimated"], trace[first - 1]["velocity_estimated"])
    assert held["status"]["fault"] == 1.0
    gates = [out["torque_scale"][0] for out in trace]
    # Nothing is sent while messages are missing, so the gate is held ...
    assert all(gates[i] == gates[first - 1] for i in missed)
    # ... then, once they are back, faded out to 0 and in again, one step per reply.
    after = [r.joint_torque for r in replies[9:] if r is not None]
    np.testing.assert_allclose([t[0] / TAU[0] for t in after],
                               [0.75, 0.5, 0.25, 0.0, 0.25, 0.5, 0.75, 1.0], atol=1e-12)
    # The update that received the last message had no fault; the ones after it wait in vain.
    last_received = next(out for out in trace if out["status"]["used"] == trace[-1]["status"]["used"])
    assert gates[-1] == 1.0 and last_received["status"]["fault"] == 0.0
    assert final["status"]["lost"] == 0 and final["status"]["malformed"] == 0
    assert_no_torque_jump(replies, 0.25)
    # After the gap the velocity is the mean over it (dt from the timestamps), no spike.
    assert np.all(np.abs(final["velocity_estimated"]) <= 0.001 / H * 1.001)


def test_leaving_commanding_active_fades_torque_and_reentry_ramps_up():
    script = [(mon(k, S.COMMANDING_ACTIVE), True) for k in range(6)]
    script += [(mon(k, S.MONITORING_READY), True) for k in range(6, 10)]
    script += [(mon(k, S.COMMANDING_WAIT), True) for k in range(10, 12)]
    script += [(mon(k, S.COMMANDING_ACTIVE), True) for k in range(12, 20)]
    replies, trace, final, log, station = run_lockstep(script)
    by_seq = {r.reflected_sequence_counter: r for r in replies if r is not None}
    assert len(by_seq) == 20
    np.testing.assert_allclose(by_seq[5].joint_torque, TAU)           # ramped to full
    assert all(by_seq[k].joint_torque is None for k in range(6, 10))  # monitoring: no torque
    assert all(np.all(by_seq[k].joint_torque == 0) for k in (10, 11))  # WAIT: zeros
    # Re-entry: from zero, one gate step per cycle.
    for k, gate in zip(range(12, 17), (0.25, 0.5, 0.75, 1.0, 1.0)):
        np.testing.assert_allclose(by_seq[k].joint_torque, gate * TAU, rtol=1e-12)
    scale = [out["torque_scale"][0] for out in trace]
    assert 0.0 in scale and scale[-1] == 1.0
    assert any(out["status"]["fault"] == 1.0 for out in trace)  # left ACTIVE after being there
    # Healthy again when the last message came (the updates after it wait in vain).
    last_received = next(out for out in trace if out["status"]["used"] == trace[-1]["status"]["used"])
    assert last_received["status"]["fault"] == 0.0


def test_quality_poor_fades_torque_but_keeps_answering():
    script = [(mon(k, S.COMMANDING_ACTIVE), True) for k in range(6)]
    script += [(mon(k, S.COMMANDING_ACTIVE, quality=ConnectionQuality.POOR), True) for k in range(6, 12)]
    script += [(mon(k, S.COMMANDING_ACTIVE, quality=ConnectionQuality.FAIR), True) for k in range(12, 18)]
    replies, trace, final, log, station = run_lockstep(script)
    by_seq = {r.reflected_sequence_counter: r for r in replies if r is not None}
    assert sorted(by_seq) == list(range(18))  # every message answered
    for k, gate in zip(range(6, 11), (0.75, 0.5, 0.25, 0.0, 0.0)):
        np.testing.assert_allclose(by_seq[k].joint_torque, gate * TAU, rtol=1e-12, atol=1e-15)
    for k, gate in zip(range(12, 16), (0.25, 0.5, 0.75, 1.0)):  # FAIR >= min_quality
        np.testing.assert_allclose(by_seq[k].joint_torque, gate * TAU, rtol=1e-12)
    assert_no_torque_jump(replies, 0.25)


def test_duplicates_reordering_bursts_and_foreign_senders():
    """Single-threaded: datagrams are queued before each update, so the order is exact."""
    config = FriConfig(port=0, engine="python", await_command=LOCKSTEP, receive_timeout=0.5, startup_timeout=3.0, torque_ramp_time=0.004)
    diagram, station, _ = build(config, torque=TAU)
    robot = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    robot.bind(("127.0.0.1", 0))
    other = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    other.bind(("127.0.0.2", 0))
    client = ("127.0.0.1", station.local_port())

    def send(*seqs, sock=robot):
        for seq in seqs:
            sock.sendto(CODEC.encode_monitoring(mon(seq, S.COMMANDING_ACTIVE)), client)

    simulator = Simulator(diagram)
    try:
        send(0)
        simulator.Initialize()           # takes 0 (pending)
        send(1)
        simulator.AdvanceTo(1 * H)       # answers 0, takes 1
        send(2, 2)
        simulator.AdvanceTo(2 * H)       # answers 1, takes 2; the duplicate is stale
        send(4, 3)
        simulator.AdvanceTo(3 * H)       # answers 2, takes 4 (3 lost so far); 3 then reordered
        send(50, sock=other)
        send(5, 6, 7)
        simulator.AdvanceTo(4 * H)       # answers 4; drops the foreign one; 5, 6 skipped, takes 7
        send(8)
        simulator.AdvanceTo(6 * H)       # answers 7, takes 8; answers 8, then misses
        final = outputs(station, simulator)
        log = station.received_log()
        robot.settimeout(0.5)
        answered = []
        for _ in range(6):
            answered.append(CODEC.decode_command(robot.recvfrom(2048)[0]).reflected_sequence_counter)
        robot.settimeout(0.05)
        with pytest.raises(socket.timeout):
            robot.recvfrom(2048)
    finally:
        station.close()
        robot.close()
        other.close()
    assert answered == [0, 1, 2, 4, 7, 8]
    status = final["status"]
    # 3 after 4: counted once, as reordered (not lost, not stale); the second 2 is a duplicate.
    assert (status["stale"], status["reordered"], status["skipped"], status["foreign"], status["lost"]) == (
        1, 1, 2, 1, 0)
    assert status["received"] == 10 and status["used"] == 6 and status["missed"] == 1
    assert log["sequence_counter"].tolist() == [0, 1, 2, 2, 4, 3, 5, 6, 7, 8]
    assert log["disposition"].tolist() == [0, 0, 0, 2, 0, 2, 1, 1, 0, 0]


def test_non_finite_controller_output_holds_and_fades():
    script = [(mon(k, S.COMMANDING_ACTIVE), True) for k in range(11)]
    script += [(mon(11, S.COMMANDING_ACTIVE), False)]  # its reply comes after the run
    config = FriConfig(port=0, await_command=LOCKSTEP, receive_timeout=0.5, startup_timeout=3.0, torque_ramp_time=0.004)
    diagram, station, source = build(config, torque=TAU)
    robot = LockStepRobot(station, script).start()
    simulator = Simulator(diagram)
    try:
        simulator.Initialize()
        simulator.AdvanceTo(5 * H)  # replies 0..5 sent (the last by the publish event at 5 H), gate 1
        context = source.GetMyMutableContextFromRoot(simulator.get_mutable_context())
        bad = TAU.copy()
        bad[2] = np.nan
        source.get_mutable_source_value(context).set_value(bad)
        simulator.AdvanceTo(11 * H)
        robot.join()
        final = outputs(station, simulator)
    finally:
        station.close()
    torques = [r.joint_torque for r in robot.replies if r is not None]
    assert all(np.all(np.isfinite(t)) for t in torques)
    np.testing.assert_allclose(torques[6], 0.75 * TAU)  # the last finite value, fading
    np.testing.assert_allclose(torques[9], 0.0 * TAU)
    assert final["status"]["bad_input"] == 5 and final["status"]["fault"] == 1.0


# --------------------------------------------------------------------------- station against fri-sim with faults


PERIOD = 0.005
FAST_SESSION = ["--send-period", str(PERIOD), "--quality-window", "40", "--command-delay", "0.02",
                "--q0", "0,0.5,0,-1,0,1,0", "--lockstep"]


def run_against_fri_sim(fri_sim, tmp_path, fri_sim_args, ticks, until=None, config=None,
                        torque=TAU * 0.1):
    """``ticks`` client updates against fri-sim in lockstep (or until ``until(trace)``).

    The client waits up to 5 s for a message: in lockstep a loaded machine
    delays messages, and only the faults lose them.
    """
    config = config or FriConfig(port=0, await_command=LOCKSTEP, send_period=PERIOD, startup_timeout=20.0, receive_timeout=5.0,
                                 late_factor=10.0, torque_ramp_time=0.05)
    diagram, station, _ = build(config, torque=torque)
    stats_path = tmp_path / "stats.json"
    fri_sim(station.local_port(), *FAST_SESSION, *fri_sim_args,
                                   "--active-duration", "30", stats=stats_path)
    simulator = Simulator(diagram)
    trace = []
    try:
        simulator.Initialize()
        assert outputs(station, simulator)["session_state"][0] == S.COMMANDING_ACTIVE
        for k in range(1, ticks + 1):
            simulator.AdvanceTo(k * PERIOD)
            trace.append(outputs(station, simulator))
            if until is not None and until(trace):
                break
        fri_sim.processes[-1].terminate()
        assert fri_sim.processes[-1].wait(timeout=20) == 0
        log = station.received_log()
    finally:
        station.close()
    return trace, json.loads(stats_path.read_text()), log


def test_lossy_link_keeps_commanding(fri_sim, tmp_path):
    trace, stats, log = run_against_fri_sim(
        fri_sim, tmp_path, ["--seed", "5", "--faults-from", "0.5", "--loss-rate", "0.05",
                              "--duplicate-rate", "0.05", "--reorder-rate", "0.05",
                              "--malformed-rate", "0.05"], ticks=300)
    status = trace[-1]["status"]
    assert stats["aborts"] == 0, stats["transitions"]
    assert trace[-1]["session_state"][0] == S.COMMANDING_ACTIVE
    injected = stats["faults"]
    assert injected["lost"] > 0 and injected["duplicated"] > 0 and injected["malformed"] > 0
    assert status["lost"] >= injected["lost"] - 2  # every dropped message shows as a gap
    assert status["stale"] >= injected["duplicated"]  # each duplicate is ignored
    assert status["malformed"] > 0 and status["malformed"] <= injected["malformed"]
    assert len(log["sequence_counter"]) == status["received"]
    assert_no_torque_jump_log(log, PERIOD / 0.05)


def assert_no_torque_jump_log(log, step, scale=TAU * 0.1):
    """Between two commands the robot applies, the torque changes by one gate step at most.

    Commands applied: replies to COMMANDING_ACTIVE messages, in order; after any
    other state the robot applied none, so the next one must start near zero.
    """
    answered = np.isfinite(log["reply_sequence_counter"])
    active = log["session_state"][answered] == S.COMMANDING_ACTIVE
    sent = log["torque_sent"][answered]
    previous = np.zeros(7)
    for is_active, torque in zip(active, sent):
        if not is_active:
            previous = np.zeros(7)
            continue
        assert np.all(np.abs(torque - previous) <= step * np.abs(scale) + 1e-9), (previous, torque)
        previous = torque


def test_disconnect_aborts_the_robot_and_the_station_recovers(fri_sim, tmp_path):
    def recovered(trace):
        left = any(out["session_state"][0] != S.COMMANDING_ACTIVE for out in trace)
        return left and trace[-1]["session_state"][0] == S.COMMANDING_ACTIVE and trace[-1]["torque_scale"][0] == 1.0

    # The client gives up on a message after 50 ms, so the 0.3 s cut (at least
    # 0.3 s of wall time: the robot's ticks never run faster) shows as missed updates.
    config = FriConfig(port=0, await_command=LOCKSTEP, send_period=PERIOD, startup_timeout=20.0, receive_timeout=0.05, late_factor=10.0,
                       torque_ramp_time=0.05)
    trace, stats, log = run_against_fri_sim(
        fri_sim, tmp_path, ["--disconnect-at", "0.8", "--reconnect-at", "1.1", "--restart-after", "0.05"],
        ticks=1200, until=recovered, config=config)
    assert recovered(trace), [out["session_state"][0] for out in trace[-5:]]
    assert stats["aborts"] == 1
    states = [int(out["session_state"][0]) for out in trace]
    assert S.MONITORING_WAIT in states  # the robot's safe state, seen after the link came back
    missed = trace[-1]["status"]["missed"]
    assert missed >= 3  # ~0.3 s without messages, 50 ms per missed update
    gates = [out["torque_scale"][0] for out in trace]
    assert 0.0 in gates[10:]
    assert_no_torque_jump_log(log, PERIOD / 0.05)
    assert len(log["sequence_counter"]) == trace[-1]["status"]["received"]


def test_late_replies_drop_quality_and_the_robot_stops(fri_sim, tmp_path):
    # Every reply reaches the robot 12 ms late (> 2 periods): quality falls to
    # POOR, the robot aborts and holds; the station fades its torque out.
    def stopped(trace):
        return trace[-1]["session_state"][0] != S.COMMANDING_ACTIVE and trace[-1]["torque_scale"][0] == 0.0

    trace, stats, log = run_against_fri_sim(fri_sim, tmp_path, ["--faults-from", "0.6", "--reply-delay",
                                                                  "0.012"], ticks=800, until=stopped)
    assert stopped(trace)
    assert stats["aborts"] == 1 and stats["missed"] >= 10
    qualities = [int(out["connection_quality"][0]) for out in trace]
    assert min(qualities) <= ConnectionQuality.FAIR
    assert trace[-1]["status"]["fault"] == 1.0
    assert_no_torque_jump_log(log, PERIOD / 0.05)


def test_jitter_reorders_and_delays_without_harm(fri_sim, tmp_path):
    trace, stats, log = run_against_fri_sim(
        fri_sim, tmp_path, ["--seed", "11", "--faults-from", "0.5", "--jitter", "0.012"], ticks=300)
    status = trace[-1]["status"]
    # 0-12 ms extra latency (robot time) at a 5 ms period: some messages
    # overtake others, several reach the client in one tick.
    assert status["stale"] + status["skipped"] + status["reordered"] > 0 and stats["faults"]["delayed"] > 50
    assert status["malformed"] == 0
    assert np.all(np.isfinite(trace[-1]["velocity_estimated"]))
    assert len(log["sequence_counter"]) == status["received"]


# --------------------------------------------------------------------------- plausibility, rate limit, fade-out, sessions


def lockstep_config(**kw):
    """Scripted robot: a long receive timeout, so a dropped message never turns into a missed cycle."""
    fields = dict(port=0, await_command=LOCKSTEP, receive_timeout=0.5, startup_timeout=3.0, torque_ramp_time=0.004)
    fields.update(kw)
    return FriConfig(**fields)


def test_implausible_samples_are_dropped_counted_and_the_measurement_held():
    step = np.full(7, 0.001)  # 1 rad/s: within every joint's speed limit
    script = [(mon(k, S.COMMANDING_ACTIVE, q=Q0 + step * k), True) for k in range(6)]
    bad = [
        mon(6, S.COMMANDING_ACTIVE, q=Q0 + step * 6 + np.array([0, 0.031, 0, 0, 0, 0, 0])),  # jump
        mon(7, S.COMMANDING_ACTIVE, q=np.array([0.0, 2.5, 0, -1, 0, 1, 0])),                  # range
        mon(8, S.COMMANDING_ACTIVE, q=Q0 + step * 5, t=4.5 * H),                              # time back
        mon(9, S.COMMANDING_ACTIVE, q=Q0 + step * 6, t=6 * H),                                # t vs counter
        mon(2, S.COMMANDING_ACTIVE, q=Q0 + step * 6, t=6 * H),                                # counter back
    ]
    script += [(message, False) for message in bad]
    script += [(mon(k, S.COMMANDING_ACTIVE, q=Q0 + step * k), True) for k in range(10, 14)]
    replies, trace, final, log, station = run_lockstep(script, config=lockstep_config())
    # Message 10 is measured against 5, the last good one (dt 5 ms from the time stamps).
    after = [out for out in trace if out["status"]["used"] == 7][0]
    np.testing.assert_allclose(after["position_measured"], Q0 + step * 10)
    assert all(r is None for r in replies[6:6 + len(bad)])  # never answered
    answered = [r.reflected_sequence_counter for r in replies if r is not None]
    assert answered == [0, 1, 2, 3, 4, 5, 10, 11, 12, 13]
    status = final["status"]
    assert status["implausible"] == len(bad), status
    assert status["stale"] == 0 and status["malformed"] == 0
    assert status["received"] == 6 + len(bad) + 4
    assert all(np.all(np.abs(out["velocity_estimated"]) <= 1.0 + 1e-6) for out in trace)
    assert log["disposition"].tolist() == [0] * 6 + [3] * len(bad) + [0] * 4


def test_torque_rate_limit():
    tau = np.array([20.0, -20.0, 9.0, 3.0, -1.0, 0.5, 0.0])
    script = [(mon(k, S.COMMANDING_ACTIVE), True) for k in range(14)]
    config = lockstep_config(torque_ramp_time=0.0, max_torque_step=2.0, fade_out_cycles=0)
    replies, trace, final, log, station = run_lockstep(script, config=config, torque=tau)
    torques = [r.joint_torque for r in replies if r is not None]
    assert len(torques) == 14
    for k, torque in enumerate(torques[:12]):
        np.testing.assert_allclose(torque, np.clip(tau, -2.0 * (k + 1), 2.0 * (k + 1)), rtol=1e-12)
    np.testing.assert_allclose(torques[-1], tau)
    assert_no_torque_jump(replies, 1.0, scale=np.full(7, 2.0))  # |step| <= 2 N m
    with pytest.raises(ValueError, match="^max_torque_step: "):
        FriConfig(max_torque_step=0.0)
    with pytest.raises(ValueError, match="^max_torque_step: "):
        FriConfig(max_torque_step=math.inf)
    with pytest.raises(ValueError, match="^fade_out_cycles: "):
        FriConfig(fade_out_cycles=-1)
    with pytest.raises(ValueError, match="^speed_limit_factor: "):
        FriConfig(speed_limit_factor=0.5)
    with pytest.raises(ValueError, match="^joint_range_margin: "):
        FriConfig(joint_range_margin=-0.1)


@pytest.mark.parametrize("tau, cycles", [(TAU, 5), (TAU * 10.0, 10)])  # 20 N m at 2 N m per cycle: 10
def test_close_fades_the_torque_out(tau, cycles):
    n = 12  # full torque reached (20 N m at 2 N m per cycle: 10 cycles)
    script = [(mon(k, S.COMMANDING_ACTIVE), True) for k in range(n + cycles + 1)]
    script += [(mon(n + cycles + 1, S.COMMANDING_ACTIVE), False)]  # after the fade: no reply
    config = lockstep_config(torque_ramp_time=0.0, max_torque_step=2.0, fade_out_cycles=5)
    diagram, station, _ = build(config, torque=tau)
    robot = LockStepRobot(station, script, silence=0.05).start()
    simulator = Simulator(diagram)
    try:
        simulator.Initialize()
        simulator.AdvanceTo((n - 1) * H)  # publish events 0..n-1: replies 0..n-1 sent
    finally:
        t0 = time.perf_counter()
        station.close()              # receives n.. and answers with the torque faded out, then stops
        closed_in = time.perf_counter() - t0
    robot.join()
    torques = [r.joint_torque for r in robot.replies if r is not None]
    # The fade starts with the first reply the core sends after close(): the reply to message n, or, when
    # the core's thread had not yet sent the reply to message n-1 (whose command the diagram published
    # just before AdvanceTo returned) by then, already that one.  Which of the two depends on the
    # scheduler, not on the station, so both are right; what follows from it is checked exactly.
    reached = next(k for k, t in enumerate(torques) if np.allclose(t, tau))  # after the rate-limited ramp
    full = next(k for k, t in enumerate(torques) if k > reached and not np.allclose(t, tau))
    assert full in (n - 1, n), ([t[0] for t in torques], [r is None for r in robot.replies])
    assert len(torques) == full + cycles and robot.replies[-1] is None, ([t[0] for t in torques], [r is None for r in robot.replies])
    assert all(r is not None for r in robot.replies[: full + cycles])  # no reply skipped before the end
    for i in range(1, cycles + 1):
        np.testing.assert_allclose(torques[full - 1 + i], tau * (1.0 - i / cycles), rtol=1e-12, atol=1e-12)
    assert_no_torque_jump(robot.replies, 1.0, scale=np.full(7, 2.0))
    assert closed_in < 5.0
    # The robot gone: close returns after one receive timeout.
    diagram, station, _ = build(lockstep_config(receive_timeout=0.05), torque=tau)
    robot = LockStepRobot(station, [(mon(k, S.COMMANDING_ACTIVE), True) for k in range(3)]).start()
    simulator = Simulator(diagram)
    simulator.Initialize()
    simulator.AdvanceTo(2 * H)
    robot.join()
    t0 = time.perf_counter()
    station.close()
    assert time.perf_counter() - t0 < 1.0


def test_new_session_after_a_restart_is_recognised_at_once():
    t_restart = 1.0  # the new session's time stamps are later, its counter starts again at 0
    script = [(mon(k, S.COMMANDING_ACTIVE), True) for k in range(500, 510)]
    script += [(mon(0, S.MONITORING_WAIT, t=t_restart), True),
               (mon(1, S.MONITORING_READY, t=t_restart + H), True),
               (mon(2, S.COMMANDING_WAIT, t=t_restart + 2 * H), True)]
    script += [(mon(k, S.COMMANDING_ACTIVE, t=t_restart + k * H), True) for k in range(3, 9)]
    # A delayed message of the old session (larger counter, older time stamp):
    # neither a restart nor used, but implausible.
    script += [(mon(505, S.MONITORING_READY), False)]
    script += [(mon(9, S.COMMANDING_ACTIVE, t=t_restart + 9 * H), True)]
    replies, trace, final, log, station = run_lockstep(script, config=lockstep_config())
    answered = [r.reflected_sequence_counter for r in replies if r is not None]
    assert answered == list(range(500, 510)) + list(range(10)), answered
    states = [int(out["session_state"][0]) for out in trace]
    # (the core answers the new session's monitoring messages by itself; the
    # diagram samples the robot's clock at its own ticks and may not see them)
    assert states[-1] == S.COMMANDING_ACTIVE
    assert S.MONITORING_WAIT in log["session_state"]
    status = final["status"]
    assert status["restarts"] == 1 and status["stale"] == 0 and status["implausible"] == 1
    assert status["lost"] == 0 and status["missed"] <= 2  # (the updates after the script's end wait in vain)
    by_seq = {r.reflected_sequence_counter: r for r in replies[10:] if r is not None}
    assert by_seq[0].joint_torque is None and np.all(by_seq[2].joint_torque == 0)
    for k, gate in zip(range(3, 8), (0.25, 0.5, 0.75, 1.0, 1.0)):  # fades in again from 0
        np.testing.assert_allclose(by_seq[k].joint_torque, gate * TAU, rtol=1e-12)


def test_reordered_pair_is_counted_once():
    script = [(mon(k, S.COMMANDING_ACTIVE), True) for k in range(4)]
    script += [([mon(5, S.COMMANDING_ACTIVE)], True), (mon(4, S.COMMANDING_ACTIVE), False)]
    script += [(mon(k, S.COMMANDING_ACTIVE), True) for k in range(6, 9)]
    replies, trace, final, log, station = run_lockstep(script, config=lockstep_config())
    answered = [r.reflected_sequence_counter for r in replies if r is not None]
    assert answered == [0, 1, 2, 3, 5, 6, 7, 8]
    status = final["status"]
    assert (status["reordered"], status["lost"], status["stale"]) == (1, 0, 0), status


class _PD(LeafSystem):
    """tau = kp (q_target - q) - kd v: a torque that follows the measurement, as the controller's does."""

    def __init__(self, q_target, kp, kd):
        super().__init__()
        self._q_target, self._kp, self._kd = np.asarray(q_target, float), kp, kd
        self._q = self.DeclareVectorInputPort("q", 7)
        self._v = self.DeclareVectorInputPort("v", 7)
        self.DeclareVectorOutputPort("tau", 7, self._calc)

    def _calc(self, context, output):
        q, v = self._q.Eval(context), self._v.Eval(context)
        output.SetFromVector(self._kp * (self._q_target - q) - self._kd * v)


def test_bit_flips_from_fri_sim_are_dropped_and_the_torque_never_steps(fri_sim, tmp_path):
    """fri-sim's bitflip fault over 127.0.0.1, in lockstep: no implausible sample reaches the controller.

    A PD law on the measured position and velocity (kp 400 N m/rad, kd 20 N m s/rad)
    makes a 0.03 rad error a 12 N m step and the velocity spike it causes a
    larger one; the station must drop such samples (counted ``implausible``),
    keep the velocity estimate within speed_limit_factor x the joint limits,
    and never step the sent torque by more than ``max_torque_step``.
    """
    from drake_energy_ctrl.stations.fri.checks import iiwa_limits

    h, cycles, q0 = 0.001, 600, np.array([0.0, 0.5, 0.0, -1.0, 0.0, 1.0, 0.0])
    config = FriConfig(port=0, await_command=LOCKSTEP, send_period=h, startup_timeout=30.0, receive_timeout=5.0, late_factor=10.0,
                       torque_ramp_time=0.02, max_torque_step=1.0, fade_out_cycles=20)
    builder = DiagramBuilder()
    station = add_fri_station(builder, config)
    pd = builder.AddSystem(_PD(q0 + 0.05, kp=400.0, kd=20.0))
    builder.Connect(station.GetOutputPort("position_measured"), pd.get_input_port(0))
    builder.Connect(station.GetOutputPort("velocity_estimated"), pd.get_input_port(1))
    builder.Connect(pd.get_output_port(), station.GetInputPort("torque_commanded"))
    diagram = builder.Build()
    stats_path = tmp_path / "stats.json"
    # Lockstep: the robot waits for each reply (at most 50 ms more for the
    # replies the client rightly never sends to a dropped message).
    fri_sim(
        station.local_port(), "--send-period", str(h), "--q0", ",".join(map(str, q0)),
        "--lockstep", "--lockstep-timeout", "0.05", "--time-scale", "2", "--command-timeout", "0.4",
        "--fair-miss-share", "0.8", "--quality-window", "40", "--command-delay", "0.02",
        "--active-duration", "60", "--seed", "3", "--faults-from", "0.05", "--malformed-rate", "0.1",
        "--malformed-kinds", "bitflip", stats=stats_path)
    simulator = Simulator(diagram)
    trace = []
    try:
        simulator.Initialize()
        assert outputs(station, simulator)["session_state"][0] == S.COMMANDING_ACTIVE
        t0 = time.perf_counter()
        for k in range(1, cycles + 1):
            simulator.AdvanceTo(k * h)
            trace.append(outputs(station, simulator))
            assert time.perf_counter() - t0 < 120.0
        fri_sim.processes[-1].terminate()
        assert fri_sim.processes[-1].wait(timeout=20) == 0
    finally:
        station.close()
    log = station.received_log()
    stats = json.loads(stats_path.read_text())
    status = trace[-1]["status"]
    injected = stats["faults"]["malformed"]
    assert injected >= 30, stats["faults"]
    # Most flips either break the encoding or make the sample implausible.
    assert status["implausible"] >= 5 and status["malformed"] >= 5, status
    assert status["implausible"] + status["malformed"] <= injected
    assert stats["aborts"] == 0, stats["transitions"]
    # The velocity estimate stays within the speed limits times the factor.
    _, _, v_max = iiwa_limits()
    v_bound = config.speed_limit_factor * v_max
    assert all(np.all(np.abs(out["velocity_estimated"]) <= v_bound + 1e-9) for out in trace)
    # Used samples move no faster than that between their robot time stamps.
    # (robot_time is a float of Unix seconds: 0.2 us resolution, 2e-4 of a period.)
    used = (log["disposition"] == 0) & np.isfinite(log["robot_time"])
    q_used, t_used = log["position_measured"][used], log["robot_time"][used]
    speeds = np.abs(np.diff(q_used, axis=0)) / np.diff(t_used)[:, None]
    assert np.all(speeds <= v_bound * (1 + 1e-3)), speeds.max(axis=0)
    # The sent torque never steps by more than max_torque_step (fade-out included).
    assert_no_torque_jump_log(log, 1.0, scale=np.full(7, config.max_torque_step))
    sent = log["torque_sent"][np.isfinite(log["reply_sequence_counter"])]
    assert np.abs(sent).max() > 5.0  # the PD did command torque


def test_fri_sim_restart_is_a_new_session_at_once(fri_sim, tmp_path):
    """fri-sim ends its session and a new fri-sim starts on the same client port (counter from 0)."""
    h, q0 = 0.001, "0,0.5,0,-1,0,1,0"
    config = FriConfig(port=0, await_command=LOCKSTEP, send_period=h, startup_timeout=30.0, receive_timeout=1.0, late_factor=10.0,
                       torque_ramp_time=0.02)
    diagram, station, _ = build(config, torque=TAU)
    lockstep = ["--send-period", str(h), "--q0", q0, "--lockstep", "--time-scale", "2",
                "--command-timeout", "0.4", "--fair-miss-share", "0.8", "--quality-window", "40",
                "--command-delay", "0.02"]
    first_stats, second_stats = tmp_path / "first.json", tmp_path / "second.json"
    fri_sim(station.local_port(), *lockstep, "--active-duration", "0.3",
                                   stats=first_stats)
    simulator = Simulator(diagram)
    trace = []
    try:
        simulator.Initialize()
        assert outputs(station, simulator)["session_state"][0] == S.COMMANDING_ACTIVE
        t0, k = time.perf_counter(), 0
        while k < 5000 and time.perf_counter() - t0 < 120.0:
            k += 1
            simulator.AdvanceTo(k * h)
            trace.append(outputs(station, simulator))
            if len(fri_sim.processes) == 1 and fri_sim.processes[0].poll() is not None:
                fri_sim(station.local_port(), *lockstep, "--active-duration", "30",
                                               stats=second_stats)
            out = trace[-1]
            if (out["status"]["restarts"] and out["session_state"][0] == S.COMMANDING_ACTIVE
                    and out["torque_scale"][0] == 1.0):
                break
        fri_sim.processes[-1].terminate()
        assert fri_sim.processes[-1].wait(timeout=20) == 0 and fri_sim.processes[0].returncode == 0
    finally:
        station.close()
    log = station.received_log()
    status = trace[-1]["status"]
    assert len(fri_sim.processes) == 2
    assert status["restarts"] == 1 and status["stale"] == 0 and status["implausible"] == 0, status
    assert trace[-1]["session_state"][0] == S.COMMANDING_ACTIVE and trace[-1]["torque_scale"][0] == 1.0
    # The new session's very first message (counter 0, after the old session's
    # hundreds) is used and answered.
    seq = log["sequence_counter"]
    restart = int(np.flatnonzero((seq[1:] < seq[:-1]) & (seq[1:] == 0))[0]) + 1
    assert seq[restart - 1] > 300
    assert log["disposition"][restart] == 0 and np.isfinite(log["reply_sequence_counter"][restart])
    assert log["session_state"][restart] == S.MONITORING_WAIT
    # None of the new session's messages is ignored as stale or implausible
    # (the IDLE burst of the final terminate() may be skipped, 1).
    assert not np.any(np.isin(log["disposition"][restart:], (2, 3)))
    second = json.loads(second_stats.read_text())
    assert second["invalid_replies"] == 0 and second["aborts"] == 0
    assert S.COMMANDING_ACTIVE in [state for _, state in second["transitions"]]


# --------------------------------------------------------------------------- fri-sim as KUKA's controller


def _answer_fri_sim(sock, valid_wait, limit=3000):
    """A raw client for the in-process fri-sim: answers every message, in COMMANDING_WAIT validly or not."""
    states = []
    sock.settimeout(5.0)
    for _ in range(limit):
        data, address = sock.recvfrom(4096)
        message = CODEC.decode_monitoring(data)
        states.append(message.session_state)
        if message.session_state == S.IDLE:
            break
        commanding = message.session_state in (S.COMMANDING_WAIT, S.COMMANDING_ACTIVE)
        position = message.ipo_joint_position if commanding else message.commanded_joint_position
        torque = np.zeros(7) if commanding and (valid_wait or message.session_state != S.COMMANDING_WAIT) else None
        reply = CommandMessage(sequence_counter=len(states), reflected_sequence_counter=message.sequence_counter,
                               joint_position=position, joint_torque=torque)
        sock.sendto(CODEC.encode_command(reply), address)
    return states


@pytest.mark.parametrize("valid_wait", [False, True])
def test_fri_sim_commands_only_after_valid_replies_in_commanding_wait(valid_wait):
    import threading

    from drake_energy_ctrl.fri_sim.robot import FriRobotSimulator, RobotSimConfig

    client = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    client.bind(("127.0.0.1", 0))
    config = RobotSimConfig(client_port=client.getsockname()[1], lockstep=True, duration=0.4,
                            quality_window=40, command_delay=0.02, wait_duration=0.02, command_timeout=0.05,
                            lockstep_timeout=0.02, q0=list(Q0))
    with FriRobotSimulator(config) as robot:
        thread = threading.Thread(target=robot.run, daemon=True)
        thread.start()
        try:
            states = _answer_fri_sim(client, valid_wait)
        finally:
            robot.stop()
            thread.join(timeout=20)
            client.close()
        stats = robot.stats
    entered = [state for _, state in stats.transitions]
    assert S.COMMANDING_WAIT in entered and states[-1] == S.IDLE
    if valid_wait:
        assert S.COMMANDING_ACTIVE in entered and stats.invalid_replies == 0 and stats.aborts == 0
    else:
        # Every reply in COMMANDING_WAIT lacked jointTorque: never ACTIVE, back to
        # monitoring (the quality falls, or the wait times out: an abort).
        assert S.COMMANDING_ACTIVE not in entered and S.COMMANDING_ACTIVE not in states
        assert stats.invalid_replies > 0
        wait = entered.index(S.COMMANDING_WAIT)
        assert entered[wait + 1] == S.MONITORING_WAIT


def test_receive_multiplier_two_against_fri_sim(fri_sim, tmp_path):
    """The station answers every 2nd message (as the SDK); fri-sim counts none of the others as missed."""
    h = 0.001
    config = FriConfig(port=0, await_command=LOCKSTEP, send_period=h, startup_timeout=30.0, receive_timeout=5.0, late_factor=10.0)
    diagram, station, _ = build(config, torque=TAU * 0.1)
    stats_path = tmp_path / "stats.json"
    fri_sim(
        station.local_port(), "--send-period", str(h), "--q0", "0,0.5,0,-1,0,1,0", "--lockstep",
        "--time-scale", "2", "--quality-window", "40", "--command-delay", "0.02", "--receive-multiplier", "2",
        "--command-timeout", "0.4", "--active-duration", "30", stats=stats_path)
    simulator = Simulator(diagram)
    try:
        simulator.Initialize()
        assert outputs(station, simulator)["session_state"][0] == S.COMMANDING_ACTIVE
        simulator.AdvanceTo(0.3)
        out = outputs(station, simulator)
        fri_sim.processes[-1].terminate()
        assert fri_sim.processes[-1].wait(timeout=20) == 0
    finally:
        station.close(fade_out=False)
    stats = json.loads(stats_path.read_text())
    status = out["status"]
    assert stats["aborts"] == 0 and stats["invalid_replies"] == 0, stats
    assert out["session_state"][0] == S.COMMANDING_ACTIVE
    assert stats["missed"] <= 1, stats  # (the very first message: the client answers the 2nd)
    assert abs(status["sent"] - status["received"] / 2) <= 2, status
