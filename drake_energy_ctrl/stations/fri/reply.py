"""The FRI client's reply side: the torque gate, the rate-limited command, the reply datagram, the fade-out.

:class:`ReplySide` is a mixin of ``stations/fri/client.py``'s ``FriClient``
(it works on the client's discrete state layout, ``stations/fri/records.py``,
and its socket, codec and counters); what is sent in which session state is
listed in ``stations/fri/station.py``.
"""

from __future__ import annotations

import logging
import math
import time
from typing import Optional

import numpy as np

from drake_energy_ctrl.stations.fri.codec import CommandMessage, MonitoringMessage, SessionState
from drake_energy_ctrl.stations.fri.records import (
    _COMMANDING,
    _GATE,
    _HAVE,
    _Q,
    _QF,
    _STATUS,
    _TAU_SENT,
    LOG_SCALARS,
    LOG_VECTORS,
    _J,
    _log,
    seq_diff,
)

_REPLY_SEQ = LOG_SCALARS.index("reply_sequence_counter")
_REPLY_WALL = LOG_SCALARS.index("reply_wall_time")


class ReplySide:
    """Answers the pending monitoring message (``_pending``) and fades the torque out at the end."""

    # ------------------------------------------------------------------ reply
    def _position_command(self, x: np.ndarray, message: MonitoringMessage) -> np.ndarray:
        state = message.session_state
        if state in _COMMANDING:
            if self._config.joint_position_command == "measured":
                return x[_QF].copy()
            if message.ipo_joint_position is not None:
                return message.ipo_joint_position
            self._rate(
                logging.WARNING,
                "noipo",
                "FRI: no ipoData.jointPosition while commanding; sending the measured position",
            )
            return x[_Q].copy()
        if message.commanded_joint_position is not None:
            return message.commanded_joint_position
        return x[_Q].copy()

    def _step_gate(self, x: np.ndarray, open_: bool) -> None:
        ramp = self._config.torque_ramp_time
        step = 1.0 if ramp <= 0 else self._h / ramp
        x[_GATE] = min(1.0, x[_GATE] + step) if open_ else max(0.0, x[_GATE] - step)

    def _reply(self, x: np.ndarray, torque_in: Optional[np.ndarray]) -> None:
        """Answer the pending message (if any), moving the torque gate first."""
        pending, self._pending = self._pending, None
        bad_input = torque_in is not None and not np.all(np.isfinite(torque_in))
        if bad_input:
            x[_STATUS["bad_input"]] += 1
            self._rate(
                logging.ERROR,
                "badinput",
                "FRI: torque_commanded is not finite; using the last finite command and fading it out",
            )
            torque_in = np.where(np.isfinite(torque_in), torque_in, self._last_good_input)
        if torque_in is None:
            torque_in = np.zeros(_J)
        self._last_good_input = np.array(torque_in, dtype=float)
        if self._max_torque is not None:
            torque_in = np.clip(torque_in, -self._max_torque, self._max_torque)

        if pending is None:
            # A missed cycle: nothing to answer, so nothing to fade; the gate is
            # held and, once messages come back, faded out and in again.
            if x[_HAVE]:
                self._outage = True
                x[_STATUS["fault"]] = 1.0
            return
        message = pending[0]
        if message.session_state != SessionState.COMMANDING_ACTIVE:
            # The robot applies no FRI torque outside COMMANDING_ACTIVE: start
            # from zero when it comes back.
            x[_GATE] = 0.0
            self._outage = False
            x[_STATUS["fault"]] = 1.0 if (self._was_active or bad_input) else 0.0
        else:
            self._was_active = True
            healthy = message.quality >= self._config.min_quality and not bad_input and not self._outage
            self._step_gate(x, healthy)
            if self._outage and x[_GATE] == 0.0:
                self._outage = False  # faded out after the outage: may fade in again
            x[_STATUS["fault"]] = 0.0 if healthy else 1.0
        message = pending[0]
        sent_torque = None
        if message.session_state == SessionState.COMMANDING_WAIT:
            sent_torque = np.zeros(_J)
        elif message.session_state == SessionState.COMMANDING_ACTIVE:
            # Rate limit: the robot applies the last command sent (zero after
            # any other state), so step from there by at most max_torque_step.
            step = self._config.max_torque_step
            previous = x[_TAU_SENT]
            sent_torque = np.clip(x[_GATE] * torque_in, previous - step, previous + step)
        self._send_command(x, pending, sent_torque)

    def _send_command(self, x: np.ndarray, pending, sent_torque: Optional[np.ndarray]) -> bool:
        """Send the reply to ``pending`` with ``sent_torque`` (None: no torque field); True if sent."""
        message, address, slot = pending
        if message.session_state == SessionState.IDLE:
            return False
        # receiveMultiplier N: answer every N-th robot message, counted by the
        # robot's sequence counter (so a skipped or lost message does not shift
        # the phase), the first answer to the N-th message seen.
        multiplier = message.receive_multiplier or 0
        if multiplier > 1:
            if self._multiplier_ref is None:
                self._multiplier_ref = message.sequence_counter - 1
            if seq_diff(message.sequence_counter, self._multiplier_ref) < multiplier:
                return False
            self._multiplier_ref = message.sequence_counter

        command = CommandMessage(sequence_counter=self._client_seq, reflected_sequence_counter=message.sequence_counter)
        if message.session_state in _COMMANDING or self._codec.mirrors_commanded_position:
            command.joint_position = self._position_command(x, message)
        command.joint_torque = sent_torque
        try:
            datagram = self._codec.encode_command(command)
            self._sock.sendto(datagram, address)
        except (OSError, ValueError) as error:
            self._rate(logging.WARNING, "send", "FRI: could not send the command: %s", error)
            return False
        x[_TAU_SENT] = sent_torque if sent_torque is not None else 0.0
        x[_STATUS["sent"]] += 1
        chunk, row = slot
        sent_at = time.perf_counter()
        chunk[row, _REPLY_SEQ] = self._client_seq
        chunk[row, _REPLY_WALL] = sent_at
        took = sent_at - chunk[row, 0]  # since the message arrived (wall_time)
        if took > self._h:
            x[_STATUS["overruns"]] += 1
            self._rate(
                logging.WARNING,
                "overrun",
                "FRI: the reply to message %d left %.2f ms after the "
                "message arrived (more than the %.0f ms send period)",
                message.sequence_counter,
                1e3 * took,
                1e3 * self._h,
            )
        base = len(LOG_SCALARS) + LOG_VECTORS.index("torque_sent") * _J
        chunk[row, base : base + _J] = x[_TAU_SENT]
        self._client_seq = (self._client_seq + 1) & 0xFFFFFFFF
        return True

    # ------------------------------------------------------------------ fade-out
    def fade_out(self) -> int:
        """Answer the robot's next COMMANDING_ACTIVE messages with the last sent torque faded to zero.

        Called by :meth:`close` at the end of a run (after the last
        ``AdvanceTo``): without it the robot keeps applying the last torque it
        received until it gives up on the missing replies.  The torque goes
        linearly from the last sent value to zero over
        ``FriConfig.fade_out_cycles`` replies (more if ``max_torque_step``
        needs them); it stops early when no message comes within
        ``receive_timeout`` or the robot leaves COMMANDING_ACTIVE (it then
        applies no FRI torque).  Returns the number of replies sent.
        """
        x = self._live
        if self._closed or x is None or not self._was_active or self._config.fade_out_cycles <= 0:
            return 0
        x = x.copy()
        tau0 = x[_TAU_SENT].copy()
        cycles = max(
            int(self._config.fade_out_cycles), math.ceil(float(np.max(np.abs(tau0))) / self._config.max_torque_step)
        )
        sent = 0
        for i in range(1, cycles + 1):
            pending, self._pending = self._pending, None
            if pending is None:
                pending = self._receive(x, self._last_time, self._config.receive_timeout)
                if pending is None:
                    break
                self._use(x, pending[0], time.perf_counter())
            if pending[0].session_state != SessionState.COMMANDING_ACTIVE:
                break
            sent += self._send_command(x, pending, tau0 * (1.0 - i / cycles))
        _log.info("FRI: torque faded out over %d replies", sent)
        self._live = x
        return sent
