"""Robot-side FRI simulator: plays the KUKA Sunrise controller for an FRI client.

Run it as ``drake-energy-ctrl fri-sim ...`` or ``python -m
drake_energy_ctrl.fri_sim ...`` (``--help`` lists the options; ``fri_sim/cli.py``).  It

- runs the project's iiwa 7 MultibodyPlant (the simulated station of
  :mod:`drake_energy_ctrl.stations.sim_station`: gravity compensation added by
  the "drives", total motor torque clamped to the effort limits, i.e. KUKA
  torque mode with joint-impedance stiffness and damping 0, as Drake's
  ``DrakeFRITorqueOnlyDriver`` app) in real time, one plant step per send period;
- sends a monitoring message every send period (paced by the wall clock: it
  *is* the clock of the loop) to the client's address;
- walks the session states MONITORING_WAIT -> MONITORING_READY ->
  COMMANDING_WAIT -> COMMANDING_ACTIVE, reporting a connection quality computed
  from the client's replies; it enters COMMANDING_ACTIVE only after
  ``wait_duration`` in COMMANDING_WAIT and a valid reply (jointPosition and
  jointTorque) to the last message before it, and goes back to
  MONITORING_WAIT (counted as an abort) when no valid reply came for
  ``command_timeout`` beyond ``wait_duration``;
- with ``receive_multiplier`` N expects a reply to every N-th message only, as
  the FRI specification says (a message counts as answered when one of the
  last N up to it was);
- applies the torque of the last valid reply while COMMANDING_ACTIVE, and holds
  the robot still (brakes: position frozen, velocity zero) in every other state;
- drops to that safe state when replies are late or missing, like a real
  controller: COMMANDING_ACTIVE -> MONITORING_WAIT ("abort"), and commands
  again only if ``--restart-after`` allows it;
- injects faults on the link (see :mod:`drake_energy_ctrl.fri_sim.faults`).

The real controller's quality thresholds are not published; the ones here are this simulator's own and documented on
:class:`RobotSimConfig`.

Loop, tick k at wall time T0 + k h s (h = send period, s = ``time_scale``, 1
for real time):

1. If COMMANDING_ACTIVE: advance the plant by h with the torque of the newest
   valid reply (normally the answer to message k-1, computed from the state of
   tick k-1: the same zero-order hold as the pure simulation).
2. Update quality and session state from the replies to messages up to k-1.
3. Send monitoring message k (through the fault injector).
4. Until T0 + (k+1) h s: receive and check replies, release delayed datagrams.

The robot keeps its own clock: when this loop is late for tick k (the
machine held it up) the tick goes out at once, late (more than one period
late counts as a stall, ``stats.stalls``), and the wall-clock schedule moves
with it, so the next tick follows one period later instead of in a burst;
only a stall longer than ``max_catch_up`` ticks skips the ticks that are gone
(``stats.overruns``; the counter and time stamps jump as a robot's that lost
cycles).  A reply counts as on time when it arrived (the
kernel's receive time stamp, ``fri/udp.py``) within one tick of its message
leaving, judged once that deadline has passed (``fri_sim/replies.py``), so
neither a late look by this loop nor a late send by it is held against the
client.  The session's long-lived objects are frozen out of the garbage
collector's reach (``gc.freeze``) before the loop starts.

The loop is here; its parts are mixins beside it: the plant (``fri_sim/arm.py``),
the socket and the checks of the replies (``fri_sim/link.py``), the connection
quality and the reply statistics (``fri_sim/quality.py``).
"""

import collections
import dataclasses
import gc
import logging
import math
import select
import threading
import time
from typing import Optional

import numpy as np

from drake_energy_ctrl.stations.fri.codec import (
    COMMAND_MESSAGE_ID,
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
    make_codec,
)
from drake_energy_ctrl.fri_sim.config import MEASURED_TORQUE_SIGN, RobotSimConfig, RobotSimStats  # noqa: F401
from drake_energy_ctrl.fri_sim.arm import SimulatedArm
from drake_energy_ctrl.fri_sim.faults import FaultConfig, FaultInjector
from drake_energy_ctrl.fri_sim.joint_control import COMMAND_MODES
from drake_energy_ctrl.fri_sim.link import RobotLink
from drake_energy_ctrl.fri_sim.quality import ReplyQuality
from drake_energy_ctrl.fri_sim.replies import ReplyBook

_log = logging.getLogger(__name__)


#: How many of the newest messages' session states are kept to judge late replies by (2 s at 1 kHz).
_SENT_STATES_KEPT = 2000


class FriRobotSimulator(SimulatedArm, RobotLink, ReplyQuality):
    """The simulated KUKA controller; see the module docstring.

    Create it (binds its socket), then :meth:`run` it (blocking; in a thread
    is fine) and :meth:`close` it.  :meth:`stop` ends a run from another
    thread.  ``positions()``/``states()`` give the recorded trajectory.
    """

    def __init__(self, config: Optional[RobotSimConfig] = None, faults: Optional[FaultConfig] = None):
        self.config = config if config is not None else RobotSimConfig()
        c = self.config
        if not 0.001 - 1e-12 <= c.send_period <= 0.1 + 1e-12:
            raise ValueError(f"send_period must be 1 to 100 ms, got {c.send_period} s")
        if not 1.0 <= c.time_scale <= 100.0:
            raise ValueError(f"time_scale must be 1 (real time) to 100, got {c.time_scale}")
        if c.client_command_mode not in COMMAND_MODES:
            raise ValueError(
                f"client_command_mode must be one of {', '.join(COMMAND_MODES)}, got {c.client_command_mode!r}"
            )
        self._h = float(c.send_period)
        self._codec = make_codec(c.protocol)
        self._faults = FaultInjector(faults)
        q0 = np.asarray(c.q0, dtype=float).reshape(-1)
        if q0.shape != (NUM_JOINTS,):
            raise ValueError(f"q0 must have {NUM_JOINTS} values, got {q0.size}")

        self._build_arm(q0)  # the plant (Drake is imported here, so `--help` is fast)
        self._open_link()

        self._stop = threading.Event()
        self.stats = RobotSimStats()
        hw = self._h * c.time_scale
        # The client answers every N-th message (receive multiplier N), so a
        # reply is due within N periods, as the KUKA controller allows.
        self._book = ReplyBook(hw * max(1, int(c.receive_multiplier)), c.receive_multiplier, keep=2 * c.quality_window)
        self._record_t: list = []
        self._record_q: list = []
        self._record_state: list = []
        self._record_torque: list = []
        self._sent_states: dict = {}  # sequence counter -> session state it was sent in (see ``run``)

    # ------------------------------------------------------------------ API
    @property
    def peer(self):
        """``(host, port)`` the client's replies come from; None before the first one."""
        return self._peer

    @property
    def address(self):
        """(host, port) the simulator sends from."""
        return self._sock.getsockname()

    @property
    def station(self):
        """The simulated station holding the plant (for tests)."""
        return self._station

    def stop(self) -> None:
        """Ask a running :meth:`run` to close the session and return."""
        self._stop.set()

    def close(self) -> None:
        """Close the socket (idempotent)."""
        try:
            self._sock.close()
        except OSError:
            pass

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def recorded(self):
        """(t (s, plant time), q (N x 7, rad), state (N,), torque (N x 7, N m)) per tick."""
        return (
            np.array(self._record_t),
            np.array(self._record_q).reshape(-1, NUM_JOINTS),
            np.array(self._record_state),
            np.array(self._record_torque).reshape(-1, NUM_JOINTS),
        )

    # ------------------------------------------------------------------ main loop
    def run(self) -> RobotSimStats:
        """Run one FRI session until ``duration``/``active_duration`` or :meth:`stop`."""
        c, h, stats, faults, book = self.config, self._h, self.stats, self._faults, self._book
        plant, plant_context, iiwa = self._plant, self._plant_context, self._station.iiwa
        window = collections.deque(maxlen=c.quality_window)  # 1 on time / 0 missed, last cycles
        state = SessionState.MONITORING_WAIT
        stats.transitions.append((0.0, int(state)))
        state_since = 0.0  # session time of the last state change
        quality_good_since = None  # session time quality became >= GOOD
        aborted = False
        first_active_time = None
        torque = np.zeros(NUM_JOINTS)  # last valid commanded torque, N m
        q_cmd = None  # last commanded joint position, rad
        last_valid_reply = None  # time of the last valid reply: wall, or robot time in lockstep
        q_hold = None  # interpolator hold position while commanding
        plant_time = 0.0
        client_seq = 0  # client's last command counter (reflected)
        newest_reply_seq = -1
        wait_valid = 0  # valid replies in a row in COMMANDING_WAIT
        n_mult = max(1, int(c.receive_multiplier))
        delivered_max = -1  # newest monitoring message put on the wire
        self._arrived_upto = -1  # lockstep: newest message a reply (off the socket) reflects
        self._sent_states = {}  # sequence counter -> the session state the message was sent in

        send_period_ms = int(round(h * 1000))
        hw = h * c.time_scale  # wall-clock time per tick, s

        def set_state(new, session_time):
            nonlocal state, state_since, wait_valid
            if new != state:
                _log.info("fri-sim: %s -> %s at %.3f s", state.name, new.name, session_time)
                state, state_since = new, session_time
                wait_valid = 0
                stats.transitions.append((session_time, int(new)))

        # What the session built so far is long-lived: keep the cyclic garbage
        # collector from walking it during the loop (its pauses are ms long).
        gc.freeze()
        T0 = time.perf_counter()
        unix0 = time.time()
        k = 0
        last_sent = None  # tick of the last monitoring message
        while not self._stop.is_set():
            now = time.perf_counter()
            if c.lockstep:
                T0 = max(T0, now - k * hw)  # the tick starts when the last one ended: none is ever skipped
            lag = now - (T0 + k * hw)
            if lag > 0.5 * hw:
                # This loop itself is late (machine load): the robot keeps its
                # own clock (counter, time stamps, plant: one period per tick),
                # so tick k goes out now, late, and the schedule moves with it:
                # the next tick follows one period later, not in a burst the
                # client could only answer in part.  Only a stall longer than
                # max_catch_up ticks skips the ticks that are gone (counter
                # gaps; the plant still advances through them).
                stats.stalls += lag > hw
                behind = int(lag / hw)
                if behind > c.max_catch_up:
                    stats.overruns += behind
                    k += behind
                else:
                    T0 += lag
            session_time = k * h
            if c.duration > 0 and session_time >= c.duration:
                break
            if (
                c.active_duration > 0
                and first_active_time is not None
                and session_time - first_active_time >= c.active_duration
            ):
                break

            # -- on-time verdicts of the messages whose reply deadline has passed
            # (lockstep: the last one, whose reply this tick waited for)
            for on_time in book.judge(now, wait=not c.lockstep):
                window.append(1 if on_time else 0)
                if on_time:
                    stats.on_time += 1
                else:
                    stats.missed += 1
            quality = self._quality(window)

            # -- 1. physics: one plant step per tick since the last one
            if state == SessionState.COMMANDING_ACTIVE:
                steps = k - last_sent if last_sent is not None else 1
                if self._position_mode:
                    for _ in range(steps):  # the joint controller runs every plant step
                        torque = self._joint_control.torque(self._q_cmd_applied)
                        self._apply(torque)
                        plant_time += h
                        self._simulator.AdvanceTo(plant_time)
                else:
                    self._apply(torque)
                    plant_time += steps * h
                    self._simulator.AdvanceTo(plant_time)
                stats.active_cycles += steps

            # -- 2. session state machine
            if quality >= ConnectionQuality.GOOD:
                if quality_good_since is None:
                    quality_good_since = session_time
            else:
                quality_good_since = None
            if state == SessionState.COMMANDING_ACTIVE:
                # Lockstep counts the silence in robot time (ticks without a
                # valid reply), so a stalled machine cannot make it abort.
                clock, limit = (
                    (session_time, c.command_timeout) if c.lockstep else (now, c.command_timeout * c.time_scale)
                )
                silent = clock - last_valid_reply if last_valid_reply is not None else math.inf
                if quality == ConnectionQuality.POOR or silent > limit + 1e-9:
                    stats.aborts += 1
                    aborted = True
                    _log.warning(
                        "fri-sim: abort at %.3f s (quality %s, no valid reply for %.1f ms): brakes, hold position",
                        session_time,
                        quality.name,
                        1e3 * silent,
                    )
                    # Brakes: freeze the arm where it is.
                    plant.SetVelocities(plant_context, iiwa, np.zeros(NUM_JOINTS))
                    torque = np.zeros(NUM_JOINTS)
                    set_state(SessionState.MONITORING_WAIT, session_time)
            elif state == SessionState.COMMANDING_WAIT:
                if quality < ConnectionQuality.GOOD:
                    # The overlay does not start either: a refused start, as below (not retried
                    # unless restart_after says so, as the app's motion ends with an error).
                    stats.aborts += 1
                    aborted = True
                    _log.warning(
                        "fri-sim: connection quality %s in COMMANDING_WAIT: back to MONITORING_WAIT", quality.name
                    )
                    set_state(SessionState.MONITORING_WAIT, session_time)
                elif wait_valid == 0 and session_time - state_since > c.command_timeout + c.wait_duration:
                    # No valid command (jointPosition and jointTorque) in time:
                    # the overlay does not start, the app's motion ends with an error.
                    stats.aborts += 1
                    aborted = True
                    _log.warning(
                        "fri-sim: no valid reply in COMMANDING_WAIT for %.0f ms: back to MONITORING_WAIT",
                        1e3 * (session_time - state_since),
                    )
                    set_state(SessionState.MONITORING_WAIT, session_time)
                elif wait_valid > 0 and session_time - state_since >= c.wait_duration - 1e-9:
                    set_state(SessionState.COMMANDING_ACTIVE, session_time)
                    last_valid_reply = session_time if c.lockstep else now
                    if first_active_time is None:
                        first_active_time = session_time
            elif state in (SessionState.MONITORING_WAIT, SessionState.MONITORING_READY):
                if quality >= ConnectionQuality.GOOD:
                    set_state(SessionState.MONITORING_READY, session_time)
                    may_start = not aborted or c.restart_after >= 0
                    delay = c.restart_after if aborted else c.command_delay
                    if may_start and session_time - max(state_since, quality_good_since) >= delay - 1e-9:
                        set_state(SessionState.COMMANDING_WAIT, session_time)
                        q_hold, _, _ = self._measure()
                        self._q_cmd_applied = q_hold.copy() if self._position_mode else None
                        torque = np.zeros(NUM_JOINTS)
                        aborted = False
                else:
                    set_state(SessionState.MONITORING_WAIT, session_time)

            # -- 3. monitoring message k
            if state != SessionState.COMMANDING_ACTIVE:
                # Held still: the drives hold gravity only.
                self._apply(np.zeros(NUM_JOINTS))
            q, tau_meas, tau_ext = self._measure()
            if q_cmd is None:
                q_cmd = q.copy()
            commanding = state in (SessionState.COMMANDING_WAIT, SessionState.COMMANDING_ACTIVE)
            robot_time = unix0 + k * h
            sec = int(robot_time)
            message = MonitoringMessage(
                sequence_counter=k,
                reflected_sequence_counter=client_seq,
                session_state=state,
                quality=quality,
                send_period_ms=send_period_ms,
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
                commanded_joint_position=q_cmd,
                commanded_torque=torque,
                external_torque=tau_ext,
                timestamp=(sec, min(int(round((robot_time - sec) * 1e9)), 999_999_999)),
                ipo_joint_position=q_hold if commanding else None,
                client_command_mode=(ClientCommandMode.POSITION if self._position_mode else ClientCommandMode.TORQUE)
                if commanding
                else None,
                overlay_type=OverlayType.JOINT if commanding else None,
                tracking_performance=(1.0 if state == SessionState.COMMANDING_ACTIVE else 0.0) if commanding else None,
            )
            datagram = self._codec.encode_monitoring(message)
            self._sent_states[k] = state  # a reply is judged by the state of the message it answers
            self._sent_states.pop(k - _SENT_STATES_KEPT, None)
            self._record_t.append(plant_time)
            self._record_q.append(q)
            self._record_state.append(int(state))
            self._record_torque.append(torque.copy())

            def wrong_id(message=message):
                return self._codec.encode_monitoring(
                    dataclasses.replace(message, message_identifier=COMMAND_MESSAGE_ID)
                )

            faults.send(datagram, session_time if c.lockstep else time.perf_counter(), session_time, wrong_id, tag=k)
            expect = None  # lockstep: the reply this tick waits for (to its newest delivery)
            book.sent(k, time.perf_counter(), state == SessionState.COMMANDING_ACTIVE)
            last_sent = k
            stats.sent += 1
            stats.sent_active += state == SessionState.COMMANDING_ACTIVE

            # -- 4. wait for the next tick, serving the link
            deadline = T0 + (k + 1) * hw
            while True:
                now = time.perf_counter()
                link_now = session_time if c.lockstep else now
                for _, out, seq in faults.pop_sends(link_now):
                    # Time-stamp before sendto: on loopback sendto returns only
                    # after it has woken the receiver, which may already be replying.
                    if seq is not None:
                        book.on_wire(seq, time.perf_counter())
                        # The client answers a delivery newer than all before it
                        # (unless it was replaced by malformed bytes).
                        if seq > delivered_max and seq not in faults.substituted:
                            expect = seq
                        delivered_max = max(delivered_max, seq)
                    self._send_raw(out)
                for arrival, data, _ in faults.pop_receives(link_now):
                    command = self._handle_datagram(data, now if c.lockstep else arrival, state)
                    if state == SessionState.COMMANDING_WAIT:
                        wait_valid = wait_valid + 1 if command is not None else 0
                    if command is None:
                        continue
                    if command.reflected_sequence_counter >= newest_reply_seq:
                        newest_reply_seq = command.reflected_sequence_counter
                        client_seq = command.sequence_counter
                        last_valid_reply = session_time if c.lockstep else now
                        if command.joint_position is not None:
                            q_cmd = command.joint_position
                        if state == SessionState.COMMANDING_ACTIVE and command.joint_torque is not None:
                            torque = command.joint_torque
                if c.lockstep:
                    answered = book.covered(k) if n_mult > 1 else expect is None or self._arrived_upto >= expect
                else:
                    answered = True
                if now >= deadline and (answered or now >= deadline + c.lockstep_timeout):
                    break
                wake = deadline if now < deadline else deadline + c.lockstep_timeout  # select wakes on the reply
                due = None if c.lockstep else faults.next_due()
                if due is not None:
                    wake = min(wake, due)
                # Sleep in select until shortly before the wake time, then poll:
                # timer wake-ups are late by up to ms on a loaded or virtual
                # machine, socket wake-ups are not.
                timeout = max(0.0, wake - now - c.spin)
                readable, _, _ = select.select([self._sock], [], [], timeout)
                if readable:
                    self._drain_socket(session_time)
            k += 1

        # Close the session: a few IDLE messages, as the controller does.
        for i in range(self.config.idle_messages):
            idle = MonitoringMessage(
                sequence_counter=k + i,
                reflected_sequence_counter=client_seq,
                session_state=SessionState.IDLE,
                quality=ConnectionQuality.POOR,
            )
            self._send_raw(self._codec.encode_monitoring(idle))
        set_state(SessionState.IDLE, k * h)
        self._finish_stats(state)
        return stats
