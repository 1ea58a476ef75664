#!/usr/bin/env python3
"""What the station contract's gravity decision is worth: how far the arm falls from q0 in 0.3 s.

Scenario 1's start pose, frictionless joints, the desired pose at the start
pose (the controller should hold still), 0.3 s on a 1 ms plant, with:

- ``shipped``: the project's simulated station (its drives add gravity);
- ``user, declared True``: a user's station (a plain MultibodyPlant, Drake's
  ``InverseDynamics(kGravityCompensation)`` and an ``Adder`` on the command,
  ``tests/user_stations.py``) declared to compensate gravity;
- ``user without gravity, declared False``: the same station without the
  gravity compensation, the controller adding it;
- ``user, declared False``: the compensating station declared not to
  compensate -- gravity added twice, which is what the builder did to every
  station without a ``compensates_gravity`` attribute before the contract
  (it now refuses such a station).

Prints the largest |q - q0| of each, rad.

    python scripts/measure_station_contract.py
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))

from user_stations import add_user_station  # noqa: E402

from drake_energy_ctrl.config import load_scenario  # noqa: E402
from drake_energy_ctrl.stations.interface import declare_station  # noqa: E402
from drake_energy_ctrl.wiring.builder import add_energy_controller, add_station  # noqa: E402

DURATION = 0.3


def drift(make_station) -> float:
    scenario = load_scenario(ROOT / "diagrams" / "scenario1_multi_wall.yaml",
                             settings=["robot.friction=!NoFriction {}", "trajectory.waypoints=[]"])
    builder = DiagramBuilder()
    station = make_station(builder, scenario)
    add_energy_controller(builder, scenario, station=station, log=False)
    sim = Simulator(builder.Build())
    sim.AdvanceTo(DURATION)
    q = station.GetOutputPort("position_measured").Eval(station.GetMyContextFromRoot(sim.get_context()))
    return float(np.max(np.abs(q - np.asarray(scenario.q0))))


def user(gravity: bool, declared: bool):
    return lambda builder, scenario: declare_station(add_user_station(builder, scenario.q0, gravity=gravity),
                                                     compensates_gravity=declared)


def main() -> int:
    cases = {
        "shipped": lambda builder, scenario: add_station(builder, scenario),
        "user, declared True": user(True, True),
        "user without gravity, declared False": user(False, False),
        "user, declared False (gravity twice)": user(True, False),
    }
    print(f"largest |q - q0| after {DURATION} s at scenario 1's start pose, frictionless:")
    for name, make in cases.items():
        print(f"  {name:38s} {drift(make):.3g} rad")
    return 0


if __name__ == "__main__":
    sys.exit(main())
