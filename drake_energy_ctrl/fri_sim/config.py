"""Settings and statistics of the robot-side FRI simulator (``fri_sim/robot.py``), plain dataclasses.

``RobotSimConfig`` is what the ``fri-sim`` options set (``fri_sim/cli.py``);
``RobotSimStats`` is what a run saw (``--stats-json``).
"""

import dataclasses
import math

from drake_energy_ctrl.stations.fri.codec import NUM_JOINTS, SessionState

#: The iiwa reports measuredTorque negated with respect to Drake's convention
#: (Drake's manipulation README, "Conventions"); so does this simulator.
MEASURED_TORQUE_SIGN = -1.0


@dataclasses.dataclass
class RobotSimConfig:
    """The simulated robot controller (plain types, yaml-loadable)."""

    # Address the client listens on (the Sunrise app's FRI client IP), and its port.
    client_host: str = "127.0.0.1"
    client_port: int = 30200
    # Accept replies only from client_host:client_port exactly (fri-sim --client HOST:PORT);
    # false: from any port of client_host.
    strict_client: bool = False
    # Local address and port the simulator sends from (the controller's side).
    # 0 picks a free port; the client answers to whatever port sent.
    bind_host: str = "127.0.0.1"
    port: int = 0
    # FRI send period, s (whole ms, 1 to 100 ms); also the plant's time step.
    send_period: float = 0.001
    # Wire generation, as FriConfig.protocol.
    protocol: str = "fri1"
    # Initial joint positions, rad (7 values).
    q0: list[float] = dataclasses.field(default_factory=lambda: [0.0] * NUM_JOINTS)
    # Wall-clock length of the session, s; <= 0 runs until stopped.
    duration: float = 0.0
    # Stop this long after the first COMMANDING_ACTIVE cycle, s (<= 0: no such limit).
    active_duration: float = 0.0
    # Time in MONITORING_READY before the robot app starts the overlay motion, s.
    command_delay: float = 0.05
    # Time in COMMANDING_WAIT before COMMANDING_ACTIVE, s (and a valid reply
    # to the last message: see the module docstring).
    wait_duration: float = 0.02
    # After an abort, or a start of commanding refused in COMMANDING_WAIT (no valid reply in time,
    # or the connection quality falling), start commanding again this long after quality is GOOD, s;
    # negative: never (the app's motion ended with an error).
    restart_after: float = -1.0
    # Sliding window for the connection quality, cycles.  A cycle is "on time"
    # when the reply to its message arrives within one tick of the moment the
    # message was sent (fri_sim/replies.py).
    quality_window: int = 200
    # Share of late/missing replies in the window at or below which the quality
    # is EXCELLENT, GOOD, FAIR; above the last it is POOR.  (The real thresholds
    # are not published; these tolerate the ms-long stalls of a shared or
    # virtual machine running Python at 1 kHz.)
    excellent_miss_share: float = 0.05
    good_miss_share: float = 0.20
    fair_miss_share: float = 0.50
    # Abort COMMANDING_ACTIVE when no valid reply came for this long, s (wall
    # time; robot time in lockstep, so a stalled machine cannot cause it), or
    # when the quality is POOR.
    command_timeout: float = 0.05
    # connectionInfo.receiveMultiplier sent to the client: it answers every
    # N-th message, and the others are not counted as missed.
    receive_multiplier: int = 1
    # Number of IDLE messages sent when the session closes.
    idle_messages: int = 3
    # Python loop: busy-poll the socket for this long before each tick instead of sleeping, s
    # (precise ticks at the cost of CPU); 0 sleeps only.
    spin: float = 0.0003
    # What times the ticks (fri_sim/clocked.py): "compiled", the compiled tick clock of the FRI
    # core's extension (a thread sending each tick at its deadline), used in real-time runs
    # (time_scale 1) without lockstep or faults, the Python loop elsewhere; "python": always the
    # Python loop (fri_sim/robot.py).
    clock: str = "compiled"
    # Compiled clock: the next message is prepared this long before its deadline, s, with the
    # replies that came by then (a later reply's torque applies to the message after it).
    clock_lead: float = 0.0005
    # Compiled clock: its thread busy-waits this long before each deadline, s; 0: it wakes from
    # the absolute sleep alone (late by ~15 us, p99 ~70 us, on the 2-core development VM).
    clock_spin: float = 0.0
    # Compiled clock: SCHED_FIFO priority of its thread (0: normal scheduling) and the CPUs it is
    # pinned to (empty: any); refused ones end the run with a one-line error.
    realtime_priority: int = 0
    cpus: list[int] = dataclasses.field(default_factory=list)
    # Wall-clock seconds per robot second (>= 1 slows the robot down): a tick
    # every time_scale * send_period of wall time, while the plant, the
    # timestamps and every robot-time option still advance by send_period.
    # For dry runs of a client that cannot yet keep up in real time; the reply
    # deadlines (next tick, command_timeout) stretch with it.  1 = real time.
    time_scale: float = 1.0
    # Lockstep: each tick lasts until the client's reply to its message has
    # arrived (at least time_scale * send_period, at most that plus
    # lockstep_timeout), so a slow or loaded client loses no cycle and a run is
    # the same however busy the machine is.  For tests and dry runs only: a
    # real robot never waits.
    lockstep: bool = False
    lockstep_timeout: float = 2.0
    # When this loop itself falls behind (machine load), a tick up to this
    # many periods late is still sent, at once, and the schedule moves with
    # it (the next tick one period later: no burst); a longer stall skips the
    # ticks that are gone (sequence gaps, as a robot controller that lost
    # cycles).  More than one period late counts as a stall.
    max_catch_up: int = 10
    # The Sunrise app's client command mode: "torque" (joint-impedance mode
    # with stiffness and damping 0; the reply's jointTorque is applied on top
    # of gravity compensation) or "position" (PositionControlMode; the joints
    # follow the reply's jointPosition through a stiff joint controller, and a
    # reply with jointTorque is refused: fri_sim/joint_control.py).
    client_command_mode: str = "torque"
    # Position mode: bandwidth of the joint controller, Hz (critically damped).
    position_bandwidth: float = 10.0


@dataclasses.dataclass
class RobotSimStats:
    """What a simulator run saw; latencies in s, shares 0..1."""

    sent: int = 0
    replies: int = 0
    invalid_replies: int = 0  # undecodable, wrong id or inconsistent with the state
    foreign_datagrams: int = 0  # from an address other than the client's
    on_time: int = 0  # messages answered within one tick of being sent
    missed: int = 0  # messages not answered within one tick of being sent
    stalls: int = 0  # ticks this loop sent more than one period late (its own stalls)
    clock: str = "python"  # what timed the ticks: "compiled" (fri_sim/clocked.py) or "python"
    # Compiled clock: ticks whose bytes were not ready at their deadline (sent as soon as they were).
    clock_late_ticks: int = 0
    # Compiled clock: stalls whose bytes were ready in time (its thread itself woke or sent late).
    clock_thread_stalls: int = 0
    # Send time of each tick minus its scheduled time (after the schedule moved for a stall), s.
    send_lateness_p50: float = math.nan
    send_lateness_p99: float = math.nan
    send_lateness_max: float = math.nan
    cpu_s: float = math.nan  # CPU time of the process (all its threads) during the session, s
    overruns: int = 0  # ticks skipped after a stall longer than max_catch_up periods
    aborts: int = 0
    active_cycles: int = 0
    sent_active: int = 0  # monitoring messages sent in COMMANDING_ACTIVE
    # Reply latency (monitoring message sent -> its reply in), over all
    # messages of the session, and the share answered within 1 / 5 ms.
    latency_p50: float = math.nan
    latency_p99: float = math.nan
    latency_max: float = math.nan
    share_within_1ms: float = math.nan
    share_within_5ms: float = math.nan
    # The same over the messages sent in COMMANDING_ACTIVE only.
    active_latency_p50: float = math.nan
    active_latency_p99: float = math.nan
    active_latency_max: float = math.nan
    active_share_within_1ms: float = math.nan
    active_share_within_5ms: float = math.nan
    final_state: int = int(SessionState.IDLE)
    # (session time s, state) at each change of session state.
    transitions: list = dataclasses.field(default_factory=list)
    faults: dict = dataclasses.field(default_factory=dict)
