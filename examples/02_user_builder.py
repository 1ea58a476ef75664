"""The energy-aware controller in a diagram you own: your builder, your station, your systems, the project's analysis.

What this shows, in the order a Drake user meets it:

1. A station of your own: a plain ``MultibodyPlant`` with Drake's
   ``InverseDynamics(kGravityCompensation)`` and an ``Adder`` on the command,
   exporting the five station ports by name; ``declare_station`` says that it
   compensates gravity (a station that does not say is refused at build).
2. ``add_energy_controller(builder, scenario, station=...)`` adds the controller,
   the desired pose and the loggers to *your* ``DiagramBuilder`` and returns the
   parts (ports, loggers, the ``RunModel``).
3. Your own wiring before ``Build()``: a custom ``LeafSystem`` (the power the
   controller puts into the arm, tau . v) on the parts' ports, and Drake's
   ``LogVectorOutput`` on it.
4. The run analysed as ``drake-energy-ctrl simulate`` analyses one:
   ``collect_log(parts, root_context)``, the scenario's claims, the figures.

Run it from the repository root::

    python examples/02_user_builder.py --duration 3 --out /tmp/user_builder

``--station shipped`` swaps your station for the project's simulated one
(the same scenario, the same wiring otherwise).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from pydrake.multibody.plant import AddMultibodyPlant, MultibodyPlantConfig
from pydrake.systems.analysis import Simulator
from pydrake.systems.controllers import InverseDynamics
from pydrake.systems.framework import BasicVector, DiagramBuilder, LeafSystem
from pydrake.systems.primitives import Adder, Demultiplexer, LogVectorOutput

from drake_energy_ctrl.analysis.metrics import evaluate_claims, summary_lines
from drake_energy_ctrl.analysis.plots import make_plots
from drake_energy_ctrl.config import load_scenario
from drake_energy_ctrl.robot.model import add_iiwa, make_controller_plant
from drake_energy_ctrl.stations.interface import declare_station
from drake_energy_ctrl.wiring.builder import add_energy_controller, add_station
from drake_energy_ctrl.wiring.logs import collect_log

SCENARIO = Path(__file__).resolve().parents[1] / "diagrams" / "scenario1_multi_wall.yaml"


def add_my_station(builder: DiagramBuilder, q0, time_step: float):
    """A frictionless iiwa 7 whose drives add gravity compensation to the command, as a KUKA in torque mode."""
    b = DiagramBuilder()
    plant, _ = AddMultibodyPlant(MultibodyPlantConfig(time_step=time_step), b)
    iiwa = add_iiwa(plant)
    plant.Finalize()
    plant.SetDefaultPositions(iiwa, np.asarray(q0, dtype=float))
    drives_model = make_controller_plant()  # the drives' own model of the arm, not the simulated plant
    gravity = b.AddNamedSystem("gravity_compensation", InverseDynamics(
        drives_model, InverseDynamics.InverseDynamicsMode.kGravityCompensation))
    drives = b.AddNamedSystem("drives", Adder(2, 7))
    state = plant.get_state_output_port(iiwa)
    b.Connect(state, gravity.get_input_port_estimated_state())
    b.Connect(gravity.get_output_port_generalized_force(), drives.get_input_port(1))
    b.Connect(drives.get_output_port(), plant.get_actuation_input_port(iiwa))
    demux = b.AddNamedSystem("state_demux", Demultiplexer(14, 7))
    b.Connect(state, demux.get_input_port())
    b.ExportInput(drives.get_input_port(0), "torque_commanded")
    b.ExportOutput(demux.get_output_port(0), "position_measured")
    b.ExportOutput(demux.get_output_port(1), "velocity_estimated")
    b.ExportOutput(drives.get_output_port(), "torque_measured")
    b.ExportOutput(plant.get_generalized_contact_forces_output_port(iiwa), "torque_external")
    station = b.Build()
    station.set_name("my_station")
    builder.AddSystem(station)
    station.plant = plant
    station.drives_model = drives_model  # InverseDynamics refers to it: keep it alive with the station
    # The other half of the station contract: it adds gravity itself, so the controller must not.
    return declare_station(station, compensates_gravity=True)


class ControllerPower(LeafSystem):
    """The mechanical power the controller's command puts into the arm, P = tau_commanded . v, W.

    .. pydrake_system::

        name: ControllerPower
        input_ports:
        - tau
        - v
        output_ports:
        - power
    """

    def __init__(self):
        super().__init__()
        self._tau = self.DeclareVectorInputPort("tau", 7)
        self._v = self.DeclareVectorInputPort("v", 7)
        self.DeclareVectorOutputPort("power", 1, self._calc)

    def _calc(self, context, output: BasicVector) -> None:
        output.SetAtIndex(0, float(np.dot(self._tau.Eval(context), self._v.Eval(context))))


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--duration", type=float, default=None, help="simulate this long, s (default: the scenario's)")
    p.add_argument("--out", type=Path, default=Path("user_builder_out"), help="folder for the figures")
    p.add_argument("--station", choices=("mine", "shipped"), default="mine",
                   help="mine: the station above; shipped: the project's simulated iiwa")
    p.add_argument("--scenario", type=Path, default=SCENARIO, help="scenario file (default: scenario 1)")
    args = p.parse_args(argv)
    if args.duration is not None and not args.duration > 0:
        p.error(f"--duration: must be > 0 s, got {args.duration}")

    scenario = load_scenario(args.scenario)
    duration = args.duration if args.duration is not None else scenario.duration

    # Your builder; the project adds to it.
    builder = DiagramBuilder()
    if args.station == "mine":
        station = add_my_station(builder, scenario.q0, scenario.robot.time_step)
    else:
        station = add_station(builder, scenario)  # the scenario's own station (robot: !Sim ...)
    parts = add_energy_controller(builder, scenario, station=station)

    # Your wiring: a system of your own on the parts' ports, and a Drake logger on it.
    power = builder.AddNamedSystem("controller_power", ControllerPower())
    builder.Connect(parts.torque_commanded, power.GetInputPort("tau"))
    builder.Connect(parts.velocity_estimated, power.GetInputPort("v"))
    power_log = LogVectorOutput(power.GetOutputPort("power"), builder, scenario.robot.time_step)
    diagram = builder.Build()

    simulator = Simulator(diagram)
    simulator.AdvanceTo(duration)
    context = simulator.get_context()

    # The project's analysis of your diagram: the same log, claims and figures as `simulate`.
    log = collect_log(parts, context)
    claims = evaluate_claims(log, log.model, scenario.claims)
    figures = make_plots(log, log.model, args.out, figures=scenario.figures)
    P = power_log.FindLog(context).data()[0]

    print(f"station {station.get_name()}: {duration:g} s of {scenario.name}, {len(log['time'])} samples")
    print(f"  controller power: max {P.max():.3f} W, min {P.min():.3f} W ({P.size} samples of your logger)")
    print(f"  max |q - q0| {np.max(np.abs(log['q'] - np.asarray(scenario.q0))):.4f} rad; "
          f"max E_total {np.max(log['E_total']):.3f} J")
    for line in summary_lines(claims):
        print(f"  {line}")
    for f in figures:
        print(f"wrote {f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
