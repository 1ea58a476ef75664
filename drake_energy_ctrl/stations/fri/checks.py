"""Plausibility of received FRI samples: new robot sessions, time stamps, joint range and speed.

:class:`SampleChecks` is a mixin of ``stations/fri/client.py``'s ``FriClient``
(it reads the client's discrete state layout from ``stations/fri/records.py``
and the joint limits set up in its constructor); the reactions to what it
finds are listed in ``stations/fri/station.py``.
"""

from __future__ import annotations

import functools
from typing import Optional

import numpy as np

from drake_energy_ctrl.stations.fri.codec import MonitoringMessage, SessionState
from drake_energy_ctrl.stations.fri.records import _HAVE, _Q, _SEQ, _TS_NSEC, _TS_SEC, seq_diff, timestamp_diff


@functools.lru_cache(maxsize=1)
def iiwa_limits():
    """The iiwa 7 joint limits, as parsed from the project's model (rad, rad/s)."""
    from drake_energy_ctrl.robot.model import joint_limits, make_controller_plant

    limits = joint_limits(make_controller_plant())
    return limits.lower.copy(), limits.upper.copy(), limits.velocity.copy()


class SampleChecks:
    """Checks of a decoded monitoring message against the last used one (needs ``_lower``, ``_upper``, ``_speed``, ``_h``)."""

    def _is_restart(self, x: np.ndarray, message: MonitoringMessage, reference) -> bool:
        """Is a message whose counter is not newer than the reference the start of a new session?

        Yes if the robot is monitoring (a session starts in MONITORING_WAIT or
        MONITORING_READY) and its time stamp is later than the reference's: a
        reordered or duplicated message is older in both counter and time.
        Without time stamps, a counter more than 1000 back.
        """
        if message.session_state not in (SessionState.MONITORING_WAIT, SessionState.MONITORING_READY):
            return False
        if reference is None and not x[_HAVE]:
            return False
        later = self._later(message, x, reference)
        if later is None:
            ref_seq = reference.sequence_counter if reference is not None else int(x[_SEQ])
            return seq_diff(message.sequence_counter, ref_seq) < -1000
        return later

    @staticmethod
    def _later(message: MonitoringMessage, x: np.ndarray, reference) -> Optional[bool]:
        """Is the message's time stamp later than the reference's (or the last used)?  None: unknown."""
        if reference is not None:
            ref_ts = reference.timestamp
        else:
            ref_ts = (x[_TS_SEC], x[_TS_NSEC]) if x[_HAVE] and (x[_TS_SEC] or x[_TS_NSEC]) else None
        if message.timestamp is None or ref_ts is None:
            return None
        return timestamp_diff(message.timestamp, *ref_ts) > 0.0

    def _implausible(self, x: np.ndarray, message: MonitoringMessage, have: bool) -> Optional[str]:
        """Why a decoded message newer than the last used one cannot be a real measurement, or None.

        Checked against the last used message (the robot's own clock): the
        measured position finite and within the joint range (plus
        ``joint_range_margin``); the time stamp later than the last one and
        consistent with the sequence counter (robot time advanced by the
        counter's step times the send period, within half a period); the
        position moved no farther than ``speed_limit_factor`` x the joint's
        velocity limit allows in the elapsed robot time.
        """
        q = message.measured_joint_position
        if q is not None:
            q = np.asarray(q, dtype=float)
            if not np.all(np.isfinite(q)):
                return "measuredJointPosition is not finite"
            outside = (q < self._lower) | (q > self._upper)
            if np.any(outside):
                j = int(np.argmax(outside))
                return f"joint {j + 1} at {q[j]:.4f} rad is outside its range"
        if not have:
            return None
        diff = seq_diff(message.sequence_counter, x[_SEQ])
        period = 1e-3 * message.send_period_ms if message.send_period_ms else self._h
        dt = diff * period
        if message.timestamp is not None and (x[_TS_SEC] or x[_TS_NSEC]):
            dt = timestamp_diff(message.timestamp, x[_TS_SEC], x[_TS_NSEC])
            if not dt > 0.0:
                return f"time stamp not later than the last one ({1e3 * dt:.3f} ms)"
            if abs(dt - diff * period) > 0.5 * period:
                return (
                    f"time stamp advanced {1e3 * dt:.3f} ms for a counter step of {diff} ({1e3 * period:.0f} ms each)"
                )
        if q is not None:
            jump = np.abs(q - x[_Q])
            allowed = self._speed * dt + 1e-9
            if np.any(jump > allowed):
                j = int(np.argmax(jump - allowed))
                return f"joint {j + 1} moved {jump[j]:.5f} rad in {1e3 * dt:.3f} ms (at most {allowed[j]:.5f} rad)"
        return None
