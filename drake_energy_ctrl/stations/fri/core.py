"""The compiled FRI core (``_core``, C++17 in ``src/fri_core/``) from Python.

The core owns the station's UDP socket and a thread that never takes the GIL.
Per datagram it checks the sender (only ``FriConfig.host``), decodes the
message (the same wire contract as :mod:`drake_energy_ctrl.stations.fri.codec`, which
stays the reference the tests compare it with), checks it (sequence counter,
finiteness, joint range and speed, re-anchoring after ``reanchor_cycles``
mutually plausible messages) and answers it at once with the newest command
the diagram published, after the reply-side safety: the ``max_torque`` clamp,
the torque gate (``torque_ramp_time``), the staleness watchdog (a command
older than ``max_command_age`` of robot time fades to zero over
``fade_time``, counted), the per-cycle rate limit ``max_torque_step``, and the
end-of-run fade-out (``fade_out_cycles``).  Every datagram leaves one record in
a preallocated ring (:data:`RECORD_FIELDS`) that :meth:`FriCore.drain` empties.

:class:`FriCore` is the threaded core on a real socket; :class:`FriSession`
is the same per-message logic without socket or thread, for deterministic
tests.  :func:`decode_monitoring` and :func:`encode_command` expose the
compiled codec with the Python codec's dataclasses.
"""

from __future__ import annotations

from typing import Optional

import numpy as np

from drake_energy_ctrl.stations.fri import _core
from drake_energy_ctrl.stations.fri.codec import CommandMessage, FriDecodeError, MonitoringMessage
from drake_energy_ctrl.stations.fri.config import FriConfig

#: Protocol names (``FriConfig.protocol``) to the core's protocol numbers.
PROTOCOLS = {"fri1": 0, "fri2.5": 1, "fri2.7": 2}
#: Columns of a ring record (joint vectors as ``q_0`` .. ``q_6`` and so on).
RECORD_FIELDS = tuple(_core.RECORD_FIELDS)
#: Columns of a snapshot.
SNAPSHOT_FIELDS = tuple(_core.SNAPSHOT_FIELDS)
#: Names of the core's counters.
COUNTER_NAMES = tuple(_core.COUNTER_NAMES)
#: Ring ``disposition`` values.
USED, STALE, REORDERED, IMPLAUSIBLE, MALFORMED, FOREIGN, RESTART, REANCHORED, SKIPPED = range(9)

_JOINT_FIELDS = (
    "measured_joint_position",
    "measured_torque",
    "commanded_joint_position",
    "commanded_torque",
    "external_torque",
    "ipo_joint_position",
)


def _protocol(name: str) -> int:
    try:
        return PROTOCOLS[name]
    except KeyError:
        raise ValueError(f"unknown FRI protocol {name!r}; known: {sorted(PROTOCOLS)}") from None


def session_kwargs(config: FriConfig, limits=None) -> dict:
    """The core's keyword arguments for ``config``; ``limits`` = (lower, upper, velocity) of the joints.

    Without ``limits``, the iiwa 7 model's (``stations/fri/checks.iiwa_limits``).
    """
    if limits is None:
        from drake_energy_ctrl.stations.fri.checks import iiwa_limits

        limits = iiwa_limits()
    lower, upper, velocity = (np.asarray(v, dtype=float) for v in limits)
    return dict(
        protocol=_protocol(config.protocol),
        send_period=float(config.send_period),
        max_torque=[float(t) for t in config.max_torque] or [0.0] * 7,
        max_torque_step=float(config.max_torque_step),
        torque_ramp_time=float(config.torque_ramp_time),
        min_quality=int(config.min_quality),
        max_command_age=float(config.max_command_age),
        fade_time=float(config.fade_time),
        fade_out_cycles=int(config.fade_out_cycles),
        position_from_measured=config.joint_position_command == "measured",
        position_filter_cutoff=float(config.position_filter_cutoff),
        velocity_filter_cutoff=float(config.velocity_filter_cutoff),
        lower=(lower - config.joint_range_margin).tolist(),
        upper=(upper + config.joint_range_margin).tolist(),
        speed=(velocity * config.speed_limit_factor).tolist(),
        reanchor_cycles=int(config.reanchor_cycles),
        late_factor=float(config.late_factor),
    )


def records(raw: bytes) -> dict:
    """Ring records (bytes from the core) as a dict of arrays: scalars (N,), joint vectors (N, 7)."""
    table = np.frombuffer(raw, dtype=np.float64).reshape(-1, len(RECORD_FIELDS))
    return _columns(table, RECORD_FIELDS)


def _columns(table: np.ndarray, names) -> dict:
    out = {}
    for i, name in enumerate(names):
        if name[-2] == "_" and name[-1].isdigit():
            base = name[:-2]
            if name.endswith("_0"):
                out[base] = table[..., i : i + 7].copy()
        else:
            out[name] = table[..., i].copy()
    return out


def snapshot_dict(raw: bytes) -> dict:
    """One snapshot (bytes from the core) as a dict: scalars as floats, joint vectors (7,)."""
    table = np.frombuffer(raw, dtype=np.float64)
    columns = _columns(table, SNAPSHOT_FIELDS)
    return {k: (float(v) if np.ndim(v) == 0 else v) for k, v in columns.items()}


class FriCore:
    """The threaded core on a UDP socket bound as ``config`` says (see the module docstring)."""

    def __init__(self, config: FriConfig, limits=None):
        config.validate()
        self.config = config
        try:
            self._core = _core.Core(
                **session_kwargs(config, limits),
                host=config.host,
                bind_host=config.resolved_bind_host(),
                port=int(config.port),
                realtime_priority=int(config.realtime_priority),
                cpus=list(config.cpus),
                ring_capacity=int(config.ring_capacity),
                await_command=float(config.await_command),
            )
        except RuntimeError as error:
            raise OSError(str(error)) from None

    @property
    def local_port(self) -> int:
        return self._core.local_port

    @property
    def running(self) -> bool:
        return self._core.running

    def start(self) -> None:
        """Start the thread; RuntimeError (one line) when SCHED_FIFO or pinning is refused."""
        self._core.start()

    def publish(self, torque, stamp: float) -> None:
        """Hand the core a new command: torque (7, N m) computed from the measurement of robot time ``stamp``."""
        self._core.publish_command([float(t) for t in torque], float(stamp))

    def snapshot(self) -> tuple[int, Optional[dict]]:
        """(count, newest snapshot as a dict); count 0 and None before the first used message."""
        count, raw = self._core.snapshot()
        return count, (snapshot_dict(raw) if count else None)

    def wait(self, seen: int, timeout: float) -> int:
        """Block (GIL released) until the snapshot count differs from ``seen``, at most ``timeout`` s."""
        return self._core.wait_snapshot(int(seen) & 0xFFFFFFFF, float(timeout))

    def drain(self) -> dict:
        """Every ring record since the last drain."""
        return records(self._core.drain())

    def counters(self) -> dict:
        return self._core.counters()

    def stop(self, timeout: float = 1.0) -> bool:
        """Fade the torque out (at most ``timeout`` s), stop the thread; True if the fade-out finished."""
        return self._core.stop(float(timeout))

    def close(self) -> None:
        self._core.close()


class FriSession:
    """The core's per-message logic without socket or thread: :meth:`handle` one datagram at a time."""

    def __init__(self, config: FriConfig, limits=None):
        config.validate()
        self._session = _core.Session(**session_kwargs(config, limits))

    def handle(
        self,
        datagram: bytes,
        torque=None,
        stamp: float = 0.0,
        from_robot: bool = True,
        arrival_time: float = 0.0,
        may_reply: bool = True,
    ):
        """(reply bytes, record dict, snapshot dict or None) for one datagram and the command in force."""
        reply, record, snapshot = self._session.handle(
            bytes(datagram),
            from_robot,
            float(arrival_time),
            may_reply,
            None if torque is None else [float(t) for t in torque],
            float(stamp),
        )
        rec = {k: (v[0] if v.ndim == 1 else v[0]) for k, v in records(record).items()}
        return reply, rec, (snapshot_dict(snapshot) if snapshot is not None else None)

    def request_fade_out(self) -> None:
        self._session.request_fade_out()

    @property
    def fade_out_done(self) -> bool:
        return self._session.fade_out_done

    def counters(self) -> dict:
        return self._session.counters()


def decode_monitoring(protocol: str, datagram: bytes) -> MonitoringMessage:
    """The compiled decoder with the Python codec's result type; FriDecodeError(reason) on rejection."""
    error, fields = _core.decode_monitoring(_protocol(protocol), bytes(datagram))
    if fields is None:
        raise FriDecodeError(error)
    for name in _JOINT_FIELDS + ("external_force",):
        if fields[name] is not None:
            fields[name] = np.frombuffer(fields[name], dtype=np.float64).copy()
    return MonitoringMessage(**fields)


def encode_command(protocol: str, message: CommandMessage) -> bytes:
    """The compiled encoder for a :class:`CommandMessage`."""

    def values(v):
        return None if v is None else [float(x) for x in np.asarray(v, dtype=float).reshape(-1)]

    return _core.encode_command(
        _protocol(protocol),
        message.sequence_counter & 0xFFFFFFFF,
        message.reflected_sequence_counter & 0xFFFFFFFF,
        values(message.joint_position),
        values(message.joint_torque),
        values(message.wrench),
        message.message_identifier & 0xFFFFFFFF,
    )
