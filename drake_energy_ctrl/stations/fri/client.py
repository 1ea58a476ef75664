"""The FRI client: the LeafSystem that talks to the robot controller over UDP, one exchange per tick.

``FriClient`` receives the robot's monitoring message, checks it, answers it
with the torque command, and keeps the gate, counters and log of the session;
``stations/fri/station.py`` wraps it as a station with the common ports and
lists its safe reactions to every fault.  Its ports, state and events are
``stations/fri/client_base.py``'s (shared with the client on the compiled core);
the receive side (``stations/fri/receive.py``), the plausibility checks
(``stations/fri/checks.py``) and the reply side (``stations/fri/reply.py``) are
mixins of it.
"""

from __future__ import annotations

import collections
import logging
import math
import socket
import time
from typing import Optional

import numpy as np

from drake_energy_ctrl.stations.fri.codec import SessionState, make_codec
from drake_energy_ctrl.stations.fri.client_base import FriClientBase
from drake_energy_ctrl.stations.fri.config import FriConfig
from drake_energy_ctrl.stations.fri.udp import DatagramReader
from drake_energy_ctrl.stations.fri.checks import SampleChecks, iiwa_limits
from drake_energy_ctrl.stations.fri.receive import ReceiveSide
from drake_energy_ctrl.stations.fri.reply import ReplySide
from drake_energy_ctrl.stations.fri.records import (  # noqa: F401  (re-exported: the station's names)
    _COMMANDING,
    _GATE,
    _HAVE,
    _IPO,
    _Q,
    _QF,
    _QUALITY,
    _SEQ,
    _SESSION,
    _STATE_SIZE,
    _STATUS,
    _STATUS0,
    _TAU,
    _TAU_EXT,
    _TAU_SENT,
    _TS_NSEC,
    _TS_SEC,
    _V,
    CONNECTION_QUALITY,
    FRI_STATUS,
    FRI_STATUS_FIELDS,
    IMPLAUSIBLE,
    LOG_SCALARS,
    LOG_VECTORS,
    SESSION_STATE,
    SKIPPED,
    STALE,
    TORQUE_SCALE,
    TORQUE_SENT,
    USED,
    ReceivedLog,
    _J,
    _log,
    _RateLimited,
    seq_diff,
)


class FriClient(ReceiveSide, SampleChecks, ReplySide, FriClientBase):
    """The FRI client: receives monitoring messages, answers with torque commands.

    See the module docstring for the timing, what is sent, the velocity filter
    and the safe reactions; the ports (the table) are those of
    :class:`~drake_energy_ctrl.stations.fri.client_base.FriClientBase`.
    """

    def __init__(self, config: FriConfig):
        super().__init__()
        config.validate()
        self._config = config
        self._h = float(config.send_period)
        self._codec = make_codec(config.protocol)
        self._max_torque = np.array(config.max_torque, dtype=float) if config.max_torque else None
        self._host = config.host or None
        self._rate = _RateLimited()
        self._log = ReceivedLog(math.ceil(config.log_duration / self._h))
        self._malformed = collections.deque(maxlen=32)
        self._lower, self._upper, self._speed = iiwa_limits()
        self._lower = self._lower - config.joint_range_margin
        self._upper = self._upper + config.joint_range_margin
        self._speed = self._speed * config.speed_limit_factor
        self._missing = collections.OrderedDict()  # counters seen missing (lost), newest last
        self._live = None  # the state as the last event left it (reply bookkeeping included)
        self._written = None  # what the last update wrote into the Context

        self._sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            self._sock.bind((config.resolved_bind_host(), int(config.port)))
        except OSError as error:
            self._sock.close()
            raise OSError(
                error.errno,
                f"FRI station cannot listen on {config.resolved_bind_host()}:{config.port}: {error.strerror}",
            ) from None
        self._closed = False
        self._reader = DatagramReader(self._sock)

        # I/O bookkeeping (not in the Context; see the module docstring).
        self._pending = None  # (MonitoringMessage, address, log slot) awaiting a reply
        self._client_seq = 0  # client's own counter: +1 per command sent
        self._multiplier_ref = None  # receiveMultiplier: counter of the last message answered
        self._last_rx_wall = None  # perf_counter of the last used message
        self._last_good_input = np.zeros(_J)

        self._declare_ports()

    # ------------------------------------------------------------------ public
    def local_address(self):
        """(host, port) the client listens on."""
        return self._sock.getsockname()

    def received_log(self, since: int = 0) -> dict:
        """Every received monitoring message of the last ``log_duration`` s (from row ``since`` on).

        A dict of arrays, one row per message in arrival order: the scalar
        columns :data:`LOG_SCALARS` (wall_time is ``time.perf_counter()``;
        ``disposition`` is USED 0, SKIPPED 1, STALE 2 (also reordered) or
        IMPLAUSIBLE 3; the reply columns are
        NaN for messages not answered) and the (N, 7) columns
        :data:`LOG_VECTORS` (NaN where the message lacked the field).
        """
        return self._log.as_dict(since)

    def malformed_samples(self) -> list:
        """The last 32 rejected datagrams, as (perf_counter time, bytes, reason)."""
        return list(self._malformed)

    def close(self, fade_out: bool = True) -> None:
        """Fade the torque out (:meth:`fade_out`), then close the socket (idempotent).

        After it the station no longer talks to the robot.
        """
        if not self._closed:
            if fade_out:
                try:
                    self.fade_out()
                except OSError as error:
                    _log.warning("FRI: fade-out failed: %s", error)
            self._closed = True
            self._sock.close()
            self._unfreeze_gc()

    # ------------------------------------------------------------------ events
    silent_updates = 0  # updates in a row without a monitoring message
    _outage = False  # cycles were missed; fade out before fading in again
    _last_time = 0.0  # context time of the last update

    def _initialize(self, context, discrete_state):
        x = self._context_state(context)
        # What was built before the session is long-lived (see _freeze_gc).
        self._freeze_gc()
        self._pending = None
        deadline = time.perf_counter() + self._config.startup_timeout
        _log.info(
            "FRI: waiting up to %.1f s on %s:%d for the robot to reach COMMANDING_ACTIVE",
            self._config.startup_timeout,
            *self.local_address(),
        )
        while True:
            remaining = deadline - time.perf_counter()
            if remaining <= 0.0 or self._closed:
                self._report_no_commanding(x)
                break
            received = self._receive(x, context.get_time(), min(remaining, self._config.receive_timeout))
            if received is None:
                continue
            self._use(x, received[0], time.perf_counter())
            self._pending = received
            if received[0].session_state == SessionState.COMMANDING_ACTIVE:
                break  # answered by the first periodic update, with the controller's torque
            self._reply(x, np.zeros(_J))
        self._last_time = context.get_time()
        self._store(x, discrete_state)

    def _store(self, x: np.ndarray, discrete_state) -> None:
        self._write_state(x, discrete_state)
        self._written = x.tobytes()
        self._live = x

    def _state(self, context) -> np.ndarray:
        """The state to continue from: the Context's, with the bookkeeping of the replies sent since.

        A publish event cannot write the Context, so :meth:`_answer` updates
        the client's copy of the state (``_live``), and the next update takes
        it from there, as long as the Context still holds what the last update
        wrote (else the Context was set from outside: it wins).
        """
        x = self._context_state(context)
        if self._live is not None and x.tobytes() == self._written:
            return self._live.copy()
        return x

    def _torque_input(self, context) -> Optional[np.ndarray]:
        if not self._input.HasValue(context):
            return None
        return np.array(self._input.Eval(context), copy=True)

    def _answer(self, context):
        """Publish event: answer the message the last update received, with the controller's torque now."""
        if self._pending is None or self._live is None:
            return
        self._reply(self._live, self._torque_input(context))

    def _update(self, context, discrete_state):
        x = self._state(context)
        if self._pending is not None:
            # Not answered by a publish event (publishing disabled): answer it now.
            self._reply(x, self._torque_input(context))
        received = self._receive(x, context.get_time(), self._config.receive_timeout)
        if received is None:
            x[_STATUS["missed"]] += 1
            self.silent_updates += 1
            if x[_HAVE]:
                x[_STATUS["fault"]] = 1.0
                # Nothing to answer, so nothing to fade now; the gate is held
                # and, once messages come back, faded out and in again.
                self._outage = True
            self._rate(
                logging.WARNING,
                "missed",
                "FRI: no monitoring message within %.0f ms; holding the last measurement",
                1e3 * self._config.receive_timeout,
            )
        else:
            self.silent_updates = 0
            self._use(x, received[0], time.perf_counter())
            self._pending = received
        self._last_time = context.get_time()
        self._store(x, discrete_state)
