"""Layer 3: the scenario: the typed configuration of a run, read with pydrake's YAML tools.

``load_scenario(path)`` reads and checks a scenario file into a ``Scenario``;
a wrong file raises ``ScenarioError`` with one line naming the file, the
field and the value.  ``drake_energy_ctrl/config/scenario.py`` and
``drake_energy_ctrl/config/sections.py`` document every field with its unit.

- ``scenario``: ``Scenario``, ``load_scenario`` (overlays, ``--set``), ``validate_scenario``;
- ``sections``: the sections of a scenario (``ControllerConfig``, ``WallConfig``, ``JointLimitConfig``, ...);
- ``yaml_checks``: the checks on the YAML text before it is read (alias bombs, keys written twice);
- ``robot``: the stations a scenario's ``robot:`` names (``!Sim``, ``!Fri``, ``!Lcm``);
- ``people``: hands and pushes (``!CartesianHand``, ``!JointHand``, ``!CartesianPush``, ``!JointPush``);
- ``tool``: a tool on the flange (mass, inertia, ``!Box``/``!Cylinder``/``!Sphere``/``!Capsule`` shapes, TCP frame);
- ``claims``: the claim kinds a scenario lists (``!MinWallDistance``, ...) and their parameter checks;
- ``figures``: the figure names a scenario may ask for;
- ``loading``: ``yaml_load_typed`` with one-line errors naming the field;
- ``model_checks``: the checks against the robot model.

The wall shapes (``!Rectangle``, ``!Plane``, ...) are registered in
``drake_energy_ctrl.constraints.shapes``.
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
