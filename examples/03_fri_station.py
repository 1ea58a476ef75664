"""Swap the simulated robot for the FRI station and drive fri-sim over UDP on 127.0.0.1.

    python examples/03_fri_station.py                  # 3 s of scenario 1 over FRI
    python examples/03_fri_station.py --duration 0.5

The scenario is scenario 1 with one section changed, ``robot: !Fri``: the
controller diagram is the same, only the station differs.  The station binds a
free UDP port on the loopback address; ``fri-sim`` (the robot-side simulator,
``python -m drake_energy_ctrl.fri_sim``) runs as a child process and talks to
it there, in lockstep (each robot tick waits for the reply), so a busy machine
slows the run down instead of losing cycles.  On a real robot the same station
talks to the KUKA controller instead (docs: "The FRI station and fri-sim").
"""

import argparse
import subprocess
import sys
from importlib.resources import files

from pydrake.systems.analysis import Simulator

from drake_energy_ctrl.analysis.metrics import evaluate_claims
from drake_energy_ctrl.config import Fri, load_scenario
from drake_energy_ctrl.wiring.builder import build_diagram
from drake_energy_ctrl.wiring.logs import collect_log

SCENARIO_1 = files("drake_energy_ctrl.scenarios") / "scenario1_multi_wall.yaml"


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=3.0, help="controller seconds to run (default 3)")
    args = parser.parse_args(argv)

    scenario = load_scenario(SCENARIO_1)
    scenario.duration = args.duration
    scenario.robot = Fri(
        host="127.0.0.1",      # fri-sim on this machine
        port=0,                # any free local port; fri-sim is told which
        startup_timeout=30.0,  # fri-sim imports Drake before it sends its first message
        late_factor=10.0,      # lockstep: the robot waits for the reply, so messages come late
        receive_timeout=5.0,   # lockstep: a loaded machine delays a message, it never loses one
    )
    built = build_diagram(scenario)
    station = built.station
    robot = subprocess.Popen([
        sys.executable, "-m", "drake_energy_ctrl.fri_sim", "--client-port", str(station.local_port()),
        "--send-period", str(scenario.robot.send_period), "--q0", ",".join(map(str, scenario.q0)),
        "--active-duration", str(args.duration + 20.0), "--lockstep", "--log-level", "WARNING"])
    try:
        simulator = Simulator(built.diagram)
        simulator.Initialize()
        simulator.AdvanceTo(args.duration)
        log = collect_log(built, simulator.get_context())
        status = station.status(station.GetOutputPort("fri_status").Eval(
            station.GetMyContextFromRoot(simulator.get_context())))
    finally:
        station.close()
        robot.terminate()
        robot.wait(timeout=20)

    print(f"over FRI: {log['time'][-1]:.3f} s, {len(log['time'])} samples; station counters:")
    print("  " + ", ".join(f"{k} {v}" for k, v in status.items() if v))
    for claim in evaluate_claims(log, log.model, scenario.claims):
        print(f"  {'PASS' if claim.passed else 'FAIL'} {claim.name}: {claim.value:.4g} {claim.unit}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
