"""Simulate a shipped scenario, print its claims and write its logs and figures.

    python examples/01_simulate.py                   # scenario 1, all 20 s, into out/example_01/
    python examples/01_simulate.py --duration 1.0    # a short run
    python examples/01_simulate.py --scenario my.yaml --out out/mine

The same as ``drake-energy-ctrl simulate``, from Python: load the typed scenario,
then ``run_scenario`` builds the diagram, simulates it, judges the log and writes
``log.npz``, ``metrics.json`` and the figures.
"""

import argparse
from importlib.resources import files
from pathlib import Path

from drake_energy_ctrl.config import load_scenario
from drake_energy_ctrl.studies.run import run_scenario

#: The shipped scenarios travel with the package (``diagrams/`` in a checkout).
SCENARIO_1 = files("drake_energy_ctrl.scenarios") / "scenario1_multi_wall.yaml"


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default=str(SCENARIO_1), help="scenario YAML file (default: scenario 1)")
    parser.add_argument("--duration", type=float, default=None, help="simulated seconds (default: the scenario's)")
    parser.add_argument("--out", default="out/example_01", help="output folder")
    parser.add_argument("--no-plots", action="store_true", help="skip the figures")
    args = parser.parse_args(argv)

    scenario = load_scenario(args.scenario)
    log, claims, run = run_scenario(scenario, Path(args.out), duration=args.duration, progress=False,
                                    plots=not args.no_plots)
    print(f"{scenario.name}: {log['time'][-1]:.3f} s simulated, status {run['status']}")
    for claim in claims:
        verdict = "PASS" if claim.passed else "FAIL"
        print(f"  {verdict} {claim.name}: {claim.value:.4g} {claim.unit} ({claim.relation} {claim.bound:g})")
    print(f"wrote {args.out}/")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
