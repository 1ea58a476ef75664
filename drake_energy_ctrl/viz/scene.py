"""The whole cell view wired into a run's diagram (the entry point ``builder.build_diagram`` calls)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from drake_energy_ctrl.viz.cell import CellView
from drake_energy_ctrl.viz.robot import RobotView, add_robot_view
from drake_energy_ctrl.viz.walls import Drawn, draw_walls

#: The camera's place and target (W, m): in front of the robot, below a 0.9 m ceiling, on the allowed side.
CAMERA = ((-0.3, -2.1, 0.8), (-0.15, 0.0, 0.5))

#: The controller outputs ``CellView`` reads, by its input name (the same names).
_VIEW_INPUTS = ("point_positions", "sigma", "wall_distance", "ee_position", "lambda", "beta", "E_total", "fault")


def make_meshcat(port: int | None = None):
    """A Meshcat server that listens on localhost only (never on other interfaces)."""
    from pydrake.geometry import Meshcat, MeshcatParams

    params = MeshcatParams(host="localhost")
    if port is not None:
        params.port = port
    return Meshcat(params)


@dataclass
class CellViewParts:
    """What ``add_cell_view`` added."""

    robot: RobotView
    cell: CellView
    walls: list[Drawn]


def add_cell_view(builder, station, controller, meshcat, model, desired_port=None) -> CellViewParts:
    """Draw the walls now; add the arm's visualiser and the ``CellView`` of the controller's outputs.

    ``desired_port``: the X_WD the controller follows (None: no triad moves, as in manual guidance).
    """
    meshcat.Delete()
    meshcat.SetCameraPose(*(np.asarray(p, dtype=float) for p in CAMERA))
    drawn = draw_walls(meshcat, model)
    robot = add_robot_view(builder, station, meshcat, tool=model.tool.config if model.tool is not None else None)
    cell = builder.AddNamedSystem("cell_view", CellView(meshcat, model))
    for name in _VIEW_INPUTS:
        builder.Connect(controller.GetOutputPort(name), cell.GetInputPort(name))
    if desired_port is not None:
        builder.Connect(desired_port, cell.GetInputPort("X_WD"))
    return CellViewParts(robot, cell, drawn)
