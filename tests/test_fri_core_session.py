"""The compiled core's per-message logic (checks and reply-side safety), one datagram at a time.

No socket and no thread: every test feeds datagrams made by the Python codec
into :class:`FriSession` and reads the replies back with the Python codec, so
the results are exact and independent of the machine's load.
"""

import numpy as np
import pytest

from drake_energy_ctrl.stations.fri.codec import MonitoringMessage, make_codec
from drake_energy_ctrl.stations.fri.config import FriConfig
from drake_energy_ctrl.stations.fri.core import IMPLAUSIBLE, REANCHORED, USED, FriSession

Q0 = np.array([0.0, 0.5, 0.0, -1.0, 0.0, 1.0, 0.0])


class Robot:
    """Makes the robot's monitoring datagrams, 1 ms apart, and decodes the replies."""

    def __init__(self, protocol="fri1", period_ms=1):
        self.codec = make_codec(protocol)
        self.seq = 0
        self.period_ms = period_ms
        self.q = Q0.copy()

    def message(self, state=4, quality=3, seq=None, q=None, t=None, **kw):
        seq = self.seq if seq is None else seq
        t = seq * self.period_ms if t is None else t  # ms since the start
        m = MonitoringMessage(sequence_counter=seq, session_state=state, quality=quality,
                              send_period_ms=self.period_ms, measured_joint_position=self.q if q is None else q,
                              ipo_joint_position=Q0 if state >= 3 else None,
                              timestamp=(1000 + t // 1000, (t % 1000) * 1_000_000), **kw)
        self.seq = seq + 1
        return self.codec.encode_monitoring(m)

    def reply(self, datagram):
        return self.codec.decode_command(datagram) if datagram else None


def session(**overrides):
    config = FriConfig(port=0, **overrides)
    return FriSession(config), config


def run_active(s, robot, n, torque, stamp_of=lambda k: None):
    """n COMMANDING_ACTIVE cycles; the command stamped with stamp_of(k) (None: fresh, the message's time)."""
    sent = []
    for k in range(n):
        stamp = stamp_of(k)
        reply, record, snap = s.handle(robot.message(), torque=torque,
                                       stamp=(robot.seq - 1) * 1e-3 if stamp is None else stamp)
        sent.append(robot.reply(reply).joint_torque if reply else None)
    return sent if any(t is None for t in sent) else np.array(sent)


def test_clamp_rate_limit_and_gate():
    s, config = session(torque_ramp_time=0.05, max_torque_step=2.0)
    robot = Robot()
    sent = run_active(s, robot, 200, torque=[1000.0, -1000.0, 5.0, 0.0, 0.0, 0.0, 0.0])
    steps = np.abs(np.diff(np.vstack([np.zeros(7), sent]), axis=0))
    assert steps.max() <= config.max_torque_step + 1e-12
    np.testing.assert_allclose(sent[-1, :2], [176.0, -176.0])  # clamped to max_torque, reached
    np.testing.assert_allclose(sent[-1, 2], 5.0)
    # the gate: 1 ms / 50 ms per cycle, so joint 3 gets 5 N m * k / 50 for the first cycles
    np.testing.assert_allclose(sent[:10, 2], 5.0 * np.arange(1, 11) / 50.0)


def test_stale_command_fades_to_zero_and_is_counted():
    s, config = session(max_command_age=0.01, fade_time=0.02, torque_ramp_time=0.0)
    robot = Robot()
    fresh = run_active(s, robot, 20, torque=[1.0] * 7)
    np.testing.assert_allclose(fresh[-1], 1.0)
    # the diagram stalls: its last command is from robot time 0.019 s
    held = run_active(s, robot, 60, torque=[1.0] * 7, stamp_of=lambda k: 0.019)
    ages = (np.arange(20, 80) - 19) * 1e-3
    stale = ages > 0.01 + 1e-9
    assert np.all(held[~stale] == 1.0)                     # held while young enough
    first = int(np.argmax(stale))
    np.testing.assert_allclose(held[first:first + 20, 0], 1.0 - np.arange(1, 21) / 20.0, atol=1e-12)
    assert np.all(held[first + 20:] == 0.0)                 # faded out, stays at zero
    counters = s.counters()
    assert counters["stale_events"] == 1
    assert counters["stale_cycles"] == int(stale.sum())
    back = run_active(s, robot, 5, torque=[1.0] * 7)        # fresh again: back (ramp 0: at once)
    np.testing.assert_allclose(back[-1], 1.0)


def test_fade_out_at_the_end():
    s, config = session(fade_out_cycles=10, torque_ramp_time=0.0)
    robot = Robot()
    run_active(s, robot, 10, torque=[3.0] * 7)
    s.request_fade_out()
    assert not s.fade_out_done
    fade = run_active(s, robot, 12, torque=[3.0] * 7)
    np.testing.assert_allclose([t[0] for t in fade[:10]], 3.0 * (1.0 - np.arange(1, 11) / 10.0), atol=1e-12)
    assert fade[10:] == [None, None]  # faded out: the client is gone, nothing more is sent
    assert s.fade_out_done


def test_sequence_duplicates_reordered_and_gaps():
    s, _ = session()
    robot = Robot()
    for _ in range(3):
        s.handle(robot.message())
    reply, record, _ = s.handle(robot.message(seq=2))          # the last one again
    assert reply == b"" and s.counters()["stale"] == 1
    reply, record, _ = s.handle(robot.message(seq=1))          # an older one, time stamp too
    assert reply == b"" and s.counters()["stale"] == 2
    robot.seq = 10                                              # messages 3..9 lost
    reply, record, _ = s.handle(robot.message())
    assert reply and record["disposition"] == USED
    assert s.counters()["lost"] == 7
    reply, record, _ = s.handle(robot.message(seq=5))          # one of them after all: reordered
    assert reply == b"" and s.counters()["reordered"] == 1 and s.counters()["lost"] == 6
    reply, record, _ = s.handle(robot.message(seq=1, t=11))    # older counter, later time stamp
    assert reply == b"" and record["disposition"] == IMPLAUSIBLE


def test_implausible_jump_reanchors():
    s, config = session(reanchor_cycles=3, torque_ramp_time=0.0)
    robot = Robot()
    run_active(s, robot, 5, torque=[1.0] * 7)
    robot.q = Q0 + np.array([0.0, 0.0, 0.0, 0.3, 0.0, 0.0, 0.0])  # a jump no joint can make in 1 ms
    dispositions, replies = [], []
    for _ in range(5):
        reply, record, snap = s.handle(robot.message(), torque=[1.0] * 7, stamp=(robot.seq - 1) * 1e-3)
        dispositions.append(record["disposition"])
        replies.append(reply)
    assert dispositions == [IMPLAUSIBLE, IMPLAUSIBLE, REANCHORED, USED, USED]
    assert s.counters()["implausible"] == 2 and s.counters()["reanchors"] == 1
    assert replies[0] == b"" and replies[1] == b""                 # not answered
    assert robot.reply(replies[2]).reflected_sequence_counter == 7  # answered again once re-anchored


def test_foreign_sender_dropped_and_counted():
    s, _ = session()
    robot = Robot()
    reply, record, snap = s.handle(robot.message(), from_robot=False)
    assert reply == b"" and snap is None
    assert s.counters()["foreign"] == 1 and s.counters()["used"] == 0


def test_receive_multiplier_answers_every_nth():
    s, _ = session()
    robot = Robot()
    answered = [bool(s.handle(robot.message(receive_multiplier=2))[0]) for _ in range(10)]
    assert answered == [False, True] * 5


@pytest.mark.parametrize("protocol", ["fri1", "fri2.5", "fri2.7"])
def test_what_each_state_is_answered_with(protocol):
    s, _ = session(protocol=protocol)
    robot = Robot(protocol)
    assert s.handle(robot.message(state=0))[0] == b""            # IDLE: nothing
    monitoring = robot.reply(s.handle(robot.message(state=2, commanded_joint_position=(
        Q0 + 0.1 if protocol == "fri1" else None)))[0])
    if protocol == "fri1":
        np.testing.assert_allclose(monitoring.joint_position, Q0 + 0.1)
    else:
        assert monitoring.joint_position is None and monitoring.joint_torque is None
    wait = robot.reply(s.handle(robot.message(state=3), torque=[9.0] * 7)[0])
    np.testing.assert_array_equal(wait.joint_torque, np.zeros(7))
    np.testing.assert_array_equal(wait.joint_position, Q0)         # the interpolator's position


def test_non_finite_command_closes_the_gate():
    s, _ = session(torque_ramp_time=0.01)
    robot = Robot()
    run_active(s, robot, 20, torque=[1.0] * 7)
    sent = run_active(s, robot, 12, torque=[np.nan] + [1.0] * 6)
    assert s.counters()["bad_command"] == 12
    np.testing.assert_allclose(sent[:10, 1], 1.0 - np.arange(1, 11) / 10.0, atol=1e-12)
    assert np.all(np.isfinite(sent))


def test_wait_after_active_steps_down_within_the_rate_limit():
    """A COMMANDING_WAIT message right after ACTIVE (found by the fuzz driver): zero torque, rate-limited."""
    s, config = session(torque_ramp_time=0.0, max_torque_step=2.0)
    robot = Robot()
    run_active(s, robot, 10, torque=[10.0] * 7)
    wait = [robot.reply(s.handle(robot.message(state=3), torque=[10.0] * 7)[0]).joint_torque[0] for _ in range(6)]
    assert wait == [8.0, 6.0, 4.0, 2.0, 0.0, 0.0]
