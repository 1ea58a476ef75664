"""The FRI client: the LeafSystem that talks to the robot controller over UDP, one exchange per tick.

``FriClient`` receives the robot's monitoring message, checks it, answers it
with the torque command, and keeps the gate, counters and log of the session;
``stations/fri/station.py`` wraps it as a station with the common ports and
lists its safe reactions to every fault.  Its ports, state and events are
``stations/fri/client_base.py``'s (shared with the client on the compiled core).
"""

from __future__ import annotations

import collections
import logging
import math
import socket
import time
from typing import Optional

import numpy as np

from drake_energy_ctrl.stations.fri.codec import (
    ConnectionQuality,
    FriDecodeError,
    MonitoringMessage,
    SessionState,
    make_codec,
)
from drake_energy_ctrl.stations.fri.client_base import FriClientBase
from drake_energy_ctrl.stations.fri.config import FriConfig
from drake_energy_ctrl.stations.fri.udp import DatagramReader
from drake_energy_ctrl.stations.fri.checks import SampleChecks, iiwa_limits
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


_DISPOSITION = LOG_SCALARS.index("disposition")


class FriClient(SampleChecks, ReplySide, FriClientBase):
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

    # ------------------------------------------------------------------ receive
    def _receive(self, x: np.ndarray, context_time: float, timeout: float):
        """Wait up to ``timeout`` for a newer monitoring message; return (message, address, slot).

        Drains whatever else is queued and keeps the newest.  Updates the
        counters in ``x``; returns None when nothing usable came.
        """
        if self._closed:
            return None
        deadline = time.perf_counter() + timeout
        best = None
        while True:
            if best is None:
                remaining = deadline - time.perf_counter()
                if remaining <= 0.0 or not self._reader.wait(remaining):
                    if time.perf_counter() >= deadline:
                        return None
                    continue
            try:
                data, address, now = self._reader.read()
            except (BlockingIOError, InterruptedError):
                if best is not None or time.perf_counter() >= deadline:
                    return best
                continue
            except OSError as error:  # e.g. an ICMP error surfaced on recvfrom
                self._rate(logging.WARNING, "oserror", "FRI receive failed: %s", error)
                if time.perf_counter() >= deadline:
                    return best
                continue
            if self._host is not None and address[0] != self._host:
                x[_STATUS["foreign"]] += 1
                self._rate(
                    logging.WARNING,
                    "foreign",
                    "FRI: dropped a datagram from %s:%d (expected %s)",
                    address[0],
                    address[1],
                    self._host,
                )
                continue
            try:
                message = self._codec.decode_monitoring(data)
                if message.session_state is None:
                    raise FriDecodeError("no connectionInfo")
                if message.session_state != SessionState.IDLE and message.measured_joint_position is None:
                    raise FriDecodeError("no measuredJointPosition")
            except FriDecodeError as error:
                x[_STATUS["malformed"]] += 1
                self._malformed.append((now, bytes(data), str(error)))
                self._rate(
                    logging.WARNING, "malformed", "FRI: dropped a malformed datagram of %d bytes: %s", len(data), error
                )
                continue
            x[_STATUS["received"]] += 1
            have = x[_HAVE] > 0
            reference = best[0] if best is not None else None
            ref_seq = reference.sequence_counter if reference is not None else (int(x[_SEQ]) if have else None)
            diff = seq_diff(message.sequence_counter, ref_seq) if ref_seq is not None else 1
            slot = self._log.append(self._log_row(message, now, context_time, STALE))
            if diff <= 0 and self._is_restart(x, message, reference):
                x[_STATUS["restarts"]] += 1
                self._rate(
                    logging.WARNING,
                    "restart",
                    "FRI: new robot session recognised (sequence counter %d -> %d, state %s)",
                    ref_seq,
                    message.sequence_counter,
                    SessionState(message.session_state).name,
                )
                x[_HAVE] = 0.0
                self._missing.clear()
                self._multiplier_ref = None
                if best is not None:
                    x[_STATUS["skipped"]] += 1
                    best[2][0][best[2][1], _DISPOSITION] = SKIPPED
                best, have, diff = None, False, 1
            elif diff <= 0:
                if self._missing.pop(message.sequence_counter & 0xFFFFFFFF, None) is not None:
                    # It was counted lost when the newer one came: it is reordered instead.
                    x[_STATUS["lost"]] -= 1
                    x[_STATUS["reordered"]] += 1
                    self._rate(
                        logging.WARNING,
                        "reordered",
                        "FRI: ignored message %d, reordered (after %d)",
                        message.sequence_counter,
                        ref_seq,
                    )
                elif self._later(message, x, reference):
                    # Older counter, later time: no reordering, and no new session either.
                    x[_STATUS["implausible"]] += 1
                    slot[0][slot[1], _DISPOSITION] = IMPLAUSIBLE
                    self._rate(
                        logging.WARNING,
                        "implausible",
                        "FRI: dropped implausible message %d: "
                        "sequence counter went back (last %d) without a new session",
                        message.sequence_counter,
                        ref_seq,
                    )
                else:
                    x[_STATUS["stale"]] += 1
                    self._rate(
                        logging.WARNING,
                        "stale",
                        "FRI: ignored a duplicate/old message %d (last %d)",
                        message.sequence_counter,
                        ref_seq,
                    )
                continue
            reason = self._implausible(x, message, have)
            if reason is not None:
                x[_STATUS["implausible"]] += 1
                slot[0][slot[1], _DISPOSITION] = IMPLAUSIBLE
                self._rate(
                    logging.WARNING,
                    "implausible",
                    "FRI: dropped implausible message %d: %s",
                    message.sequence_counter,
                    reason,
                )
                continue
            if best is not None:
                x[_STATUS["skipped"]] += 1
                best[2][0][best[2][1], _DISPOSITION] = SKIPPED
                self._rate(
                    logging.WARNING,
                    "skipped",
                    "FRI: message %d superseded by %d before it was answered (client too slow)",
                    best[0].sequence_counter,
                    message.sequence_counter,
                )
            if ref_seq is not None and 1 < diff < 1000:
                x[_STATUS["lost"]] += diff - 1
                for missing in range(ref_seq + 1, ref_seq + diff):
                    self._missing[missing & 0xFFFFFFFF] = True
                while len(self._missing) > 256:
                    self._missing.popitem(last=False)
                self._rate(
                    logging.WARNING,
                    "lost",
                    "FRI: %d monitoring message(s) lost before %d",
                    diff - 1,
                    message.sequence_counter,
                )
            slot[0][slot[1], _DISPOSITION] = USED
            best = (message, address, slot)

    def _log_row(self, m: MonitoringMessage, now, context_time, disposition) -> np.ndarray:
        row = np.full(len(LOG_SCALARS) + _J * len(LOG_VECTORS), np.nan)
        row[:8] = (
            now,
            context_time,
            m.sequence_counter,
            m.reflected_sequence_counter,
            m.session_state,
            m.quality,
            m.time if m.time is not None else np.nan,
            disposition,
        )
        base = len(LOG_SCALARS)
        for i, values in enumerate(
            (m.measured_joint_position, m.measured_torque, m.external_torque, m.ipo_joint_position, m.commanded_torque)
        ):
            if values is not None:
                row[base + i * _J : base + (i + 1) * _J] = values
        return row

    def _use(self, x: np.ndarray, message: MonitoringMessage, now: float) -> None:
        """Store a new measurement in ``x``: positions, filtered velocity, torques, state."""
        config = self._config
        x[_STATUS["used"]] += 1
        old_state, old_quality = int(x[_SESSION]), int(x[_QUALITY])
        have = x[_HAVE] > 0
        gap = seq_diff(message.sequence_counter, x[_SEQ]) if have else 1
        if self._last_rx_wall is not None and now - self._last_rx_wall > config.late_factor * self._h:
            x[_STATUS["late"]] += 1
            self._rate(
                logging.WARNING,
                "late",
                "FRI: monitoring message %d arrived %.1f ms after the previous one",
                message.sequence_counter,
                1e3 * (now - self._last_rx_wall),
            )
        self._last_rx_wall = now

        if message.measured_joint_position is not None:
            q = message.measured_joint_position
            dt = None
            if have and message.timestamp is not None:
                dt = (message.timestamp[0] - x[_TS_SEC]) + 1e-9 * (message.timestamp[1] - x[_TS_NSEC])
            if dt is None or not dt > 0.0:
                period = 1e-3 * message.send_period_ms if message.send_period_ms else self._h
                dt = max(gap, 1) * period
            if have:
                v_raw = (q - x[_Q]) / dt
                fc = config.velocity_filter_cutoff
                a = 1.0 - math.exp(-2.0 * math.pi * fc * dt) if fc > 0 else 1.0
                x[_V] += a * (v_raw - x[_V])
                b = 1.0 - math.exp(-2.0 * math.pi * config.position_filter_cutoff * dt)
                x[_QF] += b * (q - x[_QF])
            else:
                x[_V] = 0.0
                x[_QF] = q
            x[_Q] = q
            x[_HAVE] = 1.0
        if message.measured_torque is not None:
            x[_TAU] = config.measured_torque_sign * message.measured_torque
        if message.external_torque is not None:
            x[_TAU_EXT] = message.external_torque
        if message.ipo_joint_position is not None:
            x[_IPO] = message.ipo_joint_position
        if message.timestamp is not None:
            x[_TS_SEC], x[_TS_NSEC] = message.timestamp
        x[_SEQ] = message.sequence_counter
        x[_SESSION] = message.session_state
        x[_QUALITY] = message.quality

        state, quality = SessionState(message.session_state), ConnectionQuality(message.quality)
        if state != old_state or not have:
            level = logging.WARNING if old_state == SessionState.COMMANDING_ACTIVE and have else logging.INFO
            _log.log(
                level, "FRI session state %s -> %s", SessionState(old_state).name if have else "(none)", state.name
            )
        if quality != old_quality and have:
            level = logging.WARNING if quality < config.min_quality <= old_quality else logging.INFO
            _log.log(level, "FRI connection quality %s -> %s", ConnectionQuality(old_quality).name, quality.name)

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
