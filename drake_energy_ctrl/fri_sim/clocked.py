"""fri-sim's real-time loop on the compiled tick clock: the ticks leave from a thread that never takes the GIL.

:class:`ClockedLoop` is a mixin of ``fri_sim/robot.py``'s ``FriRobotSimulator``.
In a real-time run (``time_scale`` 1) without lockstep or faults, and unless
``RobotSimConfig.clock`` is "python", the simulator's socket belongs to the
FRI core extension's ``RobotClock`` (``src/fri_core/robot_clock.cpp``): its
thread sleeps until each tick's absolute deadline T0 + k h (CLOCK_MONOTONIC,
``clock_nanosleep`` with ``TIMER_ABSTIME``, timer slack 1 ns, a short spin of
``clock_spin``), sends the bytes Python published for tick k, and between
ticks receives every reply with its kernel receive stamp into a ring.  So the
robot's ticks no longer wait for a Python loop to wake and compute in time,
and Python no longer busy-polls; its stamps are on ``time.perf_counter``'s
clock (CLOCK_MONOTONIC on Linux), as the Python loop's and the reply book's.

Python still does everything else, with the same pieces as the Python loop
(``fri_sim/session.py``), and still encodes with the Python codec, so the
bytes on the wire are the oracle's.  Per tick, once tick k has left:

1. the thread's record of tick k: its send time starts its reply deadline
   (``fri_sim/replies.py``), and its lateness (sent - scheduled) is kept;
2. the replies, drained from the ring as they come, decoded and checked
   (``_handle_datagram``), until the reply to message k is in or the cut-off,
   ``clock_lead`` before the next deadline;
3. the verdicts and quality, the physics (one plant step) with the newest
   valid torque, the session rules, and message k+1, encoded and published.

When a reply's torque applies: a reply that reached the robot before Python
prepared the next message (normally the reply to message k, which it waits
for, up to the cut-off) applies to that message's plant step; a reply that
comes later applies to the tick after.  A real controller has the same
cut-off: what arrives after it has started its cycle waits for the next one.

The robot keeps its own clock as the Python loop does: a tick whose bytes are
not ready at its deadline (Python was held up) goes out as soon as they are,
counted late (``stats.clock_late_ticks``; more than one period late counts as
a stall, ``stats.stalls``), and a tick sent more than half a period late moves
the schedule with it; after a stall longer than ``max_catch_up`` ticks Python
prepares the tick that is due, skipping the ones that are gone
(``stats.overruns``).  The thread never makes up a message.

Lockstep and fault-injection runs keep the Python loop: both need the link in
Python (the injector's queues; lockstep's wait for each reply).
"""

import gc
import logging
import socket
import time

from drake_energy_ctrl.fri_sim.session import TickState

_log = logging.getLogger("drake_energy_ctrl.fri_sim.robot")

#: Longest single wait in C++, s: a stop request is seen at least this often.
_WAIT = 0.05


class ClockedLoop:
    """The compiled-clock loop (needs the other mixins of the simulator and ``_stop``)."""

    def _open_clock(self) -> None:
        """The compiled clock with the robot's socket bound, and the client's address resolved."""
        from drake_energy_ctrl.stations.fri import _core

        c = self.config
        self._sock = None
        self._client = (socket.gethostbyname(c.client_host), int(c.client_port))
        self._peer = None  # (host, port) the replies come from, once one has
        try:
            self._clock = _core.RobotClock(
                bind_host=c.bind_host,
                port=int(c.port),
                client_host=self._client[0],
                client_port=self._client[1],
                strict_client=bool(c.strict_client),
                period=self._h,
                spin=float(c.clock_spin),
                realtime_priority=int(c.realtime_priority),
                cpus=[int(cpu) for cpu in c.cpus],
            )
        except RuntimeError as error:  # an unparsable address
            raise ValueError(str(error)) from None

    def _tick_records(self, s: TickState) -> tuple:
        """Take in the ticks the thread sent since the last look; (newest tick, next deadline), None if none."""
        ticks = self._clock.drain_ticks()
        if not ticks:
            return None, None
        for tick, scheduled, sent, _next, _waited, _ok in ticks:
            self._sent(s, tick, sent, self._sent_states.get(tick, s.state))
            self._book.on_wire(tick, sent)
            self._lateness.append(sent - scheduled)
        return ticks[-1][0], ticks[-1][3]

    def _run_clocked(self):
        c, h, stats, clock = self.config, self._h, self.stats, self._clock
        s = self._begin_session()
        lead = min(float(c.clock_lead), 0.9 * h)
        unix0 = time.time()
        now = time.perf_counter()
        self._judge(s, now)
        self._session_rules(s, 0.0, now)
        clock.publish(0, self._monitoring(s, 0, unix0)[1])
        # What the session built so far is long-lived: keep the cyclic garbage
        # collector from walking it during the loop (its pauses are ms long).
        gc.freeze()
        deadline = time.perf_counter() + h  # of tick k, the newest published
        clock.start(deadline, 0)  # RuntimeError (one line): SCHED_FIFO or pinning refused
        k, n = 0, 1  # the newest tick published, the next one
        sent_upto, warned = -1, False
        try:
            while not self._stop.is_set():
                # 1. the replies, until tick k is out and the reply to it is in, or the cut-off
                # (clock_lead before tick k+1's deadline).  The reply to k comes after tick k's
                # record (one thread writes both), so one wake-up per tick is enough: the reply's.
                cutoff = deadline + h - lead
                while not self._stop.is_set():
                    seen = clock.reply_events, clock.events  # read before draining: what comes after ends the wait
                    now = time.perf_counter()
                    newest, nxt = self._tick_records(s)
                    if newest is not None:
                        sent_upto, cutoff = newest, nxt - lead  # the schedule moves after a late tick
                    for data, arrival, host, port in clock.drain_replies():
                        self._note_peer((host, port))
                        self._take_reply(s, data, arrival, now, k * h)
                    if sent_upto >= k and (s.newest_reply_seq >= k or now >= cutoff):
                        break
                    if now < cutoff:
                        clock.wait(seen[0], min(cutoff, now + _WAIT), sends=False)
                    else:  # past the cut-off and tick k not out yet (the thread is late): wait for it
                        clock.wait(seen[1], now + _WAIT)
                if not warned and clock.foreign:  # say so the first time, as the Python loop's link does
                    self._warn_foreign(clock.foreign_sender)
                    warned = True
                deadline = cutoff + lead  # of tick k+1
                # 2. message n = k + 1 (after a stall longer than max_catch_up ticks, the tick due)
                now = time.perf_counter()
                n = k + 1
                behind = int((now - deadline) / h)
                if behind > c.max_catch_up:
                    stats.overruns += behind
                    n += behind
                if self._stop.is_set() or self._over(s, n * h):
                    break
                self._judge(s, now)
                self._physics(s, n)
                self._session_rules(s, n * h, now)
                clock.publish(n, self._monitoring(s, n, unix0)[1])
                k = n
        finally:
            clock.stop()  # tick n, if published, may be out; one not published never goes
        self._tick_records(s)
        counters = clock.counters()
        stats.stalls = int(counters["stalls"])
        stats.clock_late_ticks = int(counters["late_bytes"])
        stats.clock_thread_stalls = int(counters["thread_stalls"])
        stats.foreign_datagrams = int(counters["foreign"])
        if counters["reply_overflow"] or counters["tick_overflow"]:
            _log.warning("fri-sim: the clock's rings overflowed (%s)", counters)
        self._close_session(s, max(n, s.last_sent + 1 if s.last_sent is not None else 0), clock.send_now)
        return stats
