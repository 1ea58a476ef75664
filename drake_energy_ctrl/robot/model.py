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

A tool (``config.tool.ToolConfig``, a scenario's ``tool:``) is added by
:func:`add_tool`: a rigid body welded to the flange, with its mass, centre of
mass and inertia, its collision shapes (and the same shapes as its visual)
when the plant has a SceneGraph, and the TCP frame fixed to ``iiwa_link_7``.
Welded to link 7, the tool is part of link 7's composite body: the mass
matrix, bias term and gravity of every plant that holds it include it.
"""

from __future__ import annotations

import functools
import pathlib
from dataclasses import dataclass
from importlib import resources

import numpy as np

from pydrake.geometry import SceneGraph
from pydrake.math import RigidTransform, RollPitchYaw
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import CoulombFriction, MultibodyPlant
from pydrake.multibody.tree import FixedOffsetFrame, Frame, ModelInstanceIndex, RigidBody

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


def add_iiwa(plant: MultibodyPlant, model_name: str = "iiwa", tool=None) -> ModelInstanceIndex:
    """Parse the iiwa into ``plant`` and weld ``iiwa_link_0`` to the world at identity.

    Args:
        plant: a MultibodyPlant that is not yet finalized.
        model_name: name of the new model instance (must be unique in ``plant``).
        tool: a validated ``config.tool.ToolConfig`` to fix to the flange
            (:func:`add_tool`), or None for the bare arm.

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
    plant.WeldFrames(plant.world_frame(), plant.GetFrameByName(BASE_LINK, instance), X_W0)
    if tool is not None:
        add_tool(plant, tool, instance)
    return instance


def make_controller_plant(tool=None, scene_graph: SceneGraph | None = None) -> MultibodyPlant:
    """Return a finalized continuous (time_step = 0) plant holding only the iiwa (and its tool).

    It has the default gravity [0, 0, -9.81] m/s^2; the controller uses it for
    kinematics and dynamics (mass matrix with reflected rotor inertia, bias
    term, gravity). The iiwa is model instance ``"iiwa"``.

    Args:
        tool: a validated ``config.tool.ToolConfig`` on the flange, or None.
        scene_graph: a SceneGraph to register the geometry with (the iiwa's
            cylinders and the tool's shapes), for geometry read at build time;
            the caller keeps it alive.  None: no geometry.
    """
    plant = MultibodyPlant(time_step=0.0)
    if scene_graph is not None:
        plant.RegisterAsSourceForSceneGraph(scene_graph)
    add_iiwa(plant, tool=tool)
    plant.Finalize()
    return plant


#: Colour of a tool's visual geometry (RGBA).
TOOL_COLOR = (0.85, 0.55, 0.1, 1.0)


@dataclass(frozen=True)
class ToolParts:
    """What :func:`add_tool` added: the tool's body and its TCP frame (fixed to ``iiwa_link_7``)."""

    body: RigidBody
    tcp: Frame


def shape_pose(shape) -> RigidTransform:
    """Pose X_FS of a tool's collision shape (its ``xyz`` in m, ``rpy`` in rad) in the flange frame F."""
    return RigidTransform(RollPitchYaw(np.asarray(shape.rpy, dtype=float)), np.asarray(shape.xyz, dtype=float))


def add_tool(plant: MultibodyPlant, tool, instance: ModelInstanceIndex | None = None) -> ToolParts:
    """Fix ``tool`` to the flange of the iiwa ``instance`` of a plant that is not yet finalized.

    The tool becomes a rigid body ``tool.name`` whose body frame is the flange
    frame F (:data:`FLANGE_FRAME`), welded to it, with the tool's mass,
    centre of mass and rotational inertia (all in F), so its joint's parent
    body is ``iiwa_link_7``.  When the plant is registered with a SceneGraph,
    each of ``tool.collision`` is registered as collision geometry of that
    body (Coulomb friction 1.0, as the model's links) and as its visual.  The
    TCP is a frame ``tool.tcp.name`` at ``X_FT`` from the flange, fixed to
    ``iiwa_link_7`` (so it can be the controller's end-effector frame).

    Args:
        plant: the plant holding the iiwa, not finalized.
        tool: a validated ``config.tool.ToolConfig``.
        instance: the iiwa's model instance (default: the one named ``"iiwa"``).
    """
    if plant.is_finalized():
        raise ValueError("add_tool() needs a MultibodyPlant that is not yet finalized")
    if instance is None:
        instance = plant.GetModelInstanceByName("iiwa")
    flange = plant.GetFrameByName(FLANGE_FRAME, instance)
    body = plant.AddRigidBody(tool.name, instance, tool.spatial_inertia())
    plant.WeldFrames(flange, body.body_frame(), RigidTransform())
    tcp = plant.AddFrame(FixedOffsetFrame(tool.tcp.name, flange, tool.tcp.X_FT))
    if plant.geometry_source_is_registered():
        friction = CoulombFriction(1.0, 1.0)
        color = np.array(TOOL_COLOR)
        for k, shape in enumerate(tool.collision):
            X_FS = shape_pose(shape)
            plant.RegisterCollisionGeometry(body, X_FS, shape.shape(), f"{tool.name}_collision_{k}", friction)
            plant.RegisterVisualGeometry(body, X_FS, shape.shape(), f"{tool.name}_visual_{k}", color)
    return ToolParts(body=body, tcp=tcp)


def flange_pose_in_link7(plant: MultibodyPlant | None = None) -> RigidTransform:
    """X_7F: the flange frame in the ``iiwa_link_7`` frame, read from the model."""
    plant = plant if plant is not None else _bare_plant()
    return plant.GetFrameByName(FLANGE_FRAME).GetFixedPoseInBodyFrame()


@functools.lru_cache(maxsize=1)
def _bare_plant() -> MultibodyPlant:
    return make_controller_plant()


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
