"""The FRI client's receive side: the newest usable monitoring message of a tick, and its measurement.

:class:`ReceiveSide` is a mixin of ``stations/fri/client.py``'s ``FriClient``
(it works on the client's discrete state layout, ``stations/fri/records.py``,
and its socket reader, codec, counters and received log).  Each tick it drains
the socket and keeps the newest message that is newer than the last used one,
counting on the way what the ``fri_status`` output reports: datagrams from a
foreign address, malformed ones, duplicates and old ones (``stale``),
sequence-counter gaps (``lost``; a gap filled later counts as ``reordered``
instead), messages superseded before they were answered (``skipped``), new
robot sessions (``restarts``) and samples the plausibility checks of
``stations/fri/checks.py`` drop (``implausible``); every decoded message gets a
row in the received log with its disposition.  The message used is then stored
in the state: positions, the filtered velocity and position, torques, session
state and quality (with their changes logged).  The reactions to what it finds
are listed in ``stations/fri/station.py``.
"""

from __future__ import annotations

import logging
import math
import time

import numpy as np

from drake_energy_ctrl.stations.fri.codec import (
    ConnectionQuality,
    FriDecodeError,
    MonitoringMessage,
    SessionState,
)
from drake_energy_ctrl.stations.fri.records import (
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
    _TS_NSEC,
    _TS_SEC,
    _V,
    IMPLAUSIBLE,
    LOG_SCALARS,
    LOG_VECTORS,
    SKIPPED,
    STALE,
    USED,
    _J,
    _log,
    seq_diff,
)

_DISPOSITION = LOG_SCALARS.index("disposition")


class ReceiveSide:
    """Receives, checks and counts monitoring messages (``_receive``) and stores the one used (``_use``)."""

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
