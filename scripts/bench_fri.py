#!/usr/bin/env python3
"""Benchmark (not a test) of the FRI loop at 1 kHz on loopback.

Starts ``fri-sim`` (the robot side, a child process, real time:
``--time-scale 1``) and drives it with the FRI station in a Drake simulator
for ``--seconds`` of COMMANDING_ACTIVE, then prints, from the robot's side
(send of a monitoring message -> arrival of the reply that reflects it, the
kernel's receive time stamp):

- the share of COMMANDING_ACTIVE cycles answered within 1 ms and within 5 ms
  (unanswered ones count against it), and over all cycles;
- the p50 / p99 / max reply latency;
- robot aborts, and fri-sim's own stalls (ticks it sent more than one period
  late because its loop was held up) as a share of its ticks, with what timed
  them (``--clock``: fri-sim's compiled tick clock, the default, or its Python
  loop), its send lateness (sent - scheduled, p50 / p99 / max) and its CPU time;

from the client's side, the time from a message's arrival (kernel time stamp)
to its reply leaving (p50 / p99), the station's counters, and, for the
compiled core (``--engine core``, the default), the diagram's own figures:
its ticks (wall time between periodic updates, p50 / p99 / max), its misses
(ticks that started more than one period after their robot time) and the
stale commands the core faded (``stale_command_events``).  With
``--engine python`` it prints the old per-piece breakdown of the Python
client's cycle instead.

With ``--scenario`` the zero-torque client runs right after it against a
fresh fri-sim (``--no-floor`` skips it): the transport floor on the same
machine in the same minute.

A contaminated run fails loudly: with implausible drops, a robot abort, or
fri-sim late in more than 1 % of its own ticks, the script prints one line
and exits 1 instead of a result (``--allow-contaminated`` prints the figures
marked as such).

The client is either the project's controller (``--scenario FILE``: the
scenario's diagram and trajectory, built with ``robot: !Fri``, run as
``drake-energy-ctrl simulate`` runs it: the run's loggers and the streamed
log (``logs.LogStream``) on, unless ``--no-log``; fri-sim starts at its q0)
or a zero-torque source (default), which measures the transport and station
alone.

    python scripts/bench_fri.py --seconds 20
    python scripts/bench_fri.py --seconds 20 --scenario diagrams/scenario1_multi_wall.yaml
    python scripts/bench_fri.py --seconds 60 --scenario diagrams/scenario1_multi_wall.yaml \\
        --realtime-priority 50 --pin --json out/bench_fri.json
"""

import argparse
import collections
import json
import math
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np


class Pieces:
    """Wall time spent in each piece of the client's loop, accumulated over the run."""

    def __init__(self):
        self.total = collections.Counter()
        self.count = collections.Counter()

    def add(self, name, seconds):
        self.total[name] += seconds
        self.count[name] += 1

    def timed(self, name, function):
        def wrapper(*args, **kwargs):
            t0 = time.perf_counter()
            try:
                return function(*args, **kwargs)
            finally:
                self.add(name, time.perf_counter() - t0)
        return wrapper


class _TimedSocket:
    """The client's socket with a timed ``sendto`` (socket objects take no new attributes)."""

    def __init__(self, sock, pieces):
        self._sock, self._pieces = sock, pieces

    def sendto(self, *args):
        t0 = time.perf_counter()
        try:
            return self._sock.sendto(*args)
        finally:
            self._pieces.add("send", time.perf_counter() - t0)

    def __getattr__(self, name):
        return getattr(self._sock, name)


def instrument(station, pieces):
    """Wrap the FRI client's pieces with timers (benchmark only)."""
    client = station.client
    reader = client._reader
    read, wait = reader.read, reader.wait
    woke = [None]  # (start, end) of the last wait

    def timed_wait(timeout):
        t0 = time.perf_counter()
        try:
            return wait(timeout)
        finally:
            t1 = time.perf_counter()
            woke[0] = (t0, t1)
            pieces.add("wait", t1 - t0)

    def timed_read():
        t0 = time.perf_counter()
        try:
            data, address, arrival = read()
        finally:
            pieces.add("receive", time.perf_counter() - t0)
        if woke[0] is not None and arrival < woke[0][1]:
            # The wait returned this late after the datagram arrived: the wake-up.
            late = woke[0][1] - max(arrival, woke[0][0])
            pieces.add("wait", -late)
            pieces.add("wake-up", late)
        woke[0] = None
        return data, address, arrival

    reader.wait = timed_wait
    reader.read = timed_read
    client._receive = pieces.timed("_receive", client._receive)
    client._use = pieces.timed("checks", client._use)
    client._torque_input = pieces.timed("controller", client._torque_input)
    client._reply = pieces.timed("_reply", client._reply)
    codec = client._codec
    codec.decode_monitoring = pieces.timed("decode", codec.decode_monitoring)
    codec.encode_command = pieces.timed("encode", codec.encode_command)
    client._sock = _TimedSocket(client._sock, pieces)


def breakdown(pieces, wall, cycles):
    """(name, us per cycle) of every piece; 'simulator + loggers' is what the others leave of the wall time."""
    t = {k: v for k, v in pieces.total.items()}
    rows = [
        ("wait for the message", t.get("wait", 0.0)),
        ("wake-up (arrival -> wait returns)", t.get("wake-up", 0.0)),
        ("receive (read)", t.get("receive", 0.0)),
        ("decode", t.get("decode", 0.0)),
        ("checks and bookkeeping", t.get("_receive", 0.0) - t.get("wait", 0.0) - t.get("wake-up", 0.0)
         - t.get("receive", 0.0) - t.get("decode", 0.0) + t.get("checks", 0.0)),
        ("controller (torque_commanded)", t.get("controller", 0.0)),
        ("encode", t.get("encode", 0.0)),
        ("send", t.get("send", 0.0)),
        ("reply bookkeeping", t.get("_reply", 0.0) - t.get("encode", 0.0) - t.get("send", 0.0)),
        ("log flush (LogStream)", t.get("flush", 0.0)),
    ]
    rows.append(("simulator + loggers (the rest)", wall - sum(v for _, v in rows)))
    return [(name, 1e6 * seconds / max(cycles, 1)) for name, seconds in rows]


def core_priority(args) -> int:
    """SCHED_FIFO priority of the core's thread: one below fri-sim, one above the diagram's thread."""
    return max(2, args.realtime_priority - 1) if args.realtime_priority > 0 and args.engine == "core" else 0


def build_client(args, scenario_path=None):
    """(built or None, diagram, station, q0) for the chosen client (scenario_path None: zero torque)."""
    from pydrake.systems.framework import DiagramBuilder
    from pydrake.systems.primitives import ConstantVectorSource

    from drake_energy_ctrl.stations.fri.config import FriConfig
    from drake_energy_ctrl.stations.fri.station import add_fri_station

    if scenario_path:
        from drake_energy_ctrl.wiring.builder import build_diagram
        from drake_energy_ctrl.config import Fri, load_scenario

        scenario = load_scenario(scenario_path)
        scenario.duration = args.seconds
        scenario.robot = Fri(port=0, send_period=args.period, startup_timeout=30.0, engine=args.engine,
                             realtime_priority=core_priority(args))
        built = build_diagram(scenario, log=not args.no_log)
        return built, built.diagram, built.station, list(scenario.q0)
    builder = DiagramBuilder()
    station = add_fri_station(builder, FriConfig(port=0, send_period=args.period, startup_timeout=30.0,
                                                 engine=args.engine, realtime_priority=core_priority(args)))
    zero = builder.AddSystem(ConstantVectorSource(np.zeros(7)))
    builder.Connect(zero.get_output_port(), station.GetInputPort("torque_commanded"))
    return None, builder.Build(), station, [0.0, 0.5, 0.0, -1.0, 0.0, 1.0, 0.0]


def run_client(args, built, diagram, station, pieces, out_dir):
    """Simulate as ``run_scenario`` does (chunks, streamed log); return (simulator, wall s)."""
    from pydrake.systems.analysis import Simulator

    simulator = Simulator(diagram)
    context = simulator.get_context()
    stream = None
    if built is not None and built.loggers:
        from drake_energy_ctrl.wiring.logs import LogStream
        from drake_energy_ctrl.studies.run import _warm_up

        stream = LogStream(built, out_dir)
        stream.flush = pieces.timed("flush", stream.flush)
        _warm_up(built, context)
    simulator.Initialize()
    pieces.total.clear()  # the startup (waiting for COMMANDING_ACTIVE) is not a cycle
    pieces.count.clear()
    end = args.seconds
    chunk = max(0.05, end / 200.0)
    wall0 = time.perf_counter()
    t = 0.0
    while t < end:
        t = min(end, t + chunk)
        simulator.AdvanceTo(t)
        if stream is not None:
            stream.flush(context)
    return simulator, time.perf_counter() - wall0


def measure(args, scenario_path):
    """Run one client against a fresh fri-sim; its figures (a dict)."""
    built, diagram, station, q0 = build_client(args, scenario_path)
    pieces = Pieces()
    python_engine = args.engine == "python"
    if python_engine:
        instrument(station, pieces)
    with tempfile.TemporaryDirectory() as tmp:
        stats_path = Path(tmp) / "stats.json"
        robot = subprocess.Popen([
            sys.executable, "-m", "drake_energy_ctrl.fri_sim",
            "--client-port", str(station.local_port()), "--send-period", str(args.period),
            "--q0", ",".join(map(str, q0)), "--active-duration", str(10.0 * args.seconds + 60.0),
            "--spin", str(args.spin), "--stats-json", str(stats_path), "--log-level", "WARNING",
            "--time-scale", "1", "--realtime-priority", str(args.realtime_priority), "--clock", args.clock,
            *(["--cpus", "1"] if args.pin else []),
            # Measure, do not abort: a burst of late replies must not end the run.
            "--command-timeout", "5", "--fair-miss-share", "1.0"])
        try:
            simulator, wall = run_client(args, built, diagram, station, pieces, tmp)
            log = station.received_log()
            robot.terminate()
            robot.wait(timeout=30)
        finally:
            if robot.poll() is None:
                robot.kill()
                robot.wait()
            client = station.client
            core = client.core_counters() if not python_engine else {}
            ticks = client.diagram_tick_times() if not python_engine else np.zeros(0)
            misses, tick_count = ((client.diagram_misses, client.diagram_ticks) if not python_engine else (0, 0))
            station.close(fade_out=False)
        stats = json.loads(stats_path.read_text())

    from drake_energy_ctrl.stations.fri.station import FriStation

    answered = np.isfinite(log["reply_wall_time"])
    processing = (log["reply_wall_time"] - log["wall_time"])[answered]
    context = station.GetMyContextFromRoot(simulator.get_context())
    status = FriStation.status(station.GetOutputPort("fri_status").Eval(context))
    load = os.getloadavg()
    figures = {
        "client": "scenario " + scenario_path if scenario_path else "zero torque",
        "engine": args.engine,
        "logging": bool(built is not None and built.loggers),
        "realtime_priority": args.realtime_priority,
        "pinned": args.pin,
        "load_average_1min": load[0],
        "period_ms": 1e3 * args.period,
        "commanding_s": args.seconds,
        "wall_s": wall,
        "cycles_sent": stats["sent"],
        "cycles_sent_active": stats["sent_active"],
        "share_within_1ms": stats["share_within_1ms"],
        "share_within_5ms": stats["share_within_5ms"],
        "latency_p50_ms": 1e3 * stats["latency_p50"],
        "latency_p99_ms": 1e3 * stats["latency_p99"],
        "latency_max_ms": 1e3 * stats["latency_max"],
        "client_processing_p50_ms": 1e3 * float(np.percentile(processing, 50)) if len(processing) else math.nan,
        "client_processing_p99_ms": 1e3 * float(np.percentile(processing, 99)) if len(processing) else math.nan,
        "robot_aborts": stats["aborts"],
        "robot_stalls": stats["stalls"],
        "robot_ticks_skipped": stats["overruns"],
        "fri_within_1ms": stats["active_share_within_1ms"],
        "fri_within_5ms": stats["active_share_within_5ms"],
        "fri_sim_stall_share": stats["stalls"] / max(stats["sent"], 1),
        "fri_sim_clock": stats.get("clock", "python"),
        "fri_sim_late_ticks": stats.get("clock_late_ticks", 0),
        "fri_sim_clock_thread_stalls": stats.get("clock_thread_stalls", 0),
        "fri_sim_send_lateness_p50_ms": 1e3 * stats.get("send_lateness_p50", math.nan),
        "fri_sim_send_lateness_p99_ms": 1e3 * stats.get("send_lateness_p99", math.nan),
        "fri_sim_send_lateness_max_ms": 1e3 * stats.get("send_lateness_max", math.nan),
        "fri_sim_cpu_s": stats.get("cpu_s", math.nan),
        "station": {k: status[k] for k in ("received", "sent", "missed", "late", "lost", "skipped", "stale",
                                           "reordered", "implausible", "restarts", "overruns")},
    }
    if python_engine:
        cycles = max(pieces.count["controller"], 1)  # replies sent after the start
        figures["breakdown_us_per_cycle"] = dict(breakdown(pieces, wall, cycles))
    else:
        figures["diagram_ticks"] = tick_count
        figures["diagram_misses"] = misses
        figures["diagram_miss_share"] = misses / max(tick_count, 1)
        figures["diagram_tick_p50_ms"] = 1e3 * float(np.percentile(ticks, 50)) if len(ticks) else math.nan
        figures["diagram_tick_p99_ms"] = 1e3 * float(np.percentile(ticks, 99)) if len(ticks) else math.nan
        figures["diagram_tick_max_ms"] = 1e3 * float(np.max(ticks)) if len(ticks) else math.nan
        figures["stale_command_events"] = core.get("stale_events", 0)
        figures["stale_command_cycles"] = core.get("stale_cycles", 0)
        figures["core"] = core
    return figures


def contamination(figures) -> list:
    """Why a run's figures cannot be reported as a result (empty: clean)."""
    why = []
    if figures["station"]["implausible"] > 0:
        why.append(f"{figures['station']['implausible']:.0f} implausible drops")
    if figures["robot_aborts"] > 0:
        why.append(f"{figures['robot_aborts']} robot aborts")
    if figures["fri_sim_stall_share"] > 0.01:
        why.append(f"fri-sim late in {100 * figures['fri_sim_stall_share']:.2f} % of its ticks (> 1 %)")
    return why


def report(f) -> None:
    print(f"FRI loop, {f['client']}, engine {f['engine']}, logging {'on' if f['logging'] else 'off'}, "
          f"{f['period_ms']:.0f} ms period, {f['commanding_s']:.0f} s commanding, {f['cycles_sent']} cycles "
          f"({f['cycles_sent_active']} commanding), wall {f['wall_s']:.1f} s, SCHED_FIFO "
          f"{f['realtime_priority'] or 'off'}{', pinned' if f['pinned'] else ''}, load average "
          f"{f['load_average_1min']:.2f}")
    print(f"  commanding cycles answered within 1 ms: {100 * f['fri_within_1ms']:6.2f} %, within 5 ms: "
          f"{100 * f['fri_within_5ms']:6.2f} % (all cycles: {100 * f['share_within_1ms']:.2f} %, "
          f"{100 * f['share_within_5ms']:.2f} %)")
    print(f"  reply latency p50 {f['latency_p50_ms']:.3f} ms, p99 {f['latency_p99_ms']:.3f} ms, "
          f"max {f['latency_max_ms']:.3f} ms")
    print(f"  client receive->reply p50 {f['client_processing_p50_ms']:.3f} ms, "
          f"p99 {f['client_processing_p99_ms']:.3f} ms")
    print(f"  robot aborts {f['robot_aborts']}; fri-sim stalls {f['robot_stalls']} "
          f"({100 * f['fri_sim_stall_share']:.3f} % of ticks), ticks skipped {f['robot_ticks_skipped']}")
    print(f"  fri-sim clock {f['fri_sim_clock']}: send - scheduled p50 {f['fri_sim_send_lateness_p50_ms']:.3f} ms, "
          f"p99 {f['fri_sim_send_lateness_p99_ms']:.3f} ms, max {f['fri_sim_send_lateness_max_ms']:.3f} ms; "
          f"ticks whose bytes came late {f['fri_sim_late_ticks']}, stalls of the clock's thread itself "
          f"{f['fri_sim_clock_thread_stalls']}; CPU {f['fri_sim_cpu_s']:.1f} s")
    print(f"  station {f['station']}")
    if "diagram_ticks" in f:
        print(f"  diagram: {f['diagram_ticks']} ticks, misses {f['diagram_misses']} "
              f"({100 * f['diagram_miss_share']:.2f} %), tick p50 {f['diagram_tick_p50_ms']:.3f} ms, "
              f"p99 {f['diagram_tick_p99_ms']:.3f} ms, max {f['diagram_tick_max_ms']:.1f} ms; stale commands "
              f"{f['stale_command_events']} times ({f['stale_command_cycles']} cycles faded)")
    if "breakdown_us_per_cycle" in f:
        print("  client wall time per cycle, us:")
        for name, us in f["breakdown_us_per_cycle"].items():
            print(f"    {name:32s} {us:8.1f}")


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=60.0, help="commanding time to measure, s")
    parser.add_argument("--period", type=float, default=0.001, help="FRI send period, s (default 1 ms)")
    parser.add_argument("--scenario", default="", help="drive fri-sim with this scenario's controller")
    parser.add_argument("--no-log", action="store_true", help="with --scenario: no loggers, no streamed log")
    parser.add_argument("--no-floor", action="store_true",
                        help="with --scenario: skip the zero-torque run (the transport floor) after it")
    parser.add_argument("--engine", choices=("core", "python"), default="core",
                        help="the station's client: the compiled core (default) or the Python client")
    parser.add_argument("--spin", type=float, default=0.0003,
                        help="fri-sim's Python loop: busy-poll before each tick, s")
    parser.add_argument("--clock", choices=("compiled", "python"), default="compiled",
                        help="what times fri-sim's ticks: its compiled clock (default) or its Python loop")
    parser.add_argument("--json", default="", help="also write the figures to this JSON file")
    parser.add_argument("--allow-contaminated", action="store_true",
                        help="print the figures of a contaminated run instead of failing")
    parser.add_argument("--realtime-priority", type=int, default=0,
                        help="SCHED_FIFO priority of fri-sim (the core's thread one below it, the diagram "
                             "two below); needs root or CAP_SYS_NICE; 0 = normal scheduling")
    parser.add_argument("--pin", action="store_true", help="client on CPU 0, fri-sim on CPU 1")
    args = parser.parse_args(argv)

    from drake_energy_ctrl.stations.fri.realtime import RealtimeError, use_realtime

    try:  # before anything is built: fail at once, with one line
        use_realtime(max(1, args.realtime_priority - 2) if args.realtime_priority > 0 else 0,
                     [0] if args.pin else None)
    except RealtimeError as error:
        print(f"bench_fri: {error}", file=sys.stderr)
        return 2

    runs = [measure(args, args.scenario or None)]
    if args.scenario and not args.no_floor:
        runs.append(measure(args, None))  # the transport floor, same machine, same minute
    problems = [f"{run['client']}: {', '.join(why)}" for run in runs if (why := contamination(run))]
    if args.json:
        Path(args.json).write_text(json.dumps(runs if len(runs) > 1 else runs[0], indent=2, default=float) + "\n")
    if problems and not args.allow_contaminated:
        print(f"bench_fri: contaminated run, no result: {'; '.join(problems)}", file=sys.stderr)
        return 1
    for run in runs:
        report(run)
    if problems:
        print(f"  CONTAMINATED: {'; '.join(problems)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
