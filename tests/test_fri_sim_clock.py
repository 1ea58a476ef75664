"""fri-sim's compiled tick clock (``_core.RobotClock``, ``fri_sim/clocked.py``) over real UDP on 127.0.0.1.

The clock sends exactly the bytes Python published for each tick, in tick
order, each once; a tick whose bytes come late goes out late and is counted,
never skipped or made up; datagrams from another host (or, strict, another
port) are dropped and counted; replies come back with their bytes and an
arrival stamp on ``time.perf_counter``'s clock.  Then the closed loop: fri-sim
on the compiled clock at time scale 1 against the project's FRI station.
Every verdict holds however loaded the machine is: the tests look at what was
sent and received, not at how fast.
"""

import json
import os
import socket
import time

import numpy as np
import pytest

from drake_energy_ctrl.stations.fri import _core

H = 0.002  # the clock's period in the unit tests, s


def _client():
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind(("127.0.0.1", 0))
    sock.settimeout(10.0)
    return sock


def _clock(client_port, **kw):
    return _core.RobotClock(bind_host="127.0.0.1", port=0, client_host="127.0.0.1", client_port=client_port,
                            period=kw.pop("period", H), **kw)


def _until_sent(clock, tick, timeout=10.0):
    """The clock's tick records up to ``tick`` (waits for them)."""
    records, events, end = [], clock.events, time.perf_counter() + timeout
    while not records or records[-1][0] < tick:
        assert time.perf_counter() < end, f"tick {tick} not sent in {timeout} s"
        new = clock.drain_ticks()
        if not new:
            events = clock.wait(events, time.perf_counter() + 0.05)
        records += new
    return records


def test_the_clock_sends_each_published_tick_once_in_order_with_its_bytes():
    client = _client()
    clock = _clock(client.getsockname()[1])
    rng = np.random.default_rng(0)
    published = [rng.bytes(int(rng.integers(1, 1500))) for _ in range(200)]
    try:
        assert clock.publish(0, published[0])
        clock.start(_core.monotonic() + H, 0)
        records, received = [], []
        for k in range(1, len(published)):
            records += _until_sent(clock, k - 1)
            received.append(client.recvfrom(4096)[0])  # read as they come: the socket's buffer is small
            assert not clock.publish(k - 1, b"again"), "a tick is published once"
            assert clock.publish(k, published[k])
        records += _until_sent(clock, len(published) - 1)
        received.append(client.recvfrom(4096)[0])
        clock.stop()
        client.settimeout(0.2)
        with pytest.raises(socket.timeout):  # nothing more: no tick twice, none made up
            client.recvfrom(4096)
    finally:
        clock.close()
        client.close()
    assert received == published
    assert [r[0] for r in records] == list(range(len(published)))
    assert all(r[5] for r in records)  # sendto took each whole
    sent, scheduled = np.array([r[2] for r in records]), np.array([r[1] for r in records])
    assert np.all(np.diff(sent) > 0) and np.all(np.diff(scheduled) > 0)
    counters = clock.counters()
    assert counters["sent"] == len(published) and counters["skipped"] == 0


def test_a_tick_whose_bytes_come_late_is_sent_late_and_counted_not_skipped_or_made_up():
    client = _client()
    clock = _clock(client.getsockname()[1])
    try:
        clock.publish(0, b"tick 0")
        clock.start(_core.monotonic() + H, 0)
        first = _until_sent(clock, 0)
        time.sleep(100 * H)  # ticks 1.. are due, and Python has not prepared them
        published_at = time.perf_counter()
        clock.publish(1, b"tick 1")
        second = _until_sent(clock, 1)
        clock.publish(2, b"tick 2")
        third = _until_sent(clock, 2)
        received = [client.recvfrom(4096)[0] for _ in range(3)]
        clock.stop()
    finally:
        clock.close()
        client.close()
    assert received == [b"tick 0", b"tick 1", b"tick 2"]
    (late,) = second
    assert late[0] == 1 and late[4], late  # published after its deadline: late
    assert late[2] >= published_at and late[2] - late[1] > H  # out only once it was there: a stall
    assert third[0][3] >= third[0][1]  # the schedule moved on from the late tick: no burst of catch-up ticks
    counters = clock.counters()
    assert counters["sent"] == 3 and counters["late_bytes"] >= 1 and counters["stalls"] >= 1
    assert counters["skipped"] == 0 and first[0][0] == 0


def test_replies_come_back_with_their_bytes_and_arrival_and_foreign_senders_are_dropped():
    client = _client()
    port = client.getsockname()[1]
    clock = _clock(port, strict_client=True)
    other_host = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    other_port = _client()
    try:
        other_host.bind(("127.0.0.2", 0))  # another host on loopback, as the core's foreign-host tests use
        clock.publish(0, b"tick 0")
        clock.start(_core.monotonic() + 30.0, 0)  # tick 0 far ahead: the thread only serves the socket
        robot = ("127.0.0.1", clock.local_port)
        before = time.perf_counter()
        replies = [b"reply %d" % i + bytes(range(256)) * i for i in range(5)]
        for reply in replies:
            other_host.sendto(b"not the client", robot)
            other_port.sendto(b"not the client's port", robot)
            client.sendto(reply, robot)
        got, events, end = [], clock.events, time.perf_counter() + 10.0
        while len(got) < len(replies) or clock.counters()["foreign"] < 2 * len(replies):
            assert time.perf_counter() < end, (got, clock.counters())
            got += clock.drain_replies()
            events = clock.wait(events, time.perf_counter() + 0.05)
        after = time.perf_counter()
        first_foreign, other_host_address = clock.foreign_sender, other_host.getsockname()
        clock.stop()
    finally:
        clock.close()
        for sock in (client, other_host, other_port):
            sock.close()
    assert [g[0] for g in got] == replies
    assert all((host, p) == ("127.0.0.1", port) for _, _, host, p in got)
    arrivals = np.array([g[1] for g in got])
    # On time.perf_counter's clock: after the sends began, before the drain ended (the kernel's stamp,
    # CLOCK_REALTIME, moved onto CLOCK_MONOTONIC; 1 ms for a step of the wall clock meanwhile).
    assert np.all(arrivals >= before - 1e-3) and np.all(arrivals <= after + 1e-3)
    counters = clock.counters()
    assert counters["foreign"] == 2 * len(replies) and counters["replies"] == len(replies)
    assert first_foreign == other_host_address  # the first one dropped, named for the log
    assert counters["sent"] == 0  # tick 0 was not due yet


def test_a_bad_address_or_a_taken_port_is_one_error():
    with pytest.raises(RuntimeError, match="not an IPv4 address"):
        _core.RobotClock(bind_host="127.0.0.1", port=0, client_host="nowhere", client_port=1, period=H)
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as taken:
        taken.bind(("127.0.0.1", 0))
        with pytest.raises(OSError, match="cannot bind"):
            _core.RobotClock(bind_host="127.0.0.1", port=taken.getsockname()[1], client_host="127.0.0.1",
                             client_port=1, period=H)


def test_the_closed_loop_with_the_fri_station_reaches_commanding_active_on_the_compiled_clock(fri_sim, tmp_path):
    from pydrake.systems.analysis import Simulator
    from pydrake.systems.framework import DiagramBuilder
    from pydrake.systems.primitives import ConstantVectorSource

    from drake_energy_ctrl.stations.fri.config import FriConfig
    from drake_energy_ctrl.stations.fri.station import add_fri_station

    builder = DiagramBuilder()
    station = add_fri_station(builder, FriConfig(port=0, startup_timeout=60.0))
    zero = builder.AddSystem(ConstantVectorSource(np.zeros(7)))
    builder.Connect(zero.get_output_port(), station.GetInputPort("torque_commanded"))
    diagram = builder.Build()
    stats_path = tmp_path / "stats.json"
    # Real time, no lockstep: a loaded machine may make replies late, so the robot measures and does not abort.
    robot = fri_sim(station.local_port(), "--clock", "compiled", "--time-scale", "1",
                    "--q0", "0,0.5,0,-1,0,1,0", "--active-duration", "120", "--command-timeout", "5",
                    "--fair-miss-share", "1.0", stats=stats_path)
    try:
        simulator = Simulator(diagram)
        simulator.Initialize()  # waits for COMMANDING_ACTIVE
        simulator.AdvanceTo(0.5)
        log = station.received_log()
        robot.terminate()
        assert robot.wait(timeout=60) == 0
    finally:
        station.close(fade_out=False)
    stats = json.loads(stats_path.read_text())
    assert stats["clock"] == "compiled"
    states = [state for _, state in stats["transitions"]]
    assert 4 in states and stats["aborts"] == 0, stats["transitions"]
    assert stats["sent_active"] > 0 and stats["active_cycles"] > 0
    # Every message accounted for: the ticks sent carry the counters 0.. (gaps only for ticks skipped
    # after a long stall), the client saw no counter twice and none the robot did not send.
    sent = stats["sent"]
    counters = np.asarray(log["sequence_counter"], dtype=int)
    assert len(counters) > 0 and np.all(np.diff(counters) > 0)
    assert counters.max() < sent + stats["overruns"] + 3  # + the closing IDLE messages
    assert stats["replies"] <= sent and stats["on_time"] + stats["missed"] <= sent
    assert stats["clock_late_ticks"] <= sent and stats["stalls"] <= sent
    assert np.isfinite(stats["send_lateness_p50"]) and stats["send_lateness_max"] >= stats["send_lateness_p50"]
    assert os.path.getsize(stats_path) > 0


def test_pinning_the_clocks_thread_where_it_cannot_run_is_a_one_line_error():
    # No CPU of the set exists: the thread refuses to start, and says why in one line.
    clock = _core.RobotClock(bind_host="127.0.0.1", port=0, client_host="127.0.0.1", client_port=1, period=H,
                             cpus=[100000])
    try:
        clock.publish(0, b"tick 0")
        with pytest.raises(RuntimeError, match="pinning") as error:
            clock.start(_core.monotonic() + 1.0, 0)
        assert "\n" not in str(error.value) and not clock.running
    finally:
        clock.close()
