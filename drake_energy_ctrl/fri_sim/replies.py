"""The robot side's book of replies: when each monitoring message left, when its reply came, on time or not.

``fri_sim/robot.py`` keeps one :class:`ReplyBook` per session.  A message is
*on time* when a valid reply to it (or, with receive multiplier N, to one of
the N messages up to it) reached the robot within ``deadline`` of the moment
the robot sent it (one tick of wall time, or robot time in lockstep).  The
verdict waits until the deadline has passed, so a reply that comes in time is
never counted missed because the robot's own loop was late to look, and a
message the robot sent late (its loop stalled) is judged from when it left,
not from when it was due.  Arrival times are the kernel's receive time stamps
where the platform has them (``fri_sim/link.py``), so a busy robot loop does
not make a reply look late either.

Memory is bounded: entries older than ``keep`` messages are forgotten.
"""

import collections
from typing import Optional


class ReplyBook:
    """Send times, first valid replies and on-time verdicts of monitoring messages, by sequence counter."""

    def __init__(self, deadline: float, multiplier: int = 1, keep: int = 400):
        self.deadline = float(deadline)
        self.multiplier = max(1, int(multiplier))
        self.keep = max(int(keep), 4 * self.multiplier)
        self.sent_at = {}  # seq -> when the robot sent it (its deadline runs from here)
        self.wire_at = {}  # seq -> when the datagram went on the wire (latency runs from here)
        self.active = {}  # seq -> sent while COMMANDING_ACTIVE?
        self.arrival = {}  # seq -> arrival of the first valid reply reflecting it
        self.latencies = []  # arrival - wire time of each answered message, s
        self.active_flags = []  # was that message sent while COMMANDING_ACTIVE?
        self._unjudged = collections.deque()  # seqs sent and not judged yet, oldest first
        self._order = collections.deque()  # every seq recorded, oldest first (for forgetting)

    def sent(self, seq: int, now: float, active: bool) -> None:
        """The robot sent message ``seq`` at ``now`` (before any injected delay)."""
        self.sent_at[seq] = now
        self.active[seq] = active
        self._unjudged.append(seq)
        self._order.append(seq)
        while len(self._order) > self.keep:
            old = self._order.popleft()
            for table in (self.sent_at, self.wire_at, self.active, self.arrival):
                table.pop(old, None)

    def on_wire(self, seq: int, now: float) -> None:
        """The datagram of message ``seq`` (or its first copy) left at ``now``."""
        self.wire_at.setdefault(seq, now)

    def replied(self, seq: int, arrival: float) -> bool:
        """A valid reply reflecting ``seq`` reached the robot at ``arrival``; True if it is the first."""
        if seq not in self.sent_at or seq in self.arrival:
            return False
        self.arrival[seq] = arrival
        wire = self.wire_at.get(seq, self.sent_at[seq])
        self.latencies.append(arrival - wire)
        self.active_flags.append(self.active.get(seq, False))
        return True

    def covered(self, seq: int, by: Optional[float] = None) -> bool:
        """Was one of the ``multiplier`` messages up to ``seq`` answered (by time ``by``, if given)?"""
        for j in range(seq - self.multiplier + 1, seq + 1):
            arrival = self.arrival.get(j)
            if arrival is not None and (by is None or arrival <= by):
                return True
        return False

    def judge(self, now: float, *, wait: bool = True) -> list:
        """On-time verdicts (True/False, oldest first) of the messages that can be judged at ``now``.

        A message is judged once its deadline has passed, or at once when it
        was answered in time.  ``wait=False`` judges every message sent so far
        (lockstep: the tick already waited for the reply).
        """
        verdicts = []
        while self._unjudged:
            seq = self._unjudged[0]
            sent = self.sent_at.get(seq)
            if sent is None:  # forgotten before it was judged: it was not answered in time
                self._unjudged.popleft()
                verdicts.append(False)
                continue
            due = sent + self.deadline
            if not wait:
                verdicts.append(self.covered(seq))
            elif self.covered(seq, by=due):
                verdicts.append(True)
            elif now >= due:
                verdicts.append(False)
            else:
                break
            self._unjudged.popleft()
        return verdicts
