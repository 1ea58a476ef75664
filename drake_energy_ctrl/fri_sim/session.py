"""One fri-sim session's tick, in pieces both of its loops run: verdicts and quality, physics, session rules, the message.

:class:`RobotSession` is a mixin of ``fri_sim/robot.py``'s ``FriRobotSimulator``;
the Python loop (``FriRobotSimulator.run``, ``fri_sim/robot.py``) and the
compiled-clock loop (``fri_sim/clocked.py``) differ only in how a tick is
timed and how its datagrams move.  A tick of either, for message k at session
time k h:

1. :meth:`~RobotSession._judge`: the on-time verdicts of the messages whose
   reply deadline has passed, and the connection quality from them;
2. :meth:`~RobotSession._physics`: if COMMANDING_ACTIVE, the plant advanced by
   one step per tick since the last message, with the newest valid torque
   (in position mode the joint controller's, every step);
3. :meth:`~RobotSession._session_rules`: the session state machine (the rules
   of the ``fri_sim/robot.py`` docstring: MONITORING_WAIT -> MONITORING_READY
   -> COMMANDING_WAIT -> COMMANDING_ACTIVE, and the aborts);
4. :meth:`~RobotSession._monitoring`: monitoring message k and its datagram
   (the Python codec's bytes), with the state it was sent in and the recorded
   trajectory;

and for each reply that reaches the robot, :meth:`~RobotSession._take_reply`
(checked by ``fri_sim/link.py``'s ``_handle_datagram``; the newest valid one
sets the torque, the commanded position and the reflected counter).  The
session's running state is one :class:`TickState`.
"""

import collections
import dataclasses
import logging
import math
import time
from typing import Optional

import numpy as np

from drake_energy_ctrl.stations.fri.codec import (
    NUM_JOINTS,
    ClientCommandMode,
    ConnectionQuality,
    ControlMode,
    DriveState,
    MonitoringMessage,
    OperationMode,
    OverlayType,
    SafetyState,
    SessionState,
)
from drake_energy_ctrl.fri_sim.config import MEASURED_TORQUE_SIGN

_log = logging.getLogger("drake_energy_ctrl.fri_sim.robot")

#: How many of the newest messages' session states are kept to judge late replies by (2 s at 1 kHz).
SENT_STATES_KEPT = 2000


@dataclasses.dataclass
class TickState:
    """What a session carries from tick to tick."""

    window: collections.deque  # 1 on time / 0 missed, last quality_window cycles
    state: SessionState = SessionState.MONITORING_WAIT
    state_since: float = 0.0  # session time of the last state change
    quality_good_since: Optional[float] = None  # session time quality became >= GOOD
    quality: ConnectionQuality = ConnectionQuality.POOR
    aborted: bool = False
    first_active_time: Optional[float] = None
    torque: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(NUM_JOINTS))  # last valid torque, N m
    q_cmd: Optional[np.ndarray] = None  # last commanded joint position, rad
    last_valid_reply: Optional[float] = None  # time of the last valid reply: wall, or robot time in lockstep
    q_hold: Optional[np.ndarray] = None  # interpolator hold position while commanding
    plant_time: float = 0.0
    client_seq: int = 0  # client's last command counter (reflected)
    newest_reply_seq: int = -1
    wait_valid: int = 0  # valid replies in a row in COMMANDING_WAIT
    last_sent: Optional[int] = None  # tick of the last monitoring message sent


class RobotSession:
    """The tick's pieces (needs the arm, the link and the quality mixins, ``config``, ``stats``, ``_book``)."""

    def _begin_session(self) -> TickState:
        self._sent_states = {}  # sequence counter -> the session state the message was sent in
        self._arrived_upto = -1  # lockstep: newest message a reply (off the socket) reflects
        self._lateness: list = []  # per tick: send time - its scheduled time, s
        self._cpu0 = time.process_time()
        s = TickState(window=collections.deque(maxlen=self.config.quality_window))
        self.stats.transitions.append((0.0, int(s.state)))
        return s

    def _set_state(self, s: TickState, new: SessionState, session_time: float) -> None:
        if new != s.state:
            _log.info("fri-sim: %s -> %s at %.3f s", s.state.name, new.name, session_time)
            s.state, s.state_since = new, session_time
            s.wait_valid = 0
            self.stats.transitions.append((session_time, int(new)))

    def _over(self, s: TickState, session_time: float) -> bool:
        """Has the session reached ``duration`` or ``active_duration`` at ``session_time``?"""
        c = self.config
        if c.duration > 0 and session_time >= c.duration:
            return True
        return (
            c.active_duration > 0
            and s.first_active_time is not None
            and (session_time - s.first_active_time >= c.active_duration)
        )

    def _judge(self, s: TickState, now: float, wait: bool = True) -> ConnectionQuality:
        """The verdicts due at ``now`` (``wait=False``, lockstep: all so far) and the quality they give."""
        stats = self.stats
        for on_time in self._book.judge(now, wait=wait):
            s.window.append(1 if on_time else 0)
            if on_time:
                stats.on_time += 1
            else:
                stats.missed += 1
        s.quality = self._quality(s.window)
        return s.quality

    def _physics(self, s: TickState, k: int) -> None:
        """If COMMANDING_ACTIVE: one plant step per tick since the last message sent, up to tick ``k``."""
        if s.state != SessionState.COMMANDING_ACTIVE:
            return
        h = self._h
        steps = k - s.last_sent if s.last_sent is not None else 1
        if self._position_mode:
            for _ in range(steps):  # the joint controller runs every plant step
                s.torque = self._joint_control.torque(self._q_cmd_applied)
                self._apply(s.torque)
                s.plant_time += h
                self._simulator.AdvanceTo(s.plant_time)
        else:
            self._apply(s.torque)
            s.plant_time += steps * h
            self._simulator.AdvanceTo(s.plant_time)
        self.stats.active_cycles += steps

    def _session_rules(self, s: TickState, session_time: float, now: float) -> None:
        """The session state machine at ``session_time`` (``now``: the wall clock the silence is counted on)."""
        c, stats, quality = self.config, self.stats, s.quality
        if quality >= ConnectionQuality.GOOD:
            if s.quality_good_since is None:
                s.quality_good_since = session_time
        else:
            s.quality_good_since = None
        if s.state == SessionState.COMMANDING_ACTIVE:
            # Lockstep counts the silence in robot time (ticks without a
            # valid reply), so a stalled machine cannot make it abort.
            clock, limit = (session_time, c.command_timeout) if c.lockstep else (now, c.command_timeout * c.time_scale)
            silent = clock - s.last_valid_reply if s.last_valid_reply is not None else math.inf
            if quality == ConnectionQuality.POOR or silent > limit + 1e-9:
                stats.aborts += 1
                s.aborted = True
                _log.warning(
                    "fri-sim: abort at %.3f s (quality %s, no valid reply for %.1f ms): brakes, hold position",
                    session_time,
                    quality.name,
                    1e3 * silent,
                )
                # Brakes: freeze the arm where it is.
                self._plant.SetVelocities(self._plant_context, self._station.iiwa, np.zeros(NUM_JOINTS))
                s.torque = np.zeros(NUM_JOINTS)
                self._set_state(s, SessionState.MONITORING_WAIT, session_time)
        elif s.state == SessionState.COMMANDING_WAIT:
            if quality < ConnectionQuality.GOOD:
                # The overlay does not start either: a refused start, as below (not retried
                # unless restart_after says so, as the app's motion ends with an error).
                stats.aborts += 1
                s.aborted = True
                _log.warning("fri-sim: connection quality %s in COMMANDING_WAIT: back to MONITORING_WAIT", quality.name)
                self._set_state(s, SessionState.MONITORING_WAIT, session_time)
            elif s.wait_valid == 0 and session_time - s.state_since > c.command_timeout + c.wait_duration:
                # No valid command (jointPosition and jointTorque) in time:
                # the overlay does not start, the app's motion ends with an error.
                stats.aborts += 1
                s.aborted = True
                _log.warning(
                    "fri-sim: no valid reply in COMMANDING_WAIT for %.0f ms: back to MONITORING_WAIT",
                    1e3 * (session_time - s.state_since),
                )
                self._set_state(s, SessionState.MONITORING_WAIT, session_time)
            elif s.wait_valid > 0 and session_time - s.state_since >= c.wait_duration - 1e-9:
                self._set_state(s, SessionState.COMMANDING_ACTIVE, session_time)
                s.last_valid_reply = session_time if c.lockstep else now
                if s.first_active_time is None:
                    s.first_active_time = session_time
        elif s.state in (SessionState.MONITORING_WAIT, SessionState.MONITORING_READY):
            if quality >= ConnectionQuality.GOOD:
                self._set_state(s, SessionState.MONITORING_READY, session_time)
                may_start = not s.aborted or c.restart_after >= 0
                delay = c.restart_after if s.aborted else c.command_delay
                if may_start and session_time - max(s.state_since, s.quality_good_since) >= delay - 1e-9:
                    self._set_state(s, SessionState.COMMANDING_WAIT, session_time)
                    s.q_hold, _, _ = self._measure()
                    self._q_cmd_applied = s.q_hold.copy() if self._position_mode else None
                    s.torque = np.zeros(NUM_JOINTS)
                    s.aborted = False
            else:
                self._set_state(s, SessionState.MONITORING_WAIT, session_time)

    def _monitoring(self, s: TickState, k: int, unix0: float) -> tuple:
        """(message, datagram) of monitoring message ``k``, recorded (``unix0``: the robot clock's Unix time at k=0)."""
        c, h, state = self.config, self._h, s.state
        if state != SessionState.COMMANDING_ACTIVE:
            # Held still: the drives hold gravity only.
            self._apply(np.zeros(NUM_JOINTS))
        q, tau_meas, tau_ext = self._measure()
        if s.q_cmd is None:
            s.q_cmd = q.copy()
        commanding = state in (SessionState.COMMANDING_WAIT, SessionState.COMMANDING_ACTIVE)
        robot_time = unix0 + k * h
        sec = int(robot_time)
        message = MonitoringMessage(
            sequence_counter=k,
            reflected_sequence_counter=s.client_seq,
            session_state=state,
            quality=s.quality,
            send_period_ms=int(round(h * 1000)),
            receive_multiplier=c.receive_multiplier,
            number_of_joints=NUM_JOINTS,
            safety_state=SafetyState.NORMAL_OPERATION,
            drive_states=(DriveState.ACTIVE,) * NUM_JOINTS,
            operation_mode=OperationMode.AUTOMATIC_MODE,
            control_mode=(
                ControlMode.POSITION_CONTROLMODE if self._position_mode else ControlMode.JOINT_IMPEDANCE_CONTROLMODE
            ),
            measured_joint_position=q,
            measured_torque=MEASURED_TORQUE_SIGN * tau_meas,
            commanded_joint_position=s.q_cmd,
            commanded_torque=s.torque,
            external_torque=tau_ext,
            timestamp=(sec, min(int(round((robot_time - sec) * 1e9)), 999_999_999)),
            ipo_joint_position=s.q_hold if commanding else None,
            client_command_mode=(ClientCommandMode.POSITION if self._position_mode else ClientCommandMode.TORQUE)
            if commanding
            else None,
            overlay_type=OverlayType.JOINT if commanding else None,
            tracking_performance=(1.0 if state == SessionState.COMMANDING_ACTIVE else 0.0) if commanding else None,
        )
        datagram = self._codec.encode_monitoring(message)
        self._sent_states[k] = state  # a reply is judged by the state of the message it answers
        self._sent_states.pop(k - SENT_STATES_KEPT, None)
        self._record_t.append(s.plant_time)
        self._record_q.append(q)
        self._record_state.append(int(state))
        self._record_torque.append(s.torque.copy())
        return message, datagram

    def _sent(self, s: TickState, k: int, when: float, state: SessionState) -> None:
        """Monitoring message ``k`` (sent in ``state``) left at ``when``: its reply deadline runs from there."""
        active = state == SessionState.COMMANDING_ACTIVE
        self._book.sent(k, when, active)
        s.last_sent = k
        self.stats.sent += 1
        self.stats.sent_active += active

    def _take_reply(self, s: TickState, data: bytes, arrival: float, now: float, session_time: float) -> None:
        """One reply that reached the robot at ``arrival``; a valid one newer than all before it takes effect."""
        command = self._handle_datagram(data, arrival, s.state)
        if s.state == SessionState.COMMANDING_WAIT:
            s.wait_valid = s.wait_valid + 1 if command is not None else 0
        if command is None or command.reflected_sequence_counter < s.newest_reply_seq:
            return
        s.newest_reply_seq = command.reflected_sequence_counter
        s.client_seq = command.sequence_counter
        s.last_valid_reply = session_time if self.config.lockstep else now
        if command.joint_position is not None:
            s.q_cmd = command.joint_position
        if s.state == SessionState.COMMANDING_ACTIVE and command.joint_torque is not None:
            s.torque = command.joint_torque

    def _close_session(self, s: TickState, k: int, send) -> None:
        """End the session at tick ``k``: a few IDLE messages through ``send(bytes)``, as the controller does."""
        for i in range(self.config.idle_messages):
            idle = MonitoringMessage(
                sequence_counter=k + i,
                reflected_sequence_counter=s.client_seq,
                session_state=SessionState.IDLE,
                quality=ConnectionQuality.POOR,
            )
            send(self._codec.encode_monitoring(idle))
        self._set_state(s, SessionState.IDLE, k * self._h)
        stats = self.stats
        stats.cpu_s = time.process_time() - self._cpu0
        lateness = np.array(self._lateness)
        if lateness.size:
            stats.send_lateness_p50 = float(np.percentile(lateness, 50))
            stats.send_lateness_p99 = float(np.percentile(lateness, 99))
            stats.send_lateness_max = float(lateness.max())
        self._finish_stats(s.state)
