"""The ``fri-sim`` command line: ``drake-energy-ctrl fri-sim ...`` or ``python -m drake_energy_ctrl.fri_sim ...``.

Options map one to one onto ``RobotSimConfig`` and ``FaultConfig``;
``--scenario FILE`` takes the port, send period, protocol and start pose from a
scenario's ``robot: !Fri {...}`` section.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import logging
import os
import signal
import sys
import threading

import numpy as np

from drake_energy_ctrl.fri_sim.faults import MALFORMED_KINDS, FaultConfig
from drake_energy_ctrl.fri_sim.joint_control import COMMAND_MODES
from drake_energy_ctrl.fri_sim.robot import FriRobotSimulator, RobotSimConfig
from drake_energy_ctrl.robot.model import NUM_JOINTS

_log = logging.getLogger("drake_energy_ctrl.fri_sim")


def _floats(text: str) -> list:
    values = [float(v) for v in text.replace(",", " ").split()]
    if len(values) != NUM_JOINTS:
        raise argparse.ArgumentTypeError(f"expected {NUM_JOINTS} comma-separated numbers, got {text!r}")
    return values


def _cpus(text: str) -> list:
    try:
        return [int(cpu) for cpu in text.split(",") if cpu.strip()]
    except ValueError:
        raise ValueError(f"--cpus: comma-separated CPU numbers, got {text!r}") from None


def set_realtime_priority(priority: int) -> bool:
    """Put this process under SCHED_FIFO at ``priority``; log and return False if not allowed."""
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(int(priority)))
        return True
    except (AttributeError, OSError, ValueError) as error:
        _log.warning("fri-sim: cannot use SCHED_FIFO priority %d (%s); normal scheduling", priority, error)
        return False


class _Parser(argparse.ArgumentParser):
    """argparse with one-line errors (exit 2): the message and where to look, not the usage block."""

    def error(self, message):
        self.exit(2, f"error: {self.prog}: {message} (see {self.prog} --help)\n")


def build_parser(prog: str = "drake-energy-ctrl fri-sim") -> argparse.ArgumentParser:
    """The ``fri-sim`` argument parser (defaults from RobotSimConfig and FaultConfig)."""
    d, f = RobotSimConfig(), FaultConfig()
    p = _Parser(
        prog=prog,
        description="Simulated KUKA Sunrise controller for an FRI 1.x client "
        "(iiwa 7 in torque or joint-position mode, real time or lockstep, on a local UDP socket).",
    )
    p.add_argument(
        "--scenario",
        default="",
        help="take q0 and the robot: !Fri settings (port, send period, protocol) from this "
        "scenario file; explicit options still win",
    )
    p.add_argument(
        "--set",
        dest="settings",
        action="append",
        default=[],
        metavar="PATH=VALUE",
        help="with --scenario: set one scenario field first (e.g. --set robot.port=30251); repeatable",
    )
    g = p.add_argument_group("link")
    g.add_argument(
        "--client",
        default=None,
        metavar="HOST:PORT",
        help="the FRI client's address; replies from any other address and port are refused "
        "(default: --client-host, any port of it)",
    )
    g.add_argument("--client-host", default=d.client_host, help="FRI client IP address (default %(default)s)")
    g.add_argument(
        "--client-port",
        type=int,
        default=None,
        help=f"FRI client UDP port (default: the scenario's robot port, else {d.client_port})",
    )
    g.add_argument("--bind-host", default=d.bind_host, help="local address to send from (default %(default)s)")
    g.add_argument("--port", type=int, default=d.port, help="local UDP port, 0 = any free (default %(default)s)")
    g.add_argument(
        "--send-period",
        type=float,
        default=None,
        help=f"FRI send period and plant step, s (default: the scenario's, else {d.send_period})",
    )
    g.add_argument(
        "--protocol",
        default=None,
        help=f"wire generation fri1 | fri2.5 | fri2.7 (default: the scenario's, else {d.protocol})",
    )
    g.add_argument("--receive-multiplier", type=int, default=d.receive_multiplier)
    g.add_argument(
        "--client-command-mode",
        choices=COMMAND_MODES,
        default=d.client_command_mode,
        help="the app's overlay: torque (the client's jointTorque on gravity compensation) or "
        "position (the joints follow the client's jointPosition) (default %(default)s)",
    )
    g.add_argument(
        "--position-bandwidth",
        type=float,
        default=d.position_bandwidth,
        help="position mode: joint controller bandwidth, Hz (default %(default)s)",
    )
    g = p.add_argument_group("session")
    g.add_argument(
        "--q0",
        type=_floats,
        default=None,
        help="initial joint positions, rad, 7 comma-separated (default: the scenario's, else zeros)",
    )
    g.add_argument("--duration", type=float, default=d.duration, help="session length, s; 0 = until stopped")
    g.add_argument(
        "--active-duration",
        type=float,
        default=d.active_duration,
        help="stop this long after commanding starts, s; 0 = no limit",
    )
    g.add_argument(
        "--command-delay",
        type=float,
        default=d.command_delay,
        help="time in MONITORING_READY before the overlay starts, s",
    )
    g.add_argument("--wait-duration", type=float, default=d.wait_duration, help="time in COMMANDING_WAIT, s")
    g.add_argument(
        "--restart-after",
        type=float,
        default=d.restart_after,
        help="after an abort, command again this long after quality is GOOD, s; <0 never",
    )
    g.add_argument(
        "--command-timeout",
        type=float,
        default=d.command_timeout,
        help="abort commanding after this long without a valid reply, s",
    )
    g.add_argument("--quality-window", type=int, default=d.quality_window, help="quality window, cycles")
    for name in ("excellent", "good", "fair"):
        g.add_argument(
            f"--{name}-miss-share",
            type=float,
            default=getattr(d, f"{name}_miss_share"),
            help=f"largest share of late replies in the window for {name.upper()} (default %(default)s)",
        )
    g.add_argument(
        "--time-scale",
        type=float,
        default=d.time_scale,
        help="wall seconds per robot second; >1 runs the robot in slow motion (default %(default)s)",
    )
    g.add_argument(
        "--lockstep",
        action="store_true",
        help="each tick waits for the client's reply (tests and dry runs: no cycle is lost to load)",
    )
    g.add_argument(
        "--lockstep-timeout",
        type=float,
        default=d.lockstep_timeout,
        help="lockstep: longest wait for a reply beyond the tick, s (default %(default)s)",
    )
    g.add_argument(
        "--clock",
        choices=("compiled", "python"),
        default=d.clock,
        help="what times the ticks: compiled (the FRI core's tick clock, a thread sending each tick at its "
        "deadline; real-time runs without --lockstep or faults, which always use the Python loop) or "
        "python (the Python loop) (default %(default)s)",
    )
    g.add_argument(
        "--clock-lead",
        type=float,
        default=d.clock_lead,
        help="compiled clock: prepare each message this long before its deadline, with the replies in by "
        "then; a later reply's torque applies to the message after (default %(default)s s)",
    )
    g.add_argument(
        "--clock-spin",
        type=float,
        default=d.clock_spin,
        help="compiled clock: its thread busy-waits this long before each deadline, s (default %(default)s)",
    )
    g.add_argument(
        "--realtime-priority",
        type=int,
        default=0,
        help="run under SCHED_FIFO at this priority (1-99; needs root or CAP_SYS_NICE), "
        "as drake-iiwa-driver's --sched_fifo; with the compiled clock its thread only; 0 = normal scheduling",
    )
    g.add_argument(
        "--max-catch-up",
        type=int,
        default=d.max_catch_up,
        help="ticks this loop may fall behind and still send (late) before it skips them (default %(default)s)",
    )
    g.add_argument(
        "--cpus",
        default="",
        help="pin fri-sim (with the compiled clock: its thread) to these CPUs (comma-separated numbers); default: any",
    )
    g.add_argument(
        "--spin",
        type=float,
        default=d.spin,
        help="Python loop: busy-poll this long before each tick instead of sleeping, s (default %(default)s)",
    )
    g = p.add_argument_group("faults")
    g.add_argument("--seed", type=int, default=f.seed)
    g.add_argument(
        "--faults-from",
        type=float,
        default=f.start_at,
        help="inject the random faults only from this session time on, s",
    )
    g.add_argument("--loss-rate", type=float, default=f.loss_rate, help="monitoring message loss probability")
    g.add_argument("--reply-loss-rate", type=float, default=f.reply_loss_rate, help="reply loss probability")
    g.add_argument("--delay", type=float, default=f.delay, help="extra monitoring latency, s")
    g.add_argument("--jitter", type=float, default=f.jitter, help="uniform extra latency 0..jitter, s")
    g.add_argument("--reply-delay", type=float, default=f.reply_delay, help="extra reply latency, s")
    g.add_argument("--duplicate-rate", type=float, default=f.duplicate_rate)
    g.add_argument("--reorder-rate", type=float, default=f.reorder_rate)
    g.add_argument("--malformed-rate", type=float, default=f.malformed_rate)
    g.add_argument(
        "--malformed-kinds",
        default=",".join(MALFORMED_KINDS),
        help="comma-separated subset of " + ",".join(MALFORMED_KINDS),
    )
    g.add_argument("--disconnect-at", type=float, default=f.disconnect_at, help="cut the link at, s; <0 never")
    g.add_argument("--reconnect-at", type=float, default=f.reconnect_at, help="restore the link at, s; <0 never")
    g = p.add_argument_group("output")
    g.add_argument("--stats-json", default="", help="write the run statistics to this JSON file")
    g.add_argument("--record-npz", default="", help="write t, q, state, torque per tick to this .npz file")
    g.add_argument("--log-level", default="INFO")
    return p


def configs_from_args(args) -> tuple:
    """(RobotSimConfig, FaultConfig) from parsed arguments."""
    d = RobotSimConfig()
    client_port, send_period, protocol, q0 = d.client_port, d.send_period, d.protocol, d.q0
    if args.scenario:
        from drake_energy_ctrl.config import load_scenario

        from drake_energy_ctrl.config import Fri

        scenario = load_scenario(args.scenario, settings=getattr(args, "settings", ()))
        fri = scenario.robot if isinstance(scenario.robot, Fri) else Fri()  # another station: FRI's defaults
        client_port, send_period, protocol, q0 = fri.port, fri.send_period, fri.protocol, list(scenario.q0)
    client_host, strict = args.client_host, False
    if getattr(args, "client", None):
        host, sep, port = args.client.rpartition(":")
        if not sep or not host or not port.isdigit() or not 0 < int(port) < 65536:
            raise ValueError(f"--client: must be HOST:PORT, e.g. 127.0.0.1:30200, got {args.client!r}")
        client_host, client_port, strict = host, int(port), True
        if args.client_port is not None and args.client_port != client_port:
            raise ValueError(f"--client {args.client} and --client-port {args.client_port} disagree; give one")
    sim = RobotSimConfig(
        client_host=client_host,
        strict_client=strict,
        client_port=args.client_port if args.client_port is not None else client_port,
        bind_host=args.bind_host,
        port=args.port,
        send_period=args.send_period if args.send_period is not None else send_period,
        protocol=args.protocol if args.protocol is not None else protocol,
        q0=list(args.q0) if args.q0 is not None else list(q0),
        duration=args.duration,
        active_duration=args.active_duration,
        command_delay=args.command_delay,
        wait_duration=args.wait_duration,
        restart_after=args.restart_after,
        command_timeout=args.command_timeout,
        quality_window=args.quality_window,
        receive_multiplier=args.receive_multiplier,
        spin=args.spin,
        clock=args.clock,
        clock_lead=args.clock_lead,
        clock_spin=args.clock_spin,
        realtime_priority=max(0, int(getattr(args, "realtime_priority", 0))),
        cpus=_cpus(getattr(args, "cpus", "")),
        max_catch_up=args.max_catch_up,
        time_scale=args.time_scale,
        lockstep=args.lockstep,
        lockstep_timeout=args.lockstep_timeout,
        excellent_miss_share=args.excellent_miss_share,
        good_miss_share=args.good_miss_share,
        fair_miss_share=args.fair_miss_share,
        client_command_mode=args.client_command_mode,
        position_bandwidth=args.position_bandwidth,
    )
    faults = FaultConfig(
        seed=args.seed,
        start_at=args.faults_from,
        loss_rate=args.loss_rate,
        reply_loss_rate=args.reply_loss_rate,
        delay=args.delay,
        jitter=args.jitter,
        reply_delay=args.reply_delay,
        duplicate_rate=args.duplicate_rate,
        reorder_rate=args.reorder_rate,
        malformed_rate=args.malformed_rate,
        malformed_kinds=[k for k in args.malformed_kinds.split(",") if k],
        disconnect_at=args.disconnect_at,
        reconnect_at=args.reconnect_at,
    )
    return sim, faults


def main(argv=None) -> int:
    """Entry point of ``drake-energy-ctrl fri-sim``; returns the exit code."""
    parser = build_parser()
    args = parser.parse_args(argv)
    logging.basicConfig(
        level=getattr(logging, str(args.log_level).upper(), logging.INFO),
        format="%(asctime)s %(levelname)s %(message)s",
    )
    for name in ("duration", "active_duration"):
        value = getattr(args, name)
        if not value >= 0:  # also NaN; 0 means no limit, a negative one would too, silently
            print(f"fri-sim: --{name.replace('_', '-')}: must be >= 0 s (0: no limit), got {value}", file=sys.stderr)
            return 2
    try:
        sim_config, fault_config = configs_from_args(args)
        fault_config.validate()
        robot = FriRobotSimulator(sim_config, fault_config)
    except Exception as error:  # bad options, a bad scenario file, a port in use
        print(
            f"fri-sim: {str(error).strip().splitlines()[0] if str(error).strip() else type(error).__name__}",
            file=sys.stderr,
        )
        return 2

    def on_signal(signum, frame):
        robot.stop()

    # With the compiled clock its thread gets the priority and the CPUs (RobotSimConfig), not the process.
    if args.realtime_priority > 0 and not robot.clocked:
        set_realtime_priority(args.realtime_priority)
    if args.cpus and not robot.clocked:
        try:
            os.sched_setaffinity(0, {int(cpu) for cpu in args.cpus.split(",")})
        except (AttributeError, OSError, ValueError) as error:
            print(f"fri-sim: --cpus {args.cpus}: {error}", file=sys.stderr)
            return 2

    previous = {}
    if threading.current_thread() is threading.main_thread():
        for signum in (signal.SIGINT, signal.SIGTERM):
            previous[signum] = signal.signal(signum, on_signal)
    try:
        host, port = robot.address
        _log.info(
            "fri-sim: sending from %s:%d to %s:%d every %.1f ms%s",
            host,
            port,
            sim_config.client_host,
            sim_config.client_port,
            1e3 * sim_config.send_period,
            "; replies from any other address refused" if sim_config.strict_client else "",
        )
        try:
            stats = robot.run()
        except RuntimeError as error:  # the compiled clock's SCHED_FIFO or pinning refused ("fri-sim clock: ...")
            print(str(error) if str(error).startswith("fri-sim") else f"fri-sim: {error}", file=sys.stderr)
            return 2
        summary = dataclasses.asdict(stats)
        _log.info(
            "fri-sim: sent %d, replies %d, on time %d, missed %d, aborts %d, p50 %.3f ms, p99 %.3f ms",
            stats.sent,
            stats.replies,
            stats.on_time,
            stats.missed,
            stats.aborts,
            1e3 * stats.latency_p50,
            1e3 * stats.latency_p99,
        )
        if args.stats_json:
            with open(args.stats_json, "w") as file:
                json.dump(summary, file, indent=1, default=float)
        if args.record_npz:
            t, q, state, torque = robot.recorded()
            np.savez(args.record_npz, t=t, q=q, state=state, torque=torque)
    finally:
        robot.close()
        for signum, handler in previous.items():
            signal.signal(signum, handler)
    return 0


if __name__ == "__main__":
    sys.exit(main())
