"""Cartesian walls and joint limits as pure numpy geometry and fields.

- ``base.Wall``: what a wall shape answers (signed distance, repelling direction).
- ``rectangle.RectangleWall`` (from four corners), ``plane.PlaneWall`` (point and
  normal), ``sphere.SphereWall`` (a keep-out sphere) and ``wall_set.WallSet``
  (many walls on many points at once); ``shapes.SHAPES`` registers the shapes a
  scenario can name.
- ``potential``: the kernels of the saturated wall field (eqs. 19-20), of
  joint-limit avoidance (eqs. 23-24) and of the optional zone damping.

No Drake systems here: the torque terms in ``drake_energy_ctrl.control.terms`` wrap
these in LeafSystems.
"""

from drake_energy_ctrl.constraints.base import Wall
from drake_energy_ctrl.constraints.plane import PlaneWall
from drake_energy_ctrl.constraints.potential import (
    JointLimitParameters,
    joint_limit_distance,
    validate_joint_limits,
    wall_field,
    zone_ramp,
)
from drake_energy_ctrl.constraints.rectangle import CORNER_TOLERANCE, RectangleWall
from drake_energy_ctrl.constraints.sphere import SphereWall
from drake_energy_ctrl.constraints.wall_set import WallSet

__all__ = [
    "CORNER_TOLERANCE",
    "JointLimitParameters",
    "PlaneWall",
    "RectangleWall",
    "SphereWall",
    "Wall",
    "WallSet",
    "joint_limit_distance",
    "validate_joint_limits",
    "wall_field",
    "zone_ramp",
]
