"""The KUKA LBR iiwa 7 R800 model: file location, names, loading and limits.

The model is ``models/iiwa7_r800.sdf`` (installed as the package data of
``drake_energy_ctrl.models``), written from the ``drake_iiwa7`` variant of the
design parameter table: Drake's iiwa7 kinematics and inertials, the iiwa 7 R800
position, velocity (rad/s) and effort (N m) limits, gear ratio 160 with rotor
inertias (so the mass matrix includes the reflected rotor inertia), zero joint
damping, cylinder collision/visual primitives, a link_5/link_7 collision filter
and the flange frame ``iiwa_link_ee_kuka`` 0.045 m along link 7's +z.

Frames: W is the world, which is also the robot base: ``iiwa_link_0`` is welded
to W at identity (X_W0 = I), its origin on the mounting face with +z up.
"""

from __future__ import annotations

import pathlib
from dataclasses import dataclass
from importlib import resources

import numpy as np

from pydrake.math import RigidTransform
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import ModelInstanceIndex

#: The 7 moving links, base to tip.
LINK_NAMES: tuple[str, ...] = tuple(f"iiwa_link_{i}" for i in range(1, 8))
#: The base link, welded to the world by :func:`add_iiwa`.
BASE_LINK = "iiwa_link_0"
#: The 7 revolute joints, base to tip (generalized coordinates in this order).
JOINT_NAMES: tuple[str, ...] = tuple(f"iiwa_joint_{i}" for i in range(1, 8))
#: The media-flange frame, 0.045 m along +z of ``iiwa_link_7``, same orientation.
FLANGE_FRAME = "iiwa_link_ee_kuka"
#: Number of joints (and actuators) of the arm.
NUM_JOINTS = 7

_SDF_FILE = "iiwa7_r800.sdf"
_MODELS_PACKAGE = "drake_energy_ctrl.models"


def model_directory() -> pathlib.Path:
    """Return the folder holding the installed model files (SDF, package.xml).

    Found through ``importlib.resources`` from the ``drake_energy_ctrl.models``
    package, so it works from an installed wheel as well as from the checkout.
    """
    return pathlib.Path(str(resources.files(_MODELS_PACKAGE)))


def iiwa_sdf_path() -> pathlib.Path:
    """Return the path of the iiwa 7 R800 SDFormat file."""
    return model_directory() / _SDF_FILE


def add_iiwa(plant: MultibodyPlant, model_name: str = "iiwa") -> ModelInstanceIndex:
    """Parse the iiwa into ``plant`` and weld ``iiwa_link_0`` to the world at identity.

    Args:
        plant: a MultibodyPlant that is not yet finalized.
        model_name: name of the new model instance (must be unique in ``plant``).

    Returns:
        The model instance of the iiwa. Its joints are :data:`JOINT_NAMES`, its
        actuators (one per joint) carry the same names.
    """
    if plant.is_finalized():
        raise ValueError("add_iiwa() needs a MultibodyPlant that is not yet finalized")
    parser = Parser(plant)
    parser.SetAutoRenaming(True)
    (instance,) = parser.AddModels(str(iiwa_sdf_path()))
    if plant.GetModelInstanceName(instance) != model_name:
        plant.RenameModelInstance(instance, model_name)
    X_W0 = RigidTransform()
    plant.WeldFrames(
        plant.world_frame(), plant.GetFrameByName(BASE_LINK, instance), X_W0
    )
    return instance


def make_controller_plant() -> MultibodyPlant:
    """Return a finalized continuous (time_step = 0) plant holding only the iiwa.

    It has the default gravity [0, 0, -9.81] m/s^2 and no SceneGraph; the
    controller uses it for kinematics and dynamics (mass matrix with reflected
    rotor inertia, bias term, gravity). The iiwa is model instance ``"iiwa"``.
    """
    plant = MultibodyPlant(time_step=0.0)
    add_iiwa(plant)
    plant.Finalize()
    return plant


@dataclass(frozen=True)
class JointLimits:
    """Per-joint limits of the iiwa, each an array of 7 in :data:`JOINT_NAMES` order.

    Attributes:
        lower: lower position limits, rad.
        upper: upper position limits, rad.
        velocity: velocity limits (symmetric, the upper value), rad/s.
        effort: actuator effort limits (symmetric), N m.
    """

    lower: np.ndarray
    upper: np.ndarray
    velocity: np.ndarray
    effort: np.ndarray


def joint_limits(plant: MultibodyPlant, instance: ModelInstanceIndex | None = None) -> JointLimits:
    """Read the iiwa's joint limits back from ``plant``.

    Args:
        plant: a plant holding the iiwa (finalized or not).
        instance: the iiwa's model instance; if None, the instance named
            ``"iiwa"`` is used.

    Returns:
        The limits of the joints :data:`JOINT_NAMES` and their actuators, as
        parsed from the model (not hard-coded).
    """
    if instance is None:
        instance = plant.GetModelInstanceByName("iiwa")
    lower, upper, velocity, effort = [], [], [], []
    for name in JOINT_NAMES:
        joint = plant.GetJointByName(name, instance)
        lower.append(joint.position_lower_limits()[0])
        upper.append(joint.position_upper_limits()[0])
        velocity.append(joint.velocity_upper_limits()[0])
        actuator = plant.GetJointActuatorByName(name, instance)
        effort.append(actuator.effort_limit())
    return JointLimits(
        lower=np.array(lower),
        upper=np.array(upper),
        velocity=np.array(velocity),
        effort=np.array(effort),
    )
