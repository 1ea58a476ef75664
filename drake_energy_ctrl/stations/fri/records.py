"""The FRI client's records: port names, status counters, state layout, the receive log, rate-limited logging.

Shared by ``stations/fri/client.py`` (the LeafSystem that talks to the
robot) and its mixins, ``stations/fri/core_client.py`` (the client on the
compiled core), ``stations/fri/client_base.py`` (the ports both declare) and
``stations/fri/station.py`` (the station around them).
"""

from __future__ import annotations

import collections
import logging
import time

import numpy as np

from drake_energy_ctrl.stations.fri.codec import NUM_JOINTS, SessionState

_log = logging.getLogger("drake_energy_ctrl.stations.fri.station")

#: FRI-only output port names (beyond stations.interface).
SESSION_STATE = "session_state"
CONNECTION_QUALITY = "connection_quality"
TORQUE_SCALE = "torque_scale"
TORQUE_SENT = "torque_sent"
FRI_STATUS = "fri_status"

#: Entries of the ``fri_status`` output, in order (counts since construction,
#: except ``fault`` which is 1.0 while a fault condition closes the gate).
FRI_STATUS_FIELDS = (
    "received",  # monitoring messages decoded (used or not)
    "used",  # messages whose measurement was used
    "sent",  # command messages sent
    "missed",  # updates without any new message within receive_timeout
    "late",  # messages arriving more than late_factor periods after the previous
    "lost",  # sequence-counter gaps (robot messages never seen, less the reordered ones)
    "stale",  # duplicates and other messages not newer than the last used
    "skipped",  # older messages superseded by a newer queued one
    "malformed",  # datagrams rejected by the codec or incomplete
    "foreign",  # datagrams from an address other than FriConfig.host
    "bad_input",  # updates with a non-finite torque_commanded
    "fault",  # 1.0 while a fault condition holds the gate closed
    "implausible",  # decoded messages dropped by the plausibility checks
    "reordered",  # messages that arrived after a newer one (once each; not lost, not stale)
    "restarts",  # new robot sessions recognised (counter back to a small value while monitoring)
    "overruns",  # replies that left more than one send period after their message arrived (watchdog)
)

# Discrete state layout.
_J = NUM_JOINTS
_Q, _V, _TAU, _TAU_EXT, _IPO, _QF, _TAU_SENT = (slice(i * _J, (i + 1) * _J) for i in range(7))
_SESSION = 7 * _J
_QUALITY = _SESSION + 1
_GATE = _SESSION + 2
_TS_SEC = _SESSION + 3
_TS_NSEC = _SESSION + 4
_HAVE = _SESSION + 5  # 1.0 once a measurement was used
_SEQ = _SESSION + 6  # sequence counter of the last used message
_STATUS0 = _SESSION + 7
_STATUS = {name: _STATUS0 + i for i, name in enumerate(FRI_STATUS_FIELDS)}
_STATE_SIZE = _STATUS0 + len(FRI_STATUS_FIELDS)

_COMMANDING = (SessionState.COMMANDING_WAIT, SessionState.COMMANDING_ACTIVE)

#: Columns of :meth:`FriClient.received_log` (scalars first, then 7-vectors).
LOG_SCALARS = (
    "wall_time",
    "context_time",
    "sequence_counter",
    "reflected_sequence_counter",
    "session_state",
    "quality",
    "robot_time",
    "disposition",
    "reply_sequence_counter",
    "reply_wall_time",
)
LOG_VECTORS = (
    "position_measured",
    "torque_measured",
    "torque_external",
    "ipo_position",
    "torque_commanded_robot",
    "torque_sent",
)
#: ``disposition`` values of the log.
USED, SKIPPED, STALE, IMPLAUSIBLE = 0, 1, 2, 3


class _RateLimited:
    """Log a repeated condition at most once per ``interval`` seconds, with a count."""

    def __init__(self, interval: float = 1.0):
        self._interval = interval
        self._last = {}
        self._suppressed = collections.Counter()

    def __call__(self, level, key, message, *args):
        now = time.monotonic()
        last = self._last.get(key)
        if last is not None and now - last < self._interval:
            self._suppressed[key] += 1
            return
        self._last[key] = now
        suppressed = self._suppressed.pop(key, 0)
        if suppressed:
            message += f" ({suppressed} more since the last report)"
        _log.log(level, message, *args)


class ReceivedLog:
    """A bounded-in-time but complete record of received monitoring messages.

    Rows are kept in chunks; once more than ``max_rows`` are stored, the oldest
    whole chunk is dropped.  One row per decoded monitoring message.
    """

    _CHUNK = 4096

    def __init__(self, max_rows: int):
        self._columns = len(LOG_SCALARS) + _J * len(LOG_VECTORS)
        self._max_rows = max(int(max_rows), self._CHUNK)
        self._chunks = collections.deque()
        self._fill = self._CHUNK  # rows used in the last chunk
        self.dropped = 0

    def append(self, row: np.ndarray):
        if self._fill == self._CHUNK:
            self._chunks.append(np.full((self._CHUNK, self._columns), np.nan))
            self._fill = 0
            while (len(self._chunks) - 1) * self._CHUNK > self._max_rows:
                self._chunks.popleft()
                self.dropped += self._CHUNK
        chunk = self._chunks[-1]
        chunk[self._fill] = row
        self._fill += 1
        return chunk, self._fill - 1

    def __len__(self):
        if not self._chunks:
            return 0
        return (len(self._chunks) - 1) * self._CHUNK + self._fill

    def as_dict(self, since: int = 0) -> dict:
        """The rows as named columns; ``since``: only rows from this index on (counted from the first row ever)."""
        start = max(0, int(since) - self.dropped)
        parts, offset = [], 0
        for i, chunk in enumerate(self._chunks):
            rows = self._fill if i == len(self._chunks) - 1 else self._CHUNK
            if offset + rows > start:
                parts.append(chunk[max(0, start - offset) : rows])
            offset += rows
        data = np.concatenate(parts) if parts else np.zeros((0, self._columns))
        out = {name: data[:, i].copy() for i, name in enumerate(LOG_SCALARS)}
        base = len(LOG_SCALARS)
        for i, name in enumerate(LOG_VECTORS):
            out[name] = data[:, base + i * _J : base + (i + 1) * _J].copy()
        return out


def timestamp_diff(new, old_sec, old_nsec) -> float:
    """Seconds from (old_sec, old_nsec) to the time stamp ``new`` = (sec, nanosec)."""
    return (new[0] - old_sec) + 1e-9 * (new[1] - old_nsec)


def seq_diff(new: int, old: int) -> int:
    """new - old as a signed difference of uint32 counters."""
    d = (int(new) - int(old)) & 0xFFFFFFFF
    return d - (1 << 32) if d >= (1 << 31) else d
