"""``drake-energy-ctrl view SCENARIO``: the cell drawn in Meshcat, with nothing that can move a robot.

The diagram holds no station of any kind (no simulated plant, no FRI or LCM
endpoint, no socket): the arm is drawn by the visualisation plant of
``viz.robot`` at the scenario's start posture ``q0``, and the controller
is built only to compute, at that posture and at rest, what a run would draw
(the constrained points coloured by sigma, the desired pose at t = 0, lambda,
beta, E_total and the closest wall distance).  Its torque output is connected to
nothing.  So a wall layout can be checked against the cell, also for a
``robot: !Fri`` or ``!Lcm`` scenario, before anything is started.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource

from drake_energy_ctrl.wiring.builder import desired_trajectory
from drake_energy_ctrl.control.controller import EnergyAwareController
from drake_energy_ctrl.control.desired_pose import DesiredPoseSource
from drake_energy_ctrl.robot.model import make_controller_plant
from drake_energy_ctrl.wiring.run_model import RunModel
from drake_energy_ctrl.viz.cell import CellView
from drake_energy_ctrl.viz.robot import add_visualization_plant
from drake_energy_ctrl.viz.scene import CAMERA, _VIEW_INPUTS
from drake_energy_ctrl.viz.walls import draw_walls


@dataclass
class BuiltView:
    diagram: object
    model: RunModel
    controller: EnergyAwareController


def build_view(scenario, meshcat) -> BuiltView:
    """The view-only diagram of a scenario (see the module docstring); draws the walls now."""
    plant = make_controller_plant(scenario.tool)
    model = RunModel.from_scenario(scenario, plant)
    meshcat.Delete()
    meshcat.SetCameraPose(*(np.asarray(p, dtype=float) for p in CAMERA))
    draw_walls(meshcat, model)
    b = DiagramBuilder()
    q0 = np.asarray(scenario.q0, dtype=float)
    q = b.AddNamedSystem("q0", ConstantVectorSource(q0))
    v = b.AddNamedSystem("at_rest", ConstantVectorSource(np.zeros(len(q0))))
    add_visualization_plant(b, q.get_output_port(), meshcat, tool=scenario.tool)
    controller = b.AddSystem(EnergyAwareController(plant, model.controller))
    b.Connect(q.get_output_port(), controller.GetInputPort("position"))
    b.Connect(v.get_output_port(), controller.GetInputPort("velocity"))
    cell = b.AddNamedSystem("cell_view", CellView(meshcat, model))
    for name in _VIEW_INPUTS:
        b.Connect(controller.GetOutputPort(name), cell.GetInputPort(name))
    if not model.manual_guidance:
        desired = b.AddNamedSystem("desired_pose", DesiredPoseSource(desired_trajectory(scenario, plant)))
        b.Connect(desired.GetOutputPort("X_WD"), controller.GetInputPort("X_WD"))
        b.Connect(desired.GetOutputPort("X_WD"), cell.GetInputPort("X_WD"))
    diagram = b.Build()
    diagram.set_name(f"view_{scenario.name}")
    return BuiltView(diagram, model, controller)


def show(scenario, meshcat, *, html=None, wait: float | None = None) -> BuiltView:
    """Draw the scenario's cell, optionally save it as a static page, then keep Meshcat open ``wait`` s
    (None: until interrupted)."""
    view = build_view(scenario, meshcat)
    simulator = Simulator(view.diagram)
    simulator.Initialize()  # publishes the drawing once; time does not advance
    if html is not None:
        from pathlib import Path

        Path(html).write_text(meshcat.StaticHtml())
    if wait is None:
        while True:
            time.sleep(1.0)
    elif wait > 0:
        time.sleep(wait)
    return view
