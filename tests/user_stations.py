"""A station as a Drake user writes one: a plain MultibodyPlant, optionally Drake's gravity compensation, by name.

Not the project's ``SimulatedIiwaStation``: a ``DiagramBuilder().Build()``
exporting the five station ports (``stations.interface``), with
``InverseDynamics(kGravityCompensation)`` and an ``Adder`` on the command when
``gravity`` is True (a robot that compensates gravity itself), without them
when False.  It declares nothing: the caller decides whether to.
"""

import numpy as np

from pydrake.multibody.plant import AddMultibodyPlant, MultibodyPlantConfig
from pydrake.systems.controllers import InverseDynamics
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import Adder, Demultiplexer, PassThrough

from drake_energy_ctrl.robot.model import add_iiwa, make_controller_plant


def add_user_station(builder, q0, *, gravity: bool, time_step: float = 1e-3, name: str = "user_station"):
    """Build the user station, add it to ``builder`` and return it (its plant as ``.plant``)."""
    b = DiagramBuilder()
    plant, _ = AddMultibodyPlant(MultibodyPlantConfig(time_step=time_step), b)
    iiwa = add_iiwa(plant)
    plant.Finalize()
    plant.SetDefaultPositions(iiwa, np.asarray(q0, dtype=float))
    state = plant.get_state_output_port(iiwa)
    if gravity:
        drives = make_controller_plant()  # the drives' own model of the arm, as on a real robot
        g = b.AddSystem(InverseDynamics(drives, InverseDynamics.InverseDynamicsMode.kGravityCompensation))
        total = b.AddSystem(Adder(2, 7))
        b.Connect(state, g.get_input_port_estimated_state())
        b.Connect(g.get_output_port_generalized_force(), total.get_input_port(1))
        command, applied = total.get_input_port(0), total.get_output_port()
    else:
        drives = None
        through = b.AddSystem(PassThrough(7))
        command, applied = through.get_input_port(), through.get_output_port()
    b.Connect(applied, plant.get_actuation_input_port(iiwa))
    demux = b.AddSystem(Demultiplexer(14, 7))
    b.Connect(state, demux.get_input_port())
    b.ExportInput(command, "torque_commanded")
    b.ExportOutput(demux.get_output_port(0), "position_measured")
    b.ExportOutput(demux.get_output_port(1), "velocity_estimated")
    b.ExportOutput(applied, "torque_measured")
    b.ExportOutput(plant.get_generalized_contact_forces_output_port(iiwa), "torque_external")
    station = b.Build()
    station.set_name(name)
    builder.AddSystem(station)
    station.plant = plant
    station._drives = drives  # InverseDynamics keeps a reference to it: keep it alive with the station
    return station
