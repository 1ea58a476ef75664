"""Fault injection for the robot-side FRI simulator (``fri-sim``).

:class:`FaultConfig` says what goes wrong on the link between the simulated
robot controller and the client; :class:`FaultInjector` applies it to every
datagram the simulator sends (the *downlink*: monitoring messages, robot ->
client) and receives (the *uplink*: command messages, client -> robot).  All
randomness comes from ``random.Random(seed)`` (one stream per direction), so a
run with the same seed and the same traffic injects the same faults.

Times (``disconnect_at``, ``reconnect_at``, ``start_at``) are seconds of session
time; the latencies (``delay``, ``jitter``, ``reply_delay``) are seconds on the
simulator's clock: wall-clock time, or robot time when fri-sim runs in
lockstep (then a run with faults is the same however busy the machine is:
what the client sees depends on the seed and the robot's ticks alone).
"""

import dataclasses
import heapq
import math
import random
from typing import Callable, Optional

#: Kinds of malformed datagram the injector can substitute for a good one.
MALFORMED_KINDS = ("truncate", "random", "bitflip", "wrong_id")


@dataclasses.dataclass
class FaultConfig:
    """Faults to inject; the default injects nothing.  Rates are per datagram, 0..1."""

    # Seed of the injector's random streams.
    seed: int = 0

    # Inject the random faults below only from this session time on, s (lets
    # the session reach COMMANDING_ACTIVE first).  The disconnect has its own time.
    start_at: float = 0.0

    # Probability that a monitoring message (robot -> client) is lost.
    loss_rate: float = 0.0

    # Probability that a command reply (client -> robot) is lost.
    reply_loss_rate: float = 0.0

    # Fixed extra latency of each monitoring message, s.
    delay: float = 0.0

    # Extra latency of each monitoring message drawn uniformly from [0, jitter], s
    # (so messages can overtake each other when jitter > send period).
    jitter: float = 0.0

    # Fixed extra latency of each command reply before the robot sees it, s.
    reply_delay: float = 0.0

    # Probability that a monitoring message is sent twice (back to back).
    duplicate_rate: float = 0.0

    # Probability that a monitoring message is held back and sent right after
    # the next one (the pair arrives swapped).
    reorder_rate: float = 0.0

    # Probability that a monitoring message is replaced by malformed bytes
    # (the good message is lost), of a kind drawn from malformed_kinds.
    malformed_rate: float = 0.0

    # Kinds used for malformed_rate: "truncate" (cut short), "random" (random
    # bytes), "bitflip" (a few bytes changed), "wrong_id" (a valid message with
    # the command message identifier).
    malformed_kinds: list[str] = dataclasses.field(default_factory=lambda: list(MALFORMED_KINDS))

    # Cut the link in both directions from this time on, s; negative: never.
    disconnect_at: float = -1.0

    # Restore the link at this time, s; negative (or <= disconnect_at): never.
    reconnect_at: float = -1.0

    def validate(self) -> None:
        for name in ("loss_rate", "reply_loss_rate", "duplicate_rate", "reorder_rate", "malformed_rate"):
            value = getattr(self, name)
            if not 0.0 <= value <= 1.0:
                raise ValueError(f"faults.{name} must be a probability in [0, 1], got {value}")
        for name in ("delay", "jitter", "reply_delay"):
            value = getattr(self, name)
            if not (value >= 0.0 and math.isfinite(value)):
                raise ValueError(f"faults.{name} must be >= 0 s, got {value}")
        unknown = set(self.malformed_kinds) - set(MALFORMED_KINDS)
        if unknown or (self.malformed_rate > 0 and not self.malformed_kinds):
            raise ValueError(
                f"faults.malformed_kinds must be a non-empty subset of {MALFORMED_KINDS}, got {self.malformed_kinds}"
            )

    @property
    def any(self) -> bool:
        """True if this configuration injects anything at all."""
        return (
            self.loss_rate > 0
            or self.reply_loss_rate > 0
            or self.delay > 0
            or self.jitter > 0
            or self.reply_delay > 0
            or self.duplicate_rate > 0
            or self.reorder_rate > 0
            or self.malformed_rate > 0
            or self.disconnect_at >= 0
        )


@dataclasses.dataclass
class FaultCounts:
    """What the injector did, datagram by datagram."""

    lost: int = 0
    replies_lost: int = 0
    delayed: int = 0
    replies_delayed: int = 0
    duplicated: int = 0
    reordered: int = 0
    malformed: int = 0
    disconnected: int = 0  # datagrams dropped (either direction) while the link was cut


class FaultInjector:
    """Applies a :class:`FaultConfig` to the simulator's datagrams.

    Usage: the simulator hands every outgoing monitoring datagram to
    :meth:`send` and every received reply to :meth:`receive`, each with a tag
    of its own (e.g. the sequence counter); both queue what survives with the
    time it is due.  :meth:`pop_sends` / :meth:`pop_receives` return
    ``(due, datagram, tag)`` for what is due now (a malformed substitute keeps
    its tag, a duplicate repeats it), and :meth:`next_due` tells the
    simulator's wait loop when to look again.  Times are seconds on the simulator's clock
    (``time.perf_counter()`` based), ``session_time`` seconds since the session
    started.
    """

    def __init__(self, config: Optional[FaultConfig] = None):
        self.config = config if config is not None else FaultConfig()
        self.config.validate()
        self._down_rng = random.Random(self.config.seed)
        self._up_rng = random.Random(self.config.seed + 1_000_003)
        self._down: list = []  # heap of (due, order, datagram)
        self._up: list = []
        self._order = 0
        self._held: Optional[tuple] = None  # reorder: (datagram, tag) waiting for the next one
        self.counts = FaultCounts()
        self.substituted: set = set()  # tags whose datagram was replaced by malformed bytes

    def disconnected(self, session_time: float) -> bool:
        """True while the link is cut."""
        c = self.config
        if c.disconnect_at < 0 or session_time < c.disconnect_at:
            return False
        return not (c.reconnect_at > c.disconnect_at and session_time >= c.reconnect_at)

    def _push(self, heap, due, datagram, tag):
        self._order += 1
        heapq.heappush(heap, (due, self._order, datagram, tag))

    def _malformed(self, datagram: bytes, wrong_id: Optional[Callable[[], bytes]]) -> bytes:
        rng = self._down_rng
        kinds = list(self.config.malformed_kinds)
        if wrong_id is None and "wrong_id" in kinds and len(kinds) > 1:
            kinds.remove("wrong_id")
        kind = rng.choice(kinds)
        if kind == "wrong_id" and wrong_id is not None:
            return wrong_id()
        if kind == "truncate" and len(datagram) > 1:
            # Cut inside the message, never at its end.
            return datagram[: rng.randrange(1, len(datagram))]
        if kind == "bitflip" and datagram:
            data = bytearray(datagram)
            for _ in range(rng.randint(1, 4)):
                data[rng.randrange(len(data))] ^= 1 << rng.randrange(8)
            return bytes(data)
        return bytes(rng.randrange(256) for _ in range(rng.randint(1, 64)))

    def send(
        self, datagram: bytes, now: float, session_time: float, wrong_id: Optional[Callable[[], bytes]] = None, tag=None
    ) -> None:
        """Queue one monitoring datagram; ``wrong_id()`` builds the "wrong_id" variant."""
        c, rng, counts = self.config, self._down_rng, self.counts
        if self.disconnected(session_time):
            counts.disconnected += 1
            return
        if session_time < c.start_at:
            self._push(self._down, now, datagram, tag)
            return
        if c.loss_rate > 0 and rng.random() < c.loss_rate:
            counts.lost += 1
            return
        if c.malformed_rate > 0 and rng.random() < c.malformed_rate:
            counts.malformed += 1
            datagram = self._malformed(datagram, wrong_id)
            self.substituted.add(tag)
        latency = c.delay + (rng.uniform(0.0, c.jitter) if c.jitter > 0 else 0.0)
        if latency > 0:
            counts.delayed += 1
        copies = 1
        if c.duplicate_rate > 0 and rng.random() < c.duplicate_rate:
            counts.duplicated += 1
            copies = 2
        batch = [(datagram, tag)] * copies
        if self._held is not None:
            batch.append(self._held)  # the held one goes after this one: swapped
            self._held = None
        elif c.reorder_rate > 0 and rng.random() < c.reorder_rate:
            counts.reordered += 1
            self._held = (datagram, tag)
            batch = batch[1:]
        for item, item_tag in batch:
            self._push(self._down, now + latency, item, item_tag)

    def receive(self, datagram: bytes, now: float, session_time: float, tag=None) -> None:
        """Queue one received reply for the robot to see when it is due."""
        c, counts = self.config, self.counts
        if self.disconnected(session_time):
            counts.disconnected += 1
            return
        if session_time < c.start_at:
            self._push(self._up, now, datagram, tag)
            return
        if c.reply_loss_rate > 0 and self._up_rng.random() < c.reply_loss_rate:
            counts.replies_lost += 1
            return
        if c.reply_delay > 0:
            counts.replies_delayed += 1
        self._push(self._up, now + c.reply_delay, datagram, tag)

    @staticmethod
    def _pop(heap, now):
        out = []
        while heap and heap[0][0] <= now:
            due, _, datagram, tag = heapq.heappop(heap)
            out.append((due, datagram, tag))
        return out

    def pop_sends(self, now: float) -> list:
        """``(due, datagram, tag)`` of monitoring datagrams due to go out now, in order."""
        return self._pop(self._down, now)

    def pop_receives(self, now: float) -> list:
        """``(due, datagram, tag)`` of replies due to reach the robot now, in order."""
        return self._pop(self._up, now)

    def next_due(self) -> Optional[float]:
        """Earliest due time of anything queued, or None."""
        times = [heap[0][0] for heap in (self._down, self._up) if heap]
        return min(times) if times else None
