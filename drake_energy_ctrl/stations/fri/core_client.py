"""The FRI client on the compiled core: the diagram at its own pace, on the robot's clock.

:class:`FriCoreClient` has the ports, the ``fri_status`` counters and the
received log of ``client.FriClient`` (the ports, state and events of
``stations/fri/client_base.py``, which both derive from), but no UDP work of its own: the core
(``core.FriCore``, a thread in C++) receives, checks and answers every robot
message in the same cycle with the newest command the diagram published,
after the reply-side safety (clamp, gate, staleness watchdog, rate limit,
fade-out).  The diagram only exchanges snapshots with it:

1. a periodic discrete update at t_k = k h (h = ``send_period``) waits until
   the core's newest measurement is from robot time t0 + t_k + h or later
   (t0: the first COMMANDING_ACTIVE message, answered by the publish event of
   ``Simulator.Initialize``) and stores that measurement, so after
   ``AdvanceTo(t)`` the outputs hold the measurement of robot time t0 + t - h,
   as with the Python client; it waits at most ``receive_timeout`` (then the cycle counts
   as missed and the last measurement is held);
2. a periodic publish event at the same instants hands the core
   ``torque_commanded``, stamped with the robot time of the measurement it
   was computed from.

So Drake time follows the robot's clock, one controller period per tick,
not one tick per message.  A tick that starts more than one period after its
robot time (the diagram was slower than the robot) is a counted
``diagram_misses``; the core meanwhile keeps answering with the held command,
and fades it to zero if it gets older than ``max_command_age`` of robot time
(``stale_commands``).  With ``await_command`` > 0 (lockstep runs) the core
holds each COMMANDING_ACTIVE reply until the diagram's command for it came,
so every reply carries the command computed from the message it answers.

First-call work happens before the robot can command: the core binds its
socket at construction but answers nothing until the initialization event
has evaluated ``torque_commanded`` once (the controller's first call: caches,
and the compiled kernels, seconds when numba's cache is cold) and started
the core's thread; until then the robot hears no client and stays in
MONITORING_WAIT, as a Sunrise app waits for its client.  What the robot sent
meanwhile is read off unanswered and counted (``before_start``), not lost.
The initialization event then waits for COMMANDING_ACTIVE.  It also checks the robot's ``sendPeriod`` against
``send_period`` at the first message that carries it: on a mismatch the
station never commands (the torque stays zero) and ``run_problem`` says so in
one line.
"""

from __future__ import annotations

import logging
import time
from typing import Optional

import numpy as np

from drake_energy_ctrl.stations.fri import core as _core_module
from drake_energy_ctrl.stations.fri.client_base import FriClientBase
from drake_energy_ctrl.stations.fri.codec import SessionState
from drake_energy_ctrl.stations.fri.config import FriConfig
from drake_energy_ctrl.stations.fri.core import FriCore
from drake_energy_ctrl.stations.fri.records import (
    _GATE,
    _HAVE,
    _IPO,
    _Q,
    _QF,
    _QUALITY,
    _SEQ,
    _SESSION,
    _STATUS,
    _TAU,
    _TAU_EXT,
    _TAU_SENT,
    _V,
    IMPLAUSIBLE,
    LOG_SCALARS,
    LOG_VECTORS,
    SKIPPED,
    STALE,
    USED,
    _J,
    _log,
    _RateLimited,
)

#: The core's ring dispositions to the received log's (USED 0, SKIPPED 1, STALE 2, IMPLAUSIBLE 3).
_DISPOSITIONS = {
    _core_module.USED: USED,
    _core_module.RESTART: USED,
    _core_module.REANCHORED: USED,
    _core_module.SKIPPED: SKIPPED,
    _core_module.STALE: STALE,
    _core_module.REORDERED: STALE,
    _core_module.IMPLAUSIBLE: IMPLAUSIBLE,
}
#: fri_status entries taken from the core's counters (the rest are the diagram's own).
_FROM_CORE = {
    "used": "used",
    "sent": "sent",
    "late": "late",
    "lost": "lost",
    "stale": "stale",
    "skipped": "skipped",
    "malformed": "malformed",
    "foreign": "foreign",
    "bad_input": "bad_command",
    "implausible": "implausible",
    "reordered": "reordered",
    "restarts": "restarts",
    "overruns": "overruns",
}


class FriCoreClient(FriClientBase):
    """The FRI client on the compiled core (see the module docstring); the ports of ``client.FriClient``.

    The ports (the table) are those of :class:`~drake_energy_ctrl.stations.fri.client_base.FriClientBase`.
    """

    def __init__(self, config: FriConfig):
        super().__init__()
        config.validate()
        self._config = config
        self._h = float(config.send_period)
        self._rate = _RateLimited()
        self._core = FriCore(config)  # bound; started by the initialization event
        self._closed = False
        self._t0 = None  # robot time of the diagram's time 0
        self._stamp = 0.0  # robot time of the measurement in the Context
        self._seen = 0  # snapshot count last read
        self._refused = None  # why the station does not command (send period mismatch)
        self._checked_period = False
        self._was_active = False
        self.silent_updates = 0
        self.diagram_misses = 0  # ticks that started more than one period after their robot time
        self.diagram_ticks = 0
        self._tick_wall = []  # wall time of each update-to-update, s (the diagram's tick)
        self._last_wall = None
        self._log_parts = []  # drained ring records, as received-log columns
        self._log_rows = 0
        self._ring_seen = 0  # ring records drained so far (all kinds)
        self._ring_covered = 0  # ring records the counters in the Context cover
        self._drain_every = 64
        self._updates = 0

        self._declare_ports()

    # ------------------------------------------------------------------ public
    @property
    def core(self) -> FriCore:
        return self._core

    @property
    def answering(self) -> bool:
        """Whether the core's thread runs (it starts in the initialization event; see the module docstring)."""
        return self._core.running

    @property
    def refused(self) -> Optional[str]:
        """Why the station refuses to command (one line), or None."""
        return self._refused

    def local_address(self):
        return (self._config.resolved_bind_host(), self._core.local_port)

    def core_counters(self) -> dict:
        """The core's own counters (stale_events, stale_cycles, reanchors, ring_overflow, ...)."""
        return self._core.counters()

    def diagram_tick_times(self) -> np.ndarray:
        """Wall time between successive periodic updates, s (the diagram's tick)."""
        return np.asarray(self._tick_wall, dtype=float)

    def received_log(self, since: int = 0) -> dict:
        """Every decoded monitoring message (used or not), in the columns of ``FriClient.received_log``.

        ``wall_time`` and ``reply_wall_time`` are the core's CLOCK_REALTIME
        stamps (arrival: the kernel's), so their difference is the client's
        receive-to-reply time; ``robot_time`` is the core's robot clock (s
        from the first used message); ``context_time`` and
        ``reflected_sequence_counter`` are not recorded (NaN).
        """
        self._drain()
        parts = [p for p in self._log_parts]
        if parts:
            out = {k: np.concatenate([p[k] for p in parts]) for k in parts[0]}
        else:
            out = {name: np.zeros(0) for name in LOG_SCALARS}
            out.update({name: np.zeros((0, _J)) for name in LOG_VECTORS})
        # Until close, only what the counters in the Context cover (the core
        # may have received more since the last update).
        index = out.pop("_ring_index", np.zeros(0))
        end = len(index) if self._closed else int(np.searchsorted(index, self._ring_covered))
        start = max(0, int(since))
        return {k: v[start:end].copy() for k, v in out.items()}

    def malformed_samples(self) -> list:
        """Rejected datagrams are counted by the core (by reason: ``core_counters``), not kept."""
        return []

    def close(self, fade_out: bool = True) -> None:
        """Fade the torque out (``fade_out_cycles`` replies), stop the core, close the socket (idempotent)."""
        if self._closed:
            return
        timeout = (self._config.fade_out_cycles + 10) * self._h + self._config.receive_timeout
        done = self._core.stop(timeout if fade_out else 0.0)
        if fade_out and self._was_active and not done:
            _log.warning("FRI: the fade-out did not finish within %.2f s (the robot stopped sending?)", timeout)
        self._drain()
        self._core.close()
        self._closed = True
        self._unfreeze_gc()

    # ------------------------------------------------------------------ internals
    def _drain(self) -> None:
        raw = self._core.drain()
        if not len(raw["disposition"]):
            return
        keep = np.isin(raw["disposition"], list(_DISPOSITIONS))
        index = self._ring_seen + np.arange(len(keep))[keep]
        self._ring_seen += len(keep)
        r = {k: v[keep] for k, v in raw.items()}
        n = int(keep.sum())
        nan = np.full(n, np.nan)
        part = {
            "wall_time": r["arrival_time"],
            "context_time": nan,
            "sequence_counter": r["sequence_counter"],
            "reflected_sequence_counter": nan.copy(),
            "session_state": r["session_state"],
            "quality": r["quality"],
            "robot_time": r["robot_time"],
            "disposition": np.array([_DISPOSITIONS[int(d)] for d in r["disposition"]], dtype=float),
            "reply_sequence_counter": r["reply_sequence_counter"],
            "reply_wall_time": r["reply_time"],
            "position_measured": r["q"],
            "torque_measured": r["tau"],
            "torque_external": r["tau_ext"],
            "ipo_position": r["ipo"],
            "torque_commanded_robot": np.full((n, _J), np.nan),
            "torque_sent": r["sent"],
            "_ring_index": index.astype(float),
        }
        self._log_parts.append(part)
        self._log_rows += n

    def _store_snapshot(self, x: np.ndarray, snap: dict) -> None:
        x[_Q] = snap["q"]
        x[_V] = snap["v"]
        x[_QF] = snap["q"]
        x[_TAU] = self._config.measured_torque_sign * np.nan_to_num(snap["tau"])
        x[_TAU_EXT] = np.nan_to_num(snap["tau_ext"])
        if snap["has_ipo"]:
            x[_IPO] = snap["ipo"]
        x[_TAU_SENT] = snap["sent"]
        x[_SESSION] = snap["session_state"]
        x[_QUALITY] = snap["quality"]
        x[_GATE] = snap["gate"]
        x[_SEQ] = snap["sequence_counter"]
        x[_HAVE] = 1.0
        self._stamp = snap["robot_time"]
        if snap["session_state"] == SessionState.COMMANDING_ACTIVE:
            self._was_active = True
        if not self._checked_period and snap["send_period_ms"] > 0:
            self._checked_period = True
            robot = 1e-3 * snap["send_period_ms"]
            if abs(robot - self._h) > 1e-9:
                self._refused = (
                    f"the robot's send period is {1e3 * robot:g} ms, the scenario's "
                    f"{1e3 * self._h:g} ms: not commanding"
                )
                _log.error("FRI: %s", self._refused)
            multiplier = int(snap["receive_multiplier"])
            if multiplier > 1:
                _log.info(
                    "FRI: the robot's receive multiplier is %d: a reply every %g ms",
                    multiplier,
                    1e3 * robot * multiplier,
                )

    def _store_counters(self, x: np.ndarray, missed_now: int = 0) -> None:
        counters = self._core.counters()
        self._ring_covered = counters["received"]
        for field, name in _FROM_CORE.items():
            x[_STATUS[field]] = counters[name]
        x[_STATUS["received"]] = counters["received"] - counters["foreign"] - counters["malformed"]
        x[_STATUS["missed"]] += missed_now
        # A fault holds the torque down: no message this tick, or the gate not open while commanding.
        x[_STATUS["fault"]] = (
            1.0
            if (
                self._was_active
                and (self.silent_updates > 0 or x[_GATE] < 1.0 or x[_SESSION] != SessionState.COMMANDING_ACTIVE)
            )
            else 0.0
        )

    def _initialize(self, context, discrete_state):
        x = self._context_state(context)
        self._freeze_gc()
        try:  # the controller's first call (caches, compilation) before the robot hears a client
            self._torque_input(context)
        except Exception as error:  # noqa: BLE001  (reported, the run goes on)
            _log.warning("FRI: first evaluation of torque_commanded failed: %s", error)
        if not self._closed and not self._core.running:
            try:
                self._core.start()
            except RuntimeError as error:  # SCHED_FIFO or pinning refused: one line, nothing commanded
                self._refused = str(error)
                _log.error("FRI: %s", self._refused)
        deadline = time.monotonic() + self._config.startup_timeout
        _log.info(
            "FRI: waiting up to %.1f s on port %d for the robot to reach COMMANDING_ACTIVE",
            self._config.startup_timeout,
            self._core.local_port,
        )
        while self._refused is None:
            remaining = deadline - time.monotonic()
            if remaining <= 0.0 or self._closed:
                self._report_no_commanding(x)
                break
            self._seen = self._core.wait(self._seen, min(remaining, 0.05))
            count, snap = self._core.snapshot()
            self._seen = count
            if snap is None:
                continue
            self._store_snapshot(x, snap)
            if self._refused:
                break
            if snap["session_state"] == SessionState.COMMANDING_ACTIVE:
                self._t0 = snap["robot_time"]
                break
        if self._t0 is None and x[_HAVE]:
            self._t0 = self._stamp
        self._store_counters(x)
        self._write_state(x, discrete_state)

    def _torque_input(self, context) -> np.ndarray:
        if not self._input.HasValue(context):
            return np.zeros(_J)
        return np.array(self._input.Eval(context), copy=True)

    def _answer(self, context):
        """Publish event: hand the core the command computed from the measurement in the Context."""
        if self._closed or self._refused or not self._was_active:
            return
        torque = self._torque_input(context)
        self._core.publish(torque, self._stamp)

    def _update(self, context, discrete_state):
        x = self._context_state(context)
        now = time.perf_counter()
        if self._last_wall is not None:
            self._tick_wall.append(now - self._last_wall)
        self._last_wall = now
        self.diagram_ticks += 1
        missed = 0
        if self._t0 is None:
            target = None
        else:
            # As the Python client: after AdvanceTo(t) the outputs hold the
            # measurement of robot time t0 + t - h, the update at t the one of t0 + t + h.
            target = self._t0 + context.get_time() + self._h
        deadline = time.monotonic() + self._config.receive_timeout
        got = False
        while not self._closed:
            count, snap = self._core.snapshot()
            if snap is not None and (
                (target is None and count != self._seen)
                or (target is not None and snap["robot_time"] >= target - 0.5 * self._h)
            ):
                got = True
                break
            remaining = deadline - time.monotonic()
            if remaining <= 0.0:
                break
            self._core.wait(count, remaining)
        if got:
            self._seen = count
            if target is not None and snap["robot_time"] > target + self._h + 1e-9:
                self.diagram_misses += 1
            if self._t0 is None and snap["session_state"] == SessionState.COMMANDING_ACTIVE:
                self._t0 = snap["robot_time"] - context.get_time()
            self._store_snapshot(x, snap)
            self.silent_updates = 0
        else:
            missed = 1
            self.silent_updates += 1
            self._rate(
                logging.WARNING,
                "missed",
                "FRI: no new monitoring message within %.0f ms; holding the last measurement",
                1e3 * self._config.receive_timeout,
            )
        self._store_counters(x, missed)
        self._updates += 1
        if self._updates % self._drain_every == 0:
            self._drain()
        self._write_state(x, discrete_state)
