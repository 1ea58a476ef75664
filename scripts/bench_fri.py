#!/usr/bin/env python3
"""Benchmark (not a test) of the FRI loop at 1 kHz on loopback.

Starts ``fri-sim`` (the robot side, a child process) and drives it with the
FRI station in a Drake simulator for ``--seconds`` of COMMANDING_ACTIVE, then
prints, from the robot's side (send of a monitoring message -> arrival of the
reply that reflects it):

- the share of cycles answered within 1 ms and within 5 ms (unanswered ones
  count against it),
- the p50 / p99 / max reply latency,

and, from the client's side, the time from receiving a message to sending its
reply (p50 / p99), plus the station's fault counters.

The client is either the project's controller (``--scenario FILE``: the
scenario's diagram built with ``robot: !Fri``; the fri-sim starts at its q0) or
a zero-torque source (default), which measures the transport and station
alone.

    python scripts/bench_fri.py --seconds 60
    python scripts/bench_fri.py --seconds 20 --scenario diagrams/scenario1_multi_wall.yaml
"""

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np


def build_client(args):
    """(diagram, station) for the chosen client."""
    from pydrake.systems.framework import DiagramBuilder
    from pydrake.systems.primitives import ConstantVectorSource

    from drake_energy_ctrl.fri.config import FriConfig
    from drake_energy_ctrl.stations.fri_station import add_fri_station

    if args.scenario:
        from drake_energy_ctrl.builder import build_diagram
        from drake_energy_ctrl.scenario import load_scenario

        from drake_energy_ctrl.scenario import Fri

        scenario = load_scenario(args.scenario)
        scenario.robot = Fri(port=0, send_period=args.period, startup_timeout=30.0)
        built = build_diagram(scenario, log=False)
        return built.diagram, built.station, list(scenario.q0)
    builder = DiagramBuilder()
    station = add_fri_station(builder, FriConfig(port=0, send_period=args.period, startup_timeout=30.0))
    zero = builder.AddSystem(ConstantVectorSource(np.zeros(7)))
    builder.Connect(zero.get_output_port(), station.GetInputPort("torque_commanded"))
    return builder.Build(), station, [0.0, 0.5, 0.0, -1.0, 0.0, 1.0, 0.0]


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=60.0, help="commanding time to measure, s")
    parser.add_argument("--period", type=float, default=0.001, help="FRI send period, s (default 1 ms)")
    parser.add_argument("--scenario", default="", help="drive fri-sim with this scenario's controller")
    parser.add_argument("--spin", type=float, default=0.0003, help="fri-sim busy-poll before each tick, s")
    parser.add_argument("--json", default="", help="also write the figures to this JSON file")
    parser.add_argument("--realtime-priority", type=int, default=0,
                        help="SCHED_FIFO priority for both fri-sim and the client (root); 0 = off")
    args = parser.parse_args(argv)

    from pydrake.systems.analysis import Simulator

    diagram, station, q0 = build_client(args)
    with tempfile.TemporaryDirectory() as tmp:
        stats_path = Path(tmp) / "stats.json"
        robot = subprocess.Popen([
            sys.executable, "-m", "drake_energy_ctrl.fri_sim",
            "--client-port", str(station.local_port()), "--send-period", str(args.period),
            "--q0", ",".join(map(str, q0)), "--active-duration", str(10.0 * args.seconds + 60.0),
            "--spin", str(args.spin), "--stats-json", str(stats_path), "--log-level", "WARNING",
            "--realtime-priority", str(args.realtime_priority),
            # Measure, do not abort: a burst of late replies must not end the run.
            "--command-timeout", "5", "--fair-miss-share", "1.0"])
        if args.realtime_priority > 0:
            from drake_energy_ctrl.fri_sim.cli import set_realtime_priority

            set_realtime_priority(max(1, args.realtime_priority - 1))
        try:
            simulator = Simulator(diagram)
            simulator.Initialize()
            wall0 = time.perf_counter()
            simulator.AdvanceTo(args.seconds)
            wall = time.perf_counter() - wall0
            robot.terminate()
            robot.wait(timeout=30)
        finally:
            if robot.poll() is None:
                robot.kill()
                robot.wait()
            station.close()
        stats = json.loads(stats_path.read_text())

    from drake_energy_ctrl.stations.fri_station import FriStation

    log = station.received_log()
    answered = np.isfinite(log["reply_wall_time"])
    processing = (log["reply_wall_time"] - log["wall_time"])[answered]
    context = station.GetMyContextFromRoot(simulator.get_context())
    status = FriStation.status(station.GetOutputPort("fri_status").Eval(context))

    figures = {
        "client": "scenario " + args.scenario if args.scenario else "zero torque",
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
        "client_processing_p50_ms": 1e3 * float(np.percentile(processing, 50)),
        "client_processing_p99_ms": 1e3 * float(np.percentile(processing, 99)),
        "robot_aborts": stats["aborts"],
        "robot_stalls": stats["overruns"],
        "station": {k: status[k] for k in ("received", "sent", "missed", "late", "lost", "skipped", "stale",
                                           "reordered", "implausible", "restarts")},
    }
    print(f"FRI loop, {figures['client']}, {figures['period_ms']:.0f} ms period, "
          f"{args.seconds:.0f} s commanding, {stats['sent']} cycles ({stats['sent_active']} commanding), "
          f"wall {wall:.1f} s")
    print(f"  answered within 1 ms: {100 * figures['share_within_1ms']:6.2f} %")
    print(f"  answered within 5 ms: {100 * figures['share_within_5ms']:6.2f} %")
    print(f"  reply latency p50 {figures['latency_p50_ms']:.3f} ms, p99 {figures['latency_p99_ms']:.3f} ms, "
          f"max {figures['latency_max_ms']:.3f} ms")
    print(f"  client receive->reply p50 {figures['client_processing_p50_ms']:.3f} ms, "
          f"p99 {figures['client_processing_p99_ms']:.3f} ms")
    print(f"  robot aborts {stats['aborts']}, robot-side stalls (ticks skipped) {stats['overruns']}; "
          f"station {figures['station']}")
    if args.json:
        Path(args.json).write_text(json.dumps(figures, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
