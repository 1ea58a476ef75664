"""The FRI station: a real (or fri-sim) KUKA LBR iiwa over the Fast Robot Interface.

By default (``FriConfig.engine: core``) the one leaf system inside is
:class:`~drake_energy_ctrl.stations.fri.core_client.FriCoreClient`: the
compiled core answers the robot on its own thread and the diagram exchanges
snapshots with it at its own pace (its module docstring has the timing and
the reply-side safety).  What follows describes the Python client
(``engine: python``, :class:`FriClient`), whose state table, counters and log
the core client keeps.

:class:`FriStation` exports the ports of :mod:`drake_energy_ctrl.stations.interface`
(plus FRI status ports), so it is swappable for the simulated station.  Inside
is one leaf system, :class:`FriClient`, that does the UDP work in its discrete
updates.  The robot is in FRI torque mode (joint-impedance control mode,
client command mode TORQUE): the KUKA compensates gravity itself
(``compensates_gravity = True``) and superposes the commanded torque.

Timing: one robot cycle per period ``FriConfig.send_period``, two events of
:class:`FriClient` at each instant t_k = k h:

1. a periodic discrete update at t_k blocks (up to ``receive_timeout``) until
   the next monitoring message arrives, checks it and stores its measurement
   in the discrete state;
2. a periodic publish event, which Drake's Simulator runs at the end of the
   step to t_(k+1), right after that update (nothing else happens in between
   on a diagram without continuous state), evaluates ``torque_commanded`` on
   the new measurement (the controller computes from the message it answers)
   and sends the reply at once.  The station is the first system of the
   diagram (``builder.add_station``), so its publish event runs before the
   loggers' at the same instant: the reply does not wait for the logging.

The torque sent is the one the loggers log at t_(k+1): the controller at
time t_(k+1) on the measurement of message k.  A publish event cannot write
the Context, so the reply's bookkeeping (gate, ``torque_sent``, counters)
reaches the station's outputs with the next update, as it did when the
updates sent the replies: after ``AdvanceTo(t)`` the outputs hold the
measurement received at t - h and the replies sent up to t - h, and the
reply sent at t shows after the next update.  (With publishing disabled the
update answers the pending message itself before it receives.)  The watchdog:
a reply that leaves more than one send period after its message arrived (the
kernel's receive time stamp on Linux, ``fri/udp.py``) is counted in
``fri_status[overruns]`` and logged (rate-limited).

So the Drake simulator is paced by the robot's messages, not by a wall clock:
run it with the default target realtime rate 0 (as fast as possible).  Drake
time advances by ``send_period`` per robot message; a missed cycle still
advances it by one period.  The initialization event (``Simulator.Initialize``)
answers the robot through MONITORING_WAIT, MONITORING_READY and
COMMANDING_WAIT until the first COMMANDING_ACTIVE message (at most
``startup_timeout``), which the publish event at t = 0 answers, so at t = 0
the outputs hold a real measurement and the robot accepts torques; call
``AdvanceTo`` promptly after ``Initialize``.  The initialization also freezes
the objects built so far out of the garbage collector's reach (``gc.freeze``;
``close`` undoes it), so that no full collection pauses the 1 kHz loop.

What is sent (as the SDK does): nothing in IDLE; in
MONITORING_WAIT/READY ``jointPosition`` = the robot's
``commandedJointPosition`` (mirror, FRI 1.x) or a header only (FRI 2.x); in
COMMANDING_WAIT ``jointPosition`` and a zero ``jointTorque``; in
COMMANDING_ACTIVE ``jointPosition`` and
``jointTorque = gate * clamp(torque_commanded)``, rate-limited: it moves by at
most ``max_torque_step`` (N m, every joint) from the last command sent (zero
after any other state).  ``jointPosition`` while
commanding is the interpolator's ``ipoData.jointPosition`` (or, with
``joint_position_command: measured``, the low-passed measured position).  The
header carries the client's own counter (from 0, +1 per command sent) and the
reflected counter of the message answered; with ``receiveMultiplier`` N only
every N-th message is answered, as the SDK does, counted by the robot's
sequence counter (N or more after the last one answered; the first answer goes
to the N-th message seen), so a skipped or lost message does not shift the
phase the robot expects.

Velocity filter: ``v_raw = (q_k - q_prev) / dt`` with dt from the robot's
timestamps (else the sequence-counter gap times the send period), then a
first-order low-pass ``v += a (v_raw - v)`` with ``a = 1 - exp(-2 pi f_c dt)``,
``f_c = velocity_filter_cutoff`` (default 40 Hz, as Drake's iiwa driver: time
constant 4 ms; the difference itself lags by dt/2).  Exact discretisation, so
a long gap (a -> 1) gives the mean velocity over the gap, never a spike.  The
first sample gives v = 0.

Safe reactions (each is logged with Python ``logging``, rate-limited, and
counted on ``fri_status``; nothing raises out of the station):

==============================  ==============================================
fault                           reaction
==============================  ==============================================
no monitoring message within    cycle "missed": outputs hold the last good
``receive_timeout``             measurement (velocity held), nothing is sent
                                (nothing to answer), the gate is held; keeps
                                listening every update.  When messages come
                                back in COMMANDING_ACTIVE the torque fades out
                                to 0 and then in again (continuous).
message late (gap >             counted, answered normally (at once).
``late_factor`` periods)
sequence gap (lost messages)    counted as lost; the velocity difference uses
                                the true dt.
reordered (arrives after a      counted once, as reordered (taken off the lost
newer one)                      count); ignored: not used, not answered.
duplicate (counter and time     counted stale; ignored.
stamp not newer)
implausible sample: measured    dropped exactly like a malformed message (the
position non-finite or more     last good measurement is held, the update
than ``joint_range_margin``     keeps waiting for a good one), counted
(0.05 rad) outside the joint    ``implausible``, logged (disposition 3).  So
range; moved farther than       the raw velocity estimate never exceeds
``speed_limit_factor`` (1.5) x  ``speed_limit_factor`` x the joint limits.
the joint's velocity limit      A sample is checked against the last used
(the iiwa 7 model's) allows in  one only: if samples stay implausible (the
the robot time since the last   robot's clock or counter corrupted for good),
used sample; time stamp not     no reply goes out and the robot stops on its
later, or not advanced by the   own; a new session (below) starts afresh.
counter step x send period
within half a period; counter
back with a later time stamp
outside a new session
new session: counter not newer  recognised at once (counted ``restarts``):
than the last, state            the new session's first message is used as a
MONITORING_WAIT/READY, time     first sample (velocity 0), the gate is 0 until
stamp later (robot restarted)   it reaches COMMANDING_ACTIVE, then fades in.
several messages queued         the newest is used and answered, the older
                                ones counted as skipped (no stale replies).
malformed (undecodable,         dropped, counted, raw bytes kept
truncated, wrong message id,    (``malformed_samples()``); the update keeps
wrong joint count, non-finite,  waiting for a good message within the same
no connectionInfo, no measured  timeout.
position)
sender not ``host``             dropped, counted.
session state not               gate set to 0: the robot applies no FRI
COMMANDING_ACTIVE (WAIT,        torque there (it drops it itself); replies
MONITORING_*, IDLE)             follow the state table above; on re-entering
                                COMMANDING_ACTIVE the torque fades in from 0.
quality below ``min_quality``   gate ramps to 0 while replies continue (so the
(default: POOR)                 quality can recover); ramps up again after.
``torque_commanded`` not        the last finite command is used instead and
finite (NaN, inf)               the gate ramps to 0.
any ``sendto`` error            logged; the next cycle tries again.
==============================  ==============================================

The gate moves by ``send_period / torque_ramp_time`` per answered message, so
the sent torque is ``gate * command`` and never jumps because of a fault:
between two commands the robot applies, the gate changes by at most one step,
and the torque by at most ``max_torque_step`` (default 2 N m per cycle),
whatever the controller asks for.  At the end of a run, :meth:`FriStation.close`
fades the last sent torque linearly to zero over ``fade_out_cycles`` (50)
more replies (more if ``max_torque_step`` needs them) before it closes the
socket, so the robot does not keep the last torque until it aborts.
``fri_status[fault]`` is 1 while a fault holds the gate down.  The record of
every received monitoring message (used or not) is kept for ``log_duration``
seconds of robot time: :meth:`FriStation.received_log`.

Run verdict: :meth:`FriStation.run_problem` tells ``run_scenario`` between
chunks of the run to stop (the session never reached COMMANDING_ACTIVE, the
robot left it, or no message for ``max_silence``), and
:meth:`FriStation.judge_log` judges the finished log (``fri_session`` claim:
no abort, and at most ``max_lost_share`` of the robot's cycles lost).

Hardware-interface caveats: the socket, the pending reply and the receive
record live in the system object, not in the Context; simulate one Context of
a station at a time, and :meth:`FriStation.close` it after the run.
"""

from __future__ import annotations

from typing import Optional

import numpy as np

from pydrake.systems.framework import Diagram, DiagramBuilder

from drake_energy_ctrl.stations.fri.codec import SessionState
from drake_energy_ctrl.stations.fri.config import FriConfig
from drake_energy_ctrl.stations.fri.client import (
    CONNECTION_QUALITY,
    FRI_STATUS,
    FRI_STATUS_FIELDS,
    LOG_SCALARS,
    LOG_VECTORS,
    SESSION_STATE,
    TORQUE_SCALE,
    TORQUE_SENT,
    FriClient,
    ReceivedLog,
)
from drake_energy_ctrl.stations.fri.core_client import FriCoreClient
from drake_energy_ctrl.stations.interface import TORQUE_COMMANDED


__all__ = [
    "CONNECTION_QUALITY",
    "FRI_STATUS",
    "FRI_STATUS_FIELDS",
    "LOG_SCALARS",
    "LOG_VECTORS",
    "SESSION_STATE",
    "TORQUE_SCALE",
    "TORQUE_SENT",
    "FriClient",
    "FriStation",
    "ReceivedLog",
    "add_fri_station",
    "judge_fri_log",
    "lost_share",
]


class FriStation(Diagram):
    """A KUKA LBR iiwa over FRI 1.x in torque mode, with the station ports.

    .. pydrake_system::

        name: FriStation
        input_ports:
        - torque_commanded
        output_ports:
        - position_measured
        - velocity_estimated
        - torque_measured
        - torque_external
        - session_state
        - connection_quality
        - torque_scale
        - torque_sent
        - fri_status

    Ports as :class:`FriClient` (units: rad, rad/s, N m; enum values as
    floats).  ``torque_measured`` is the robot's measured joint torque, which
    includes what the robot spends on gravity, times
    ``FriConfig.measured_torque_sign`` (the iiwa reports it negated, so by
    default it comes out in Drake's convention, as the simulated station's);
    ``torque_external`` is the robot's own external-torque estimate.  Timing, the velocity filter and the
    safe reactions are in the module docstring.
    """

    #: The KUKA adds gravity compensation itself in torque mode.
    compensates_gravity = True

    def __init__(self, config: FriConfig):
        super().__init__()
        builder = DiagramBuilder()
        client_class = FriCoreClient if config.engine == "core" else FriClient
        client = builder.AddNamedSystem("fri_client", client_class(config))
        builder.ExportInput(client.GetInputPort(TORQUE_COMMANDED), TORQUE_COMMANDED)
        for i in range(client.num_output_ports()):
            port = client.get_output_port(i)
            builder.ExportOutput(port, port.get_name())
        builder.BuildInto(self)
        self._client = client

    @property
    def client(self) -> FriCoreClient:
        return self._client

    @property
    def config(self) -> FriConfig:
        return self._client.config

    def local_port(self) -> int:
        """The UDP port the station listens on (useful with ``port: 0``)."""
        return self._client.local_address()[1]

    @property
    def answering(self) -> bool:
        """Whether the station answers the robot yet: the compiled core from ``Simulator.Initialize`` on,
        after the controller's first evaluation (so no first-call work falls in a robot cycle)."""
        return self._client.answering

    def received_log(self, since: int = 0) -> dict:
        """See :meth:`FriClient.received_log`."""
        return self._client.received_log(since)

    def malformed_samples(self) -> list:
        return self._client.malformed_samples()

    @staticmethod
    def status(context_or_vector) -> dict:
        """``fri_status`` as a dict keyed by :data:`FRI_STATUS_FIELDS`."""
        values = np.asarray(context_or_vector).reshape(-1)
        return {name: float(v) for name, v in zip(FRI_STATUS_FIELDS, values)}

    # ------------------------------------------------------------ run verdict
    def run_problem(self, root_context) -> Optional[str]:
        """Why a run on this station cannot go on, or None; ``run_scenario`` asks after every chunk.

        The session never reached COMMANDING_ACTIVE (``startup_timeout``), the
        robot left it (aborted: it applies no FRI torque and does not come
        back on its own), or no message came for ``max_silence``.
        """
        context = self.GetMyContextFromRoot(root_context)
        state = SessionState(int(self.GetOutputPort(SESSION_STATE).Eval(context)[0]))
        if getattr(self._client, "refused", None):
            return self._client.refused
        if not self._client.was_active and state != SessionState.COMMANDING_ACTIVE:
            return (
                f"the FRI session never reached COMMANDING_ACTIVE within startup_timeout "
                f"({self.config.startup_timeout:g} s; last state {state.name})"
            )
        if state != SessionState.COMMANDING_ACTIVE:
            return left_commanding(state)
        silence = self._client.silent_updates * self.config.receive_timeout
        if silence >= self.config.max_silence:
            return f"no monitoring message for {silence:.2f} s (max_silence {self.config.max_silence:g} s)"
        return None

    def judge_log(self, log) -> tuple[float, list]:
        """(lost share, problems) of a finished run from its log: the ``fri_session`` verdict.

        Problems: no sample in COMMANDING_ACTIVE; a sample after the first
        one in another state (the robot aborted); more than
        ``max_lost_share`` of the robot's cycles lost (see FriConfig).
        """
        return judge_fri_log(log, self.config)

    def close(self, fade_out: bool = True) -> None:
        """Fade the sent torque out to zero (:meth:`FriClient.fade_out`), then close the socket.

        Call it after the run: without it the robot keeps the last torque
        until it aborts on the missing replies.
        """
        self._client.close(fade_out=fade_out)


def left_commanding(state: SessionState) -> str:
    """One line for a session that left COMMANDING_ACTIVE for ``state``: an abort or the robot's own end.

    The controller aborts to MONITORING_WAIT (connection quality too low, no
    valid replies); a motion that ends on the robot's side (the Sunrise app,
    fri-sim's ``--active-duration``) leaves for MONITORING_READY or IDLE.
    """
    if state == SessionState.MONITORING_WAIT:
        return f"the robot aborted: the session left COMMANDING_ACTIVE for {state.name}"
    return f"the robot ended the motion before the run's end: the session left COMMANDING_ACTIVE for {state.name}"


def lost_share(status: dict, config: FriConfig) -> float:
    """Share of the robot's cycles that brought no new measurement (``max_lost_share`` of FriConfig)."""
    # A robot that kept sending while the client was slow left its messages
    # queued (skipped) or dropped (counter gaps); missed updates themselves
    # are no robot cycles (fri-sim in lockstep waits), and a silence that
    # lasts is max_silence's.
    lost = status["lost"] + status["skipped"] + status["malformed"] + status["implausible"]
    total = status["used"] + lost
    return float(lost / total) if total > 0 else 1.0


def judge_fri_log(log, config: FriConfig) -> tuple[float, list]:
    """See :meth:`FriStation.judge_log`; works on a saved log as well (``load_log``)."""
    problems = []
    state = np.asarray(log.get("session_state", np.zeros(0)))
    time = np.asarray(log.get("time", np.zeros(0)))
    active = np.flatnonzero(state == SessionState.COMMANDING_ACTIVE)
    if not len(active):
        last = SessionState(int(state[-1])).name if len(state) else "no sample"
        problems.append(f"the FRI session never reached COMMANDING_ACTIVE (last state {last})")
    else:
        after = np.flatnonzero(state[active[0] :] != SessionState.COMMANDING_ACTIVE)
        if len(after):
            i = active[0] + after[0]
            problems.append(f"{left_commanding(SessionState(int(state[i])))} at t = {time[i]:.3f} s")
    share = 1.0
    if len(log.get("fri_status", ())):
        status = dict(zip(FRI_STATUS_FIELDS, np.asarray(log["fri_status"])[-1]))
        share = lost_share(status, config)
    if share > config.max_lost_share:
        problems.append(
            f"{100 * share:.2f} % of the robot's cycles were lost (max_lost_share {100 * config.max_lost_share:g} %)"
        )
    return share, problems


def add_fri_station(builder: DiagramBuilder, config: FriConfig, *, name: str = "station") -> FriStation:
    """Build a :class:`FriStation` (binds its UDP socket), add it to ``builder`` as ``name``."""
    station = FriStation(config)
    station.set_name(name)
    builder.AddSystem(station)
    return station
