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

What times the ticks: in a real-time run (``time_scale`` 1) without lockstep
or faults, the compiled tick clock of ``fri_sim/clocked.py`` (a thread of the
FRI core's extension sends each tick at its deadline; ``clock="python"``,
``fri-sim --clock python``, turns it off); lockstep and fault-injection runs,
and slowed-down ones, run the Python loop of this module.  Both run the same
tick (``fri_sim/session.py``).

The Python loop, tick k at wall time T0 + k h s (h = send period, s = ``time_scale``, 1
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

The Python loop is here; its parts are mixins beside it: the plant (``fri_sim/arm.py``),
the socket and the checks of the replies (``fri_sim/link.py``), the connection
quality and the reply statistics (``fri_sim/quality.py``), the tick's pieces
(``fri_sim/session.py``) and the compiled-clock loop (``fri_sim/clocked.py``).
"""

import dataclasses
import gc
import logging
import select
import threading
import time
from typing import Optional

import numpy as np

from drake_energy_ctrl.stations.fri.codec import COMMAND_MESSAGE_ID, NUM_JOINTS, make_codec
from drake_energy_ctrl.fri_sim.config import MEASURED_TORQUE_SIGN, RobotSimConfig, RobotSimStats  # noqa: F401
from drake_energy_ctrl.fri_sim.arm import SimulatedArm
from drake_energy_ctrl.fri_sim.clocked import ClockedLoop
from drake_energy_ctrl.fri_sim.faults import FaultConfig, FaultInjector
from drake_energy_ctrl.fri_sim.joint_control import COMMAND_MODES
from drake_energy_ctrl.fri_sim.link import RobotLink
from drake_energy_ctrl.fri_sim.quality import ReplyQuality
from drake_energy_ctrl.fri_sim.replies import ReplyBook
from drake_energy_ctrl.fri_sim.session import RobotSession

_log = logging.getLogger(__name__)


class FriRobotSimulator(SimulatedArm, RobotLink, ReplyQuality, RobotSession, ClockedLoop):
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

        if c.clock not in ("compiled", "python"):
            raise ValueError(f"clock must be compiled or python, got {c.clock!r}")

        self._build_arm(q0)  # the plant (Drake is imported here, so `--help` is fast)
        self._clock = None
        if self.clocked:
            self._open_clock()  # fri_sim/clocked.py: the compiled clock owns the socket
        else:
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
        self.stats.clock = "compiled" if self.clocked else "python"

    # ------------------------------------------------------------------ API
    @property
    def peer(self):
        """``(host, port)`` the client's replies come from; None before the first one."""
        return self._peer

    @property
    def clocked(self) -> bool:
        """Does :meth:`run` use the compiled clock?  In real-time unfaulted runs, unless ``clock`` is "python"."""
        c = self.config
        return c.clock == "compiled" and c.time_scale == 1.0 and not c.lockstep and not self._faults.config.any

    @property
    def address(self):
        """(host, port) the simulator sends from."""
        if self._clock is not None:
            return (self.config.bind_host, self._clock.local_port)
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
        if self._clock is not None:
            self._clock.close()
            return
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
        """Run one FRI session until ``duration``/``active_duration`` or :meth:`stop`.

        With the compiled clock (:attr:`clocked`) the loop is ``fri_sim/clocked.py``'s; else this module's.
        """
        if self._clock is not None:
            return self._run_clocked()
        c, h, stats, faults, book = self.config, self._h, self.stats, self._faults, self._book
        s = self._begin_session()
        n_mult = max(1, int(c.receive_multiplier))
        delivered_max = -1  # newest monitoring message put on the wire
        hw = h * c.time_scale  # wall-clock time per tick, s

        # What the session built so far is long-lived: keep the cyclic garbage
        # collector from walking it during the loop (its pauses are ms long).
        gc.freeze()
        T0 = time.perf_counter()
        unix0 = time.time()
        k = 0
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
            if self._over(s, session_time):
                break

            # -- verdicts due (lockstep: the last one, whose reply this tick waited for), then
            # 1. physics, 2. session state machine, 3. monitoring message k (fri_sim/session.py)
            self._judge(s, now, wait=not c.lockstep)
            self._physics(s, k)
            self._session_rules(s, session_time, now)
            message, datagram = self._monitoring(s, k, unix0)

            def wrong_id(message=message):
                return self._codec.encode_monitoring(
                    dataclasses.replace(message, message_identifier=COMMAND_MESSAGE_ID)
                )

            self._lateness.append(time.perf_counter() - (T0 + k * hw))
            faults.send(datagram, session_time if c.lockstep else time.perf_counter(), session_time, wrong_id, tag=k)
            expect = None  # lockstep: the reply this tick waits for (to its newest delivery)
            self._sent(s, k, time.perf_counter(), s.state)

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
                    self._take_reply(s, data, now if c.lockstep else arrival, now, session_time)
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
        self._close_session(s, k, self._send_raw)
        return stats
