"""Cartesian walls and joint limits as pure numpy geometry and fields.

- ``base.Wall``: what a wall shape answers (signed distance, repelling direction).
- ``rectangle.RectangleWall`` (from four corners), ``plane.PlaneWall`` (point and
  normal), ``sphere.SphereWall`` (a keep-out sphere) and ``rectangle.WallSet``
  (many walls on many points at once); ``shapes.SHAPES`` registers the shapes a
  scenario can name.
- ``potential``: eq. 19 and the saturated wall force and wrench (eqs. 17-20),
  joint-limit avoidance (eqs. 23-24) and the optional zone damping.

No Drake systems here: the torque terms in ``drake_energy_ctrl.terms`` wrap
these in LeafSystems.
"""

from drake_energy_ctrl.constraints.base import Wall
from drake_energy_ctrl.constraints.plane import PlaneWall
from drake_energy_ctrl.constraints.potential import (
    JointLimitParameters,
    WallFieldParameters,
    joint_limit_distance,
    joint_limit_torque,
    joint_zone_damping_torque,
    sigma,
    validate_joint_limits,
    validate_wall_field,
    wall_force,
    wall_force_magnitude,
    wall_repelling_wrench,
    wall_zone_damping_force,
    zone_ramp,
)
from drake_energy_ctrl.constraints.rectangle import CORNER_TOLERANCE, RectangleWall, WallSet
from drake_energy_ctrl.constraints.sphere import SphereWall

__all__ = [
    "CORNER_TOLERANCE",
    "JointLimitParameters",
    "PlaneWall",
    "RectangleWall",
    "SphereWall",
    "Wall",
    "WallFieldParameters",
    "WallSet",
    "joint_limit_distance",
    "joint_limit_torque",
    "joint_zone_damping_torque",
    "sigma",
    "validate_joint_limits",
    "validate_wall_field",
    "wall_force",
    "wall_force_magnitude",
    "wall_repelling_wrench",
    "wall_zone_damping_force",
    "zone_ramp",
]
