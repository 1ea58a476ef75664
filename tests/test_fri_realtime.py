"""The FRI loop's real-time pieces, none of them timed: the reply order, the watchdog, fri-sim's reply book.

- The reply to each monitoring message carries the torque the controller
  computed from that message's own measurement (a controller whose torque is
  a gain on the measured position, against a scripted robot on 127.0.0.1).
- The watchdog counts a reply that left more than one send period after its
  message arrived: a controller that sleeps 3 ms per evaluation overruns on
  every cycle it answers (a sleep lasts at least as long as asked, so the
  count does not depend on the machine's speed), and a clean run under
  lockstep counts its overruns in ``fri_status`` like every other counter.
- ``fri_sim/replies.py``: a message is on time when its reply came within
  the deadline from when it was sent, judged only once that deadline has
  passed; a late send moves the deadline with it; the receive multiplier's
  window counts as answered.
- ``fri/realtime.py``: a priority out of range is one clear error.
"""

import time

import numpy as np
import pytest

from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder, LeafSystem
from pydrake.systems.primitives import Gain

from drake_energy_ctrl.stations.fri.codec import SessionState
from drake_energy_ctrl.stations.fri.config import FriConfig
from drake_energy_ctrl.stations.fri.realtime import RealtimeError, use_realtime
from drake_energy_ctrl.fri_sim.replies import ReplyBook
from drake_energy_ctrl.stations.fri.station import FRI_STATUS_FIELDS, add_fri_station
from test_fri_station import LockStepRobot, mon, outputs

S = SessionState


class _SlowPassThrough(LeafSystem):
    """torque = u, after sleeping ``delay`` s on every evaluation (a controller too slow for 1 kHz)."""

    def __init__(self, delay):
        super().__init__()
        self._delay = delay
        self.DeclareVectorInputPort("u", 7)
        self.DeclareVectorOutputPort("y", 7, self._calc)

    def _calc(self, context, output):
        time.sleep(self._delay)
        output.SetFromVector(self.get_input_port().Eval(context))


def _run(script, controller, config):
    builder = DiagramBuilder()
    station = add_fri_station(builder, config)
    system = builder.AddSystem(controller)
    builder.Connect(station.GetOutputPort("position_measured"), system.get_input_port())
    builder.Connect(system.get_output_port(), station.GetInputPort("torque_commanded"))
    diagram = builder.Build()
    robot = LockStepRobot(station, script).start()
    simulator = Simulator(diagram)
    try:
        simulator.Initialize()
        k = 0
        while robot.thread.is_alive() and k < 10_000:
            k += 1
            simulator.AdvanceTo(k * 0.001)
        simulator.AdvanceTo((k + 1) * 0.001)
        robot.join()
        final = outputs(station, simulator)
    finally:
        station.close(fade_out=False)
    return robot.replies, final


def _config(**kw):
    fields = dict(port=0, await_command=10.0, receive_timeout=0.5, startup_timeout=3.0, torque_ramp_time=0.0,
                  max_torque_step=100.0)  # lockstep peer: each reply waits for its command
    fields.update(kw)
    return FriConfig(**fields)


def test_each_reply_carries_the_torque_computed_from_its_own_message():
    positions = [np.full(7, 0.001 * k) for k in range(12)]  # 1 rad/s: plausible
    script = [(mon(k, S.COMMANDING_ACTIVE, q=positions[k]), True) for k in range(12)]
    replies, final = _run(script, Gain(10.0, 7), _config())
    answered = [r for r in replies if r is not None]
    assert [r.reflected_sequence_counter for r in answered] == list(range(12))
    for reply in answered:
        np.testing.assert_allclose(reply.joint_torque, 10.0 * positions[reply.reflected_sequence_counter],
                                   rtol=1e-12, atol=1e-12)
    assert final["status"]["sent"] == 12


def test_the_watchdog_counts_replies_later_than_one_period():
    assert FRI_STATUS_FIELDS[-1] == "overruns"
    script = [(mon(k, S.COMMANDING_ACTIVE), True) for k in range(8)]
    replies, final = _run(script, _SlowPassThrough(0.003), _config())
    assert sum(r is not None for r in replies) == 8
    # Every reply waited for the 3 ms controller; each is an overrun.
    assert final["status"]["overruns"] == 8 and final["status"]["sent"] == 8


def test_the_reply_book_judges_each_message_from_when_it_was_sent():
    book = ReplyBook(deadline=1.0)
    book.sent(0, 10.0, True)
    book.on_wire(0, 10.0)
    book.sent(1, 11.0, True)
    assert book.judge(10.5) == []            # deadline of 0 not passed, no reply: wait
    assert book.replied(0, 10.8) and not book.replied(0, 10.9)  # only the first reply counts
    assert book.judge(10.9) == [True]        # answered in time: judged at once
    book.sent(2, 14.5, True)                 # sent late (the robot's loop stalled): its own deadline
    assert book.judge(12.5) == [False]       # 1 never answered by 12.0
    assert book.replied(2, 15.4)
    assert book.judge(15.5) == [True]
    assert book.replied(1, 13.0)             # a late reply: its latency counts, its verdict stays
    np.testing.assert_allclose(book.latencies, [0.8, 0.9, 2.0])
    # Receive multiplier 2: the reply to 3 covers 4.
    book = ReplyBook(deadline=1.0, multiplier=2)
    book.sent(3, 0.0, True)
    book.sent(4, 1.0, True)
    book.replied(3, 0.5)
    assert book.judge(2.5) == [True, True]
    # Lockstep: everything sent so far, answered or not, at once.
    book.sent(5, 3.0, True)
    book.sent(6, 3.0, True)
    assert book.judge(3.0, wait=False) == [False, False]


def test_the_reply_book_forgets_old_messages():
    book = ReplyBook(deadline=1.0, keep=8)
    for k in range(100):
        book.sent(k, float(k), False)
        book.replied(k, k + 0.1)
        assert book.judge(k + 0.2) == [True]
    assert len(book.sent_at) == 8 and len(book.arrival) == 8


def test_a_realtime_priority_out_of_range_is_one_clear_error():
    with pytest.raises(RealtimeError, match="^SCHED_FIFO priority must be 1 to 99, got 120$"):
        use_realtime(120)


def test_the_fri_station_is_the_first_system_so_its_reply_precedes_the_loggers():
    from pathlib import Path

    from drake_energy_ctrl.wiring.builder import build_diagram
    from drake_energy_ctrl.config import Fri, load_scenario

    scenario = load_scenario(Path(__file__).resolve().parents[1] / "diagrams/scenario1_multi_wall.yaml")
    scenario.robot = Fri(port=0)
    built = build_diagram(scenario)
    try:
        systems = built.diagram.GetSystems()
        assert systems[0] is built.station and built.loggers  # Drake publishes in this order
    finally:
        built.station.close(fade_out=False)
