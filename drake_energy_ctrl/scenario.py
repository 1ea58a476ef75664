"""Scenario files: the public entry point (the definitions live in ``drake_energy_ctrl.config``).

``load_scenario(path)`` reads and checks a scenario file into a ``Scenario``;
a wrong file raises ``ScenarioError`` with one line naming the file, the
field and the value.  See the README, "Writing a scenario", and
``drake_energy_ctrl/config/scenario.py`` for every field with its unit.
"""

from drake_energy_ctrl.config.people import (
    MAX_HAND_SPEED,
    CartesianHand,
    CartesianPush,
    Hand,
    JointHand,
    JointPush,
    Push,
)
from drake_energy_ctrl.config.robot import ROBOTS, Fri, Lcm, Robot, Sim
from drake_energy_ctrl.config.scenario import (
    CONTROLLER_MODES,
    ControllerConfig,
    JointLimitConfig,
    LoggingConfig,
    Scenario,
    ScenarioError,
    TrajectoryConfig,
    WallConfig,
    WallFieldConfig,
    WaypointConfig,
    load_scenario,
    loads_scenario,
    validate_scenario,
)
from drake_energy_ctrl.config.model_checks import wall_shapes
from drake_energy_ctrl.constraints.plane import Plane
from drake_energy_ctrl.constraints.rectangle import Rectangle
from drake_energy_ctrl.constraints.shapes import SHAPES, WallShape

__all__ = [
    "CONTROLLER_MODES",
    "MAX_HAND_SPEED",
    "ROBOTS",
    "SHAPES",
    "CartesianHand",
    "CartesianPush",
    "ControllerConfig",
    "Fri",
    "Hand",
    "JointHand",
    "JointLimitConfig",
    "JointPush",
    "Lcm",
    "LoggingConfig",
    "Plane",
    "Push",
    "Rectangle",
    "Robot",
    "Scenario",
    "ScenarioError",
    "Sim",
    "TrajectoryConfig",
    "WallConfig",
    "WallFieldConfig",
    "WallShape",
    "WaypointConfig",
    "load_scenario",
    "loads_scenario",
    "validate_scenario",
    "wall_shapes",
]
