"""Cartesian walls and joint limits as pure numpy geometry and fields.

- ``potential``: eq. 19 and the saturated wall force and wrench (eqs. 17-20),
  joint-limit avoidance (eqs. 23-24) and the optional zone damping.

No Drake systems here: the torque terms in ``drake_energy_ctrl.terms`` wrap
these in LeafSystems.
"""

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
)

__all__ = [
    "JointLimitParameters",
    "WallFieldParameters",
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
]
