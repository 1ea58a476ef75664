"""Configuration of the FRI client station (a scenario's ``robot: !Fri {...}``).

Plain types and defaults only, so it loads with
``pydrake.common.yaml.yaml_load_typed(schema=FriConfig, ...)``; unknown keys
fail loudly, and ``validate()`` names the first bad field.  Times are in
seconds (the Sunrise app states its send period in ms: ``send_period: 0.001``
is ``setSendPeriod(1)``).
"""

import dataclasses
import ipaddress
import math

from drake_energy_ctrl.stations.fri.codec import CODECS, ConnectionQuality
from drake_energy_ctrl.common.validation import ConfigError

#: iiwa 7 R800 effort limits, N m (the project model's values, models/iiwa7_r800.sdf).
IIWA7_EFFORT_LIMITS = [176.0, 176.0, 110.0, 110.0, 110.0, 40.0, 40.0]

#: Joint positions the client sends in torque mode while commanding.
JOINT_POSITION_COMMANDS = ("ipo", "measured")


@dataclasses.dataclass
class FriConfig:
    """How the FRI client station talks to the robot controller.

    The client never sends first: the robot controller sends a monitoring
    message every ``send_period`` and the client answers each one, to the
    address and port the message came from.
    """

    # The robot controller's IP address (e.g. 192.170.10.2 on KONI, or
    # 127.0.0.1 for the fri-sim dry run).  Datagrams from any other address are
    # dropped and counted.  Empty string: accept any sender (as the KUKA SDK
    # does when it is given no remote host).
    host: str = "127.0.0.1"

    # Local UDP port the client listens on, the one the Sunrise app's
    # FRIConfiguration names (KUKA recommends 30200-30209).  0 picks a free
    # port (tests); the station's local_port() tells which.
    port: int = 30200

    # Local address to bind.  Empty string: the loopback address when ``host``
    # is a loopback address, otherwise all interfaces (0.0.0.0, as the SDK).
    bind_host: str = ""

    # The robot's FRI send period, s: must equal the Sunrise app's
    # setSendPeriod (and receiveMultiplier 1).  It is also the station's
    # update period, so the controller runs at this rate.  Default 1 ms: the
    # controller's gains (B = 5 I7 on the reflected rotor inertia) are tuned at
    # 1 ms, Drake's torque-only app uses 1 ms, and torque mode is advised at
    # <= 2 ms (KUKA requires a command at least every 5 ms).  1 to 100 ms.
    send_period: float = 0.001

    # Wire generation, as the Sunrise installation's FRI version (they are
    # mutually incompatible): "fri1" = FRI 1.x, SDK 1.11-1.16 (raw protobuf);
    # "fri2.5" = SDK 2.5 (raw, v2 schema); "fri2.7" = SDK 2.7 / "FRI 3.0"
    # (length + CRC-32 framed, v2 schema).
    protocol: str = "fri1"

    # How long one station update waits for the next monitoring message, s.
    # Past it the cycle counts as missed (see the safe reactions of
    # FriStation).  Longer than any normal gap, well below a human's reaction.
    receive_timeout: float = 0.05

    # How long the first update (Simulator.Initialize) waits for the robot to
    # reach COMMANDING_ACTIVE, s; it answers every message meanwhile.  On
    # timeout it logs an error and the station goes on (torque gate closed).
    startup_timeout: float = 10.0

    # A message arriving more than late_factor * send_period after the
    # previous one is counted "late" (and logged); it is still answered.
    late_factor: float = 2.5

    # Cutoff of the first-order low-pass on the finite-difference velocity,
    # Hz (Drake's iiwa driver default).  <= 0: no filter (raw differences).
    velocity_filter_cutoff: float = 40.0

    # Time for the torque gate to go from 0 to 1 (or 1 to 0), s: the commanded
    # torque is faded in on entering COMMANDING_ACTIVE and faded out on any
    # fault, never switched.  0: switch within one cycle.
    torque_ramp_time: float = 0.05

    # Lowest connection quality (0 POOR, 1 FAIR, 2 GOOD, 3 EXCELLENT) at which
    # the client still commands torque; below it the torque fades out.
    min_quality: int = int(ConnectionQuality.FAIR)

    # Symmetric per-joint clamp of the sent torque, N m (the robot clamps the
    # total motor torque again).  Empty list: no client-side clamp.
    max_torque: list[float] = dataclasses.field(default_factory=lambda: list(IIWA7_EFFORT_LIMITS))

    # Joint position sent while commanding in torque mode: "ipo" = the robot
    # interpolator's position (ipoData.jointPosition, the SDK's default);
    # "measured" = the measured position low-passed with
    # position_filter_cutoff (Drake's torque-only driver; keeps the KUKA
    # friction observer engaged and avoids "Illegal axis delta" when the
    # robot moves away from the interpolator's hold position).
    joint_position_command: str = "ipo"

    # Cutoff of the low-pass for joint_position_command = "measured", Hz.
    position_filter_cutoff: float = 5.0

    # Sign applied to monitorData.measuredTorque for the torque_measured port:
    # the iiwa reports its measured joint torque negated with respect to
    # Drake's convention (positive torque = positive acceleration; Drake's
    # manipulation README, "Conventions": IIWA measured torque negated,
    # external torque correct).  fri-sim reproduces it.  +1 or -1.
    measured_torque_sign: float = -1.0

    # Length of the record of received monitoring messages kept by the
    # station (received_log()), s of robot time; older samples are dropped.
    log_duration: float = 120.0

    # Largest change of the sent jointTorque from one command the robot
    # applies to the next, N m per cycle, every joint (a rate limit on top of
    # the gate and max_torque): whatever the controller asks for, the robot
    # sees its torque move by at most this much per send period.  Default
    # 2 N m per cycle (2000 N m/s at 1 ms: 0 to the 176 N m of joint 1 in
    # 88 ms); the controller's own largest step in the reference scenarios is
    # well below it.
    max_torque_step: float = 2.0

    # Plausibility of the received measurement: a measured joint position
    # that moved farther than speed_limit_factor times the joint's velocity
    # limit (the iiwa 7 model's, model.joint_limits) allows in the robot time
    # elapsed since the last used message is implausible (dropped like a
    # malformed message and counted).  > 1 leaves room for the robot's own
    # overshoot; it also bounds the raw velocity estimate to this multiple of
    # the limit.
    speed_limit_factor: float = 1.5

    # A measured joint position more than this beyond the model's position
    # limits (rad) is implausible.
    joint_range_margin: float = 0.05

    # At the end of a run (FriStation.close()) the client answers this many
    # more COMMANDING_ACTIVE messages with the last sent torque faded
    # linearly to zero (more cycles if max_torque_step needs them), so the
    # robot never keeps the last torque.  0: no fade-out.
    fade_out_cycles: int = 50

    # A run (run_scenario, ``simulate``) fails, exits non-zero and fails its
    # ``fri_session`` claim when more than this share of the robot's cycles
    # (counted by its sequence counter) brought the controller no new
    # measurement: messages lost on the way (counter gaps), skipped because
    # the client was late (superseded in the queue), malformed or
    # implausible.  Default 1 %.
    max_lost_share: float = 0.01

    # The run stops (and fails) when no monitoring message came for this
    # long, s of missed updates (receive_timeout each, so at least one): the robot has aborted by then (KUKA's
    # torque mode wants a reply at least every 5 ms), so waiting on only
    # stretches the run (a disconnect that never ends would last for ever).
    max_silence: float = 0.5

    # Staleness watchdog of the compiled core (stations/fri/core.py): a torque command
    # older than this, in robot time (the age of the measurement it was
    # computed from), fades to zero over fade_time and is counted
    # (stale_cycles, stale_events).  Default 10 ms: every claim holds with the
    # command held that long.
    max_command_age: float = 0.01

    # Time the watchdog takes to fade a stale command from full to zero, s.
    # 0: cut at once (the rate limit still bounds the step).
    fade_time: float = 0.05

    # After implausible messages, this many consecutive messages that are
    # plausible with respect to each other (but not to the last used one)
    # re-anchor the check on them (counted as reanchors), so one corrupted
    # sample or a real jump does not drop everything after it.
    reanchor_cycles: int = 3

    # SCHED_FIFO priority of the core's thread (1-99; needs root or
    # CAP_SYS_NICE, else the station fails to start with one line); 0: normal
    # scheduling.
    realtime_priority: int = 0

    # CPUs the core's thread is pinned to; empty: not pinned.
    cpus: list[int] = dataclasses.field(default_factory=list)

    # Which client the station runs: "core" = the compiled core
    # (stations/fri/core_client.py: the 1 kHz loop in C++, the diagram at its
    # own pace); "python" = the Python client (stations/fri/client.py: one
    # exchange per diagram tick), kept as the reference for its tests.
    engine: str = "core"

    # How long the core waits, for a COMMANDING_ACTIVE message, for the
    # command the diagram computes from that very message before it answers
    # with the held one, s.  0 (real time): never; the core answers at once
    # with the newest command and the diagram runs at its own pace.  Lockstep
    # runs (fri-sim --lockstep, the deterministic tests) set it, e.g. 1 s, so
    # each reply carries the command computed from the message it answers.
    await_command: float = 0.0

    # Records of the core's ring (one per received datagram) between two
    # drains; a full ring drops records and counts them (ring_overflow).
    ring_capacity: int = 65536

    def __post_init__(self):
        self.validate()

    def validate(self) -> None:
        """Raise ``ConfigError`` (a ValueError) naming the field and saying what is allowed."""
        if not 0 <= self.port <= 65535:
            raise ConfigError(f"port: must be in 0..65535 (0: any free port), got {self.port}")
        if not 0.001 - 1e-12 <= self.send_period <= 0.1 + 1e-12:
            raise ConfigError(f"send_period: must be 0.001 to 0.1 s (1 to 100 ms), got {self.send_period}")
        if abs(self.send_period * 1000 - round(self.send_period * 1000)) > 1e-9:
            raise ConfigError(f"send_period: must be a whole number of ms, got {self.send_period} s")
        if self.protocol not in CODECS:
            raise ConfigError(f"protocol: must be one of {', '.join(sorted(CODECS))}, got {self.protocol!r}")
        for name in ("receive_timeout", "startup_timeout", "log_duration"):
            value = getattr(self, name)
            if not (value > 0.0 and math.isfinite(value)):
                raise ConfigError(f"{name}: must be > 0 s and finite, got {value}")
        if not (self.late_factor >= 1.0 and math.isfinite(self.late_factor)):
            raise ConfigError(f"late_factor: must be >= 1, got {self.late_factor}")
        if not (self.torque_ramp_time >= 0.0 and math.isfinite(self.torque_ramp_time)):
            raise ConfigError(f"torque_ramp_time: must be >= 0 s, got {self.torque_ramp_time}")
        if math.isnan(self.velocity_filter_cutoff):
            raise ConfigError("velocity_filter_cutoff: must be a number, Hz (<= 0: no filter), got nan")
        if not 0 <= self.min_quality <= 3:
            raise ConfigError(f"min_quality: must be 0 (POOR) to 3 (EXCELLENT), got {self.min_quality}")
        if self.max_torque and (len(self.max_torque) != 7 or not all(0.0 < t < math.inf for t in self.max_torque)):
            raise ConfigError(f"max_torque: must be empty or 7 positive values (N m), got {self.max_torque}")
        if self.joint_position_command not in JOINT_POSITION_COMMANDS:
            raise ConfigError(
                f"joint_position_command: must be one of {', '.join(JOINT_POSITION_COMMANDS)}, "
                f"got {self.joint_position_command!r}"
            )
        if self.measured_torque_sign not in (1.0, -1.0):
            raise ConfigError(f"measured_torque_sign: must be +1 or -1, got {self.measured_torque_sign}")
        if not (self.position_filter_cutoff > 0.0 and math.isfinite(self.position_filter_cutoff)):
            raise ConfigError(f"position_filter_cutoff: must be > 0 Hz, got {self.position_filter_cutoff}")
        if not (self.max_torque_step > 0.0 and math.isfinite(self.max_torque_step)):
            raise ConfigError(f"max_torque_step: must be > 0 N m per cycle and finite, got {self.max_torque_step}")
        if not (self.speed_limit_factor >= 1.0 and math.isfinite(self.speed_limit_factor)):
            raise ConfigError(f"speed_limit_factor: must be >= 1 and finite, got {self.speed_limit_factor}")
        if not (0.0 <= self.joint_range_margin < math.inf):
            raise ConfigError(f"joint_range_margin: must be >= 0 rad and finite, got {self.joint_range_margin}")
        if isinstance(self.fade_out_cycles, bool) or not (
            isinstance(self.fade_out_cycles, int) and 0 <= self.fade_out_cycles <= 100000
        ):
            raise ConfigError(f"fade_out_cycles: must be a whole number 0 to 100000, got {self.fade_out_cycles}")
        if not 0.0 <= self.max_lost_share <= 1.0:
            raise ConfigError(f"max_lost_share: must be a share 0 to 1, got {self.max_lost_share}")
        if not (self.max_silence > 0.0 and math.isfinite(self.max_silence)):
            raise ConfigError(f"max_silence: must be > 0 s and finite, got {self.max_silence}")
        if not (0.0 < self.max_command_age < math.inf):
            raise ConfigError(f"max_command_age: must be > 0 s and finite, got {self.max_command_age}")
        if not (0.0 <= self.fade_time < math.inf):
            raise ConfigError(f"fade_time: must be >= 0 s and finite, got {self.fade_time}")
        if isinstance(self.reanchor_cycles, bool) or not (
            isinstance(self.reanchor_cycles, int) and 1 <= self.reanchor_cycles <= 1000
        ):
            raise ConfigError(f"reanchor_cycles: must be a whole number 1 to 1000, got {self.reanchor_cycles}")
        if isinstance(self.realtime_priority, bool) or not (
            isinstance(self.realtime_priority, int) and 0 <= self.realtime_priority <= 99
        ):
            raise ConfigError(f"realtime_priority: must be 0 (off) or 1 to 99, got {self.realtime_priority}")
        if not all(isinstance(cpu, int) and cpu >= 0 for cpu in self.cpus):
            raise ConfigError(f"cpus: must be CPU numbers >= 0, got {self.cpus}")
        if self.engine not in ("core", "python"):
            raise ConfigError(f"engine: must be core or python, got {self.engine!r}")
        if not (0.0 <= self.await_command <= 60.0):
            raise ConfigError(f"await_command: must be 0 to 60 s, got {self.await_command}")
        if isinstance(self.ring_capacity, bool) or not (
            isinstance(self.ring_capacity, int) and 16 <= self.ring_capacity <= 10_000_000
        ):
            raise ConfigError(f"ring_capacity: must be a whole number 16 to 10000000, got {self.ring_capacity}")
        for name in ("host", "bind_host"):
            value = getattr(self, name)
            if value:
                try:
                    ipaddress.IPv4Address(value)
                except ValueError:
                    raise ConfigError(f"{name}: must be an IPv4 address or empty, got {value!r}") from None

    def resolved_bind_host(self) -> str:
        """The local address the station binds (see ``bind_host``)."""
        if self.bind_host:
            return self.bind_host
        if self.host and ipaddress.ip_address(self.host).is_loopback:
            return "127.0.0.1"
        return "0.0.0.0"
