"""A tool on the flange: ``tool: {mass, com, inertia, collision: [...], tcp: {...}}``.

A gripper, a probe or any payload fixed to the iiwa's media flange.  Every
number is in the flange frame F, ``iiwa_link_ee_kuka`` of
``models/iiwa7_r800.sdf``: 0.045 m along link 7's +z, with link 7's
orientation (z out of the flange, along joint 7's axis).

- ``mass`` (kg), ``com`` (m, in F) and the rotational inertia about the centre
  of mass, axes of F, kg m^2: ``inertia: [Ixx, Iyy, Izz, Ixy, Ixz, Iyz]``
  (Drake's ``RotationalInertia`` order) or ``inertia_matrix: 3x3``.  It must be
  symmetric, positive definite and satisfy the triangle inequalities of its
  principal moments (each at most the sum of the other two), as every rigid
  body's does.
- ``collision``: one or more shapes, each with its pose in F (``xyz`` m,
  ``rpy`` rad, Drake's roll-pitch-yaw): ``!Box {size}`` (edge lengths),
  ``!Cylinder {radius, length}``, ``!Sphere {radius}``, ``!Capsule {radius,
  length}`` (the cylinder and the capsule along their own z; a capsule's
  ``length`` is its cylinder's, without the caps).  They are the tool's
  collision geometry and its visual.
- ``tcp``: the tool centre point frame T, ``{name, xyz, rpy}`` in F; its name
  (default ``tool_tcp``) can be the controller's ``end_effector_frame``.

``drake_energy_ctrl.robot.model.add_tool`` makes the tool a rigid body welded to the
flange (so it moves with link 7) in the simulated plant and in the
controller's plant, and the TCP a frame fixed to link 7.  The real robot's own
controller compensates gravity with the load data configured on the robot:
:func:`kuka_load_data` gives them in KUKA's terms.
"""

from __future__ import annotations

import dataclasses
import functools
import itertools
import math
import typing
from dataclasses import dataclass, field

import numpy as np

from drake_energy_ctrl.robot.model import shape_pose
from drake_energy_ctrl.common.validation import ConfigError, check_finite, check_positive, within

#: The iiwa 7 R800's rated payload, kg (KUKA's LBR iiwa data sheet).
MAX_TOOL_MASS = 7.0
#: Farthest a tool's centre of mass, TCP or shape centre may be from the flange, m:
#: beyond it the "tool" is a second arm, not a payload the drives' model can carry.
MAX_TOOL_REACH = 1.0
#: Relative tolerance of the triangle inequalities (a flat plate meets one with equality).
_TRIANGLE_TOL = 1e-9


def _zero3() -> list[float]:
    return [0.0, 0.0, 0.0]


def _check_pose(shape) -> None:
    p = check_finite("xyz", shape.xyz, shape=(3,))
    check_finite("rpy", shape.rpy, shape=(3,))
    if np.linalg.norm(p) > MAX_TOOL_REACH:
        raise ConfigError(f"xyz: {np.linalg.norm(p):.3g} m from the flange, more than {MAX_TOOL_REACH:g} m")


def _pose(xyz, rpy):
    from pydrake.math import RigidTransform, RollPitchYaw

    return RigidTransform(RollPitchYaw(np.asarray(rpy, dtype=float)), np.asarray(xyz, dtype=float))


@dataclass
class Box:
    """A box: ``!Box {size: [x, y, z], xyz, rpy}``, edge lengths in m, centred at its pose."""

    # Edge lengths along the box's own x, y, z, m.
    size: list[float] = field(default_factory=_zero3)
    # Pose of the box's centre in the flange frame: position (m) and roll-pitch-yaw (rad).
    xyz: list[float] = field(default_factory=_zero3)
    rpy: list[float] = field(default_factory=_zero3)

    def validate(self) -> None:
        """Raise ``ConfigError`` naming the field."""
        size = check_finite("size", self.size, shape=(3,))
        if not np.all(size > 0):
            raise ConfigError(f"size: edge lengths must be > 0 m, got {size.tolist()}")
        _check_pose(self)

    def shape(self):
        """The Drake shape (``pydrake.geometry.Box``)."""
        from pydrake.geometry import Box as DrakeBox

        return DrakeBox(*map(float, self.size))


@dataclass
class Cylinder:
    """A cylinder along its own z: ``!Cylinder {radius, length, xyz, rpy}``, m, centred at its pose."""

    radius: float = 0.0
    length: float = 0.0
    xyz: list[float] = field(default_factory=_zero3)
    rpy: list[float] = field(default_factory=_zero3)

    def validate(self) -> None:
        """Raise ``ConfigError`` naming the field."""
        check_positive("radius", self.radius)
        check_positive("length", self.length)
        _check_pose(self)

    def shape(self):
        """The Drake shape (``pydrake.geometry.Cylinder``)."""
        from pydrake.geometry import Cylinder as DrakeCylinder

        return DrakeCylinder(float(self.radius), float(self.length))


@dataclass
class Sphere:
    """A sphere: ``!Sphere {radius, xyz}``, m, centred at ``xyz`` (``rpy`` is accepted and changes nothing)."""

    radius: float = 0.0
    xyz: list[float] = field(default_factory=_zero3)
    rpy: list[float] = field(default_factory=_zero3)

    def validate(self) -> None:
        """Raise ``ConfigError`` naming the field."""
        check_positive("radius", self.radius)
        _check_pose(self)

    def shape(self):
        """The Drake shape (``pydrake.geometry.Sphere``)."""
        from pydrake.geometry import Sphere as DrakeSphere

        return DrakeSphere(float(self.radius))


@dataclass
class Capsule:
    """A capsule along its own z: ``!Capsule {radius, length, xyz, rpy}``; ``length`` without the caps, m."""

    radius: float = 0.0
    length: float = 0.0
    xyz: list[float] = field(default_factory=_zero3)
    rpy: list[float] = field(default_factory=_zero3)

    def validate(self) -> None:
        """Raise ``ConfigError`` naming the field."""
        check_positive("radius", self.radius)
        check_positive("length", self.length)
        _check_pose(self)

    def shape(self):
        """The Drake shape (``pydrake.geometry.Capsule``)."""
        from pydrake.geometry import Capsule as DrakeCapsule

        return DrakeCapsule(float(self.radius), float(self.length))


#: The collision shapes of ``tool.collision``; an untagged entry is the first.
TOOL_SHAPES = (Box, Cylinder, Sphere, Capsule)

#: The type of one ``tool.collision`` entry.
ToolShape = typing.Union[TOOL_SHAPES]


@dataclass
class TcpConfig:
    """The tool centre point frame T: its name and its pose in the flange frame."""

    # Frame name; it can be controller.end_effector_frame.
    name: str = "tool_tcp"
    # Position (m) and roll-pitch-yaw (rad) of T in the flange frame F.
    xyz: list[float] = field(default_factory=_zero3)
    rpy: list[float] = field(default_factory=_zero3)

    def validate(self) -> None:
        """Raise ``ConfigError`` naming the field."""
        if not self.name.strip():
            raise ConfigError("name: must not be empty")
        _check_pose(self)

    @property
    def X_FT(self):
        """Pose of T in the flange frame F (a ``RigidTransform``)."""
        return _pose(self.xyz, self.rpy)


@dataclass
class ToolConfig:
    """A tool fixed to the flange (see the module docstring); every quantity in the flange frame F."""

    # Name of the tool's rigid body in the plants.
    name: str = "tool"
    # Mass, kg (> 0, at most the iiwa 7's rated payload of 7 kg).
    mass: typing.Optional[float] = None
    # Centre of mass in F, m.
    com: list[float] = field(default_factory=_zero3)
    # Rotational inertia about the centre of mass, axes of F, kg m^2: six numbers
    # [Ixx, Iyy, Izz, Ixy, Ixz, Iyz], or the 3x3 matrix in inertia_matrix (give one).
    inertia: typing.Optional[list[float]] = None
    inertia_matrix: typing.Optional[list[list[float]]] = None
    # Collision shapes (also drawn): !Box {size}, !Cylinder {radius, length},
    # !Sphere {radius}, !Capsule {radius, length}, each with xyz (m) and rpy (rad) in F.
    collision: list[ToolShape] = field(default_factory=list)
    # The tool centre point frame: {name: tool_tcp, xyz, rpy} in F.
    tcp: TcpConfig = field(default_factory=TcpConfig)

    def validate(self) -> None:
        """Raise ``ConfigError`` naming the field (``mass: ...``, ``collision[1].radius: ...``)."""
        if not self.name.strip():
            raise ConfigError("name: must not be empty")
        if self.mass is None:
            raise ConfigError("mass: must be given, kg")
        mass = check_positive("mass", self.mass)
        if mass > MAX_TOOL_MASS:
            raise ConfigError(f"mass: {mass:g} kg exceeds the iiwa 7 R800's rated payload of {MAX_TOOL_MASS:g} kg")
        com = check_finite("com", self.com, shape=(3,))
        if np.linalg.norm(com) > MAX_TOOL_REACH:
            raise ConfigError(f"com: {np.linalg.norm(com):.3g} m from the flange, more than {MAX_TOOL_REACH:g} m")
        self.rotational_inertia()
        if not self.collision:
            raise ConfigError("collision: must list at least one shape (!Box, !Cylinder, !Sphere or !Capsule)")
        for i, shape in enumerate(self.collision):
            with within(f"collision[{i}]"):
                shape.validate()
        with within("tcp"):
            self.tcp.validate()
        reserved = _model_names()
        for key, name in (("name", self.name), ("tcp.name", self.tcp.name)):
            if name in reserved:
                raise ConfigError(f"{key}: {name!r} is already a frame of the iiwa model; choose another name")
        if self.tcp.name == self.name:
            raise ConfigError(f"tcp.name: {self.tcp.name!r} is the tool body's name too; choose another name")

    def rotational_inertia(self) -> np.ndarray:
        """The inertia about the centre of mass as a checked 3x3 matrix, kg m^2.

        Raises ``ConfigError`` naming ``inertia`` (or ``inertia_matrix``) when it is
        missing, given twice, not symmetric, not positive definite or breaks a
        triangle inequality of its principal moments.
        """
        if (self.inertia is None) == (self.inertia_matrix is None):
            raise ConfigError(
                "inertia: give either inertia: [Ixx, Iyy, Izz, Ixy, Ixz, Iyz] or inertia_matrix: 3x3 "
                "(kg m^2, about the centre of mass)" + (", not both" if self.inertia is not None else "")
            )
        if self.inertia is not None:
            key = "inertia"
            ixx, iyy, izz, ixy, ixz, iyz = check_finite(key, self.inertia, shape=(6,))
            I = np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])
        else:
            key = "inertia_matrix"
            I = check_finite(key, self.inertia_matrix, shape=(3, 3))
            if not np.allclose(I, I.T, rtol=1e-9, atol=1e-12):
                raise ConfigError(f"{key}: must be symmetric, got {I.tolist()}")
            I = 0.5 * (I + I.T)
        moments = np.linalg.eigvalsh(I)
        if not moments[0] > 0:
            raise ConfigError(f"{key}: must be positive definite (principal moments {_fmt(moments)} kg m^2)")
        small, mid, large = moments
        if large > (small + mid) * (1 + _TRIANGLE_TOL):
            raise ConfigError(
                f"{key}: principal moments {_fmt(moments)} kg m^2 break the triangle inequality "
                f"({large:.6g} > {small:.6g} + {mid:.6g}); no rigid body has them"
            )
        return I

    def spatial_inertia(self):
        """Drake's ``SpatialInertia`` of the tool about the flange frame's origin, expressed in F."""
        from pydrake.multibody.tree import RotationalInertia, SpatialInertia

        I = self.rotational_inertia()
        central = RotationalInertia(I[0, 0], I[1, 1], I[2, 2], I[0, 1], I[0, 2], I[1, 2])
        return SpatialInertia.MakeFromCentralInertia(float(self.mass), np.asarray(self.com, dtype=float), central)


def _fmt(a) -> str:
    return "[" + ", ".join(f"{x:.6g}" for x in a) + "]"


@functools.lru_cache(maxsize=1)
def _model_names() -> frozenset:
    """Names of every frame (and so every body) of the iiwa model: a tool or TCP may not reuse one."""
    from drake_energy_ctrl.robot.model import make_controller_plant

    plant = make_controller_plant()
    return frozenset(plant.get_frame(i).name() for i in plant.GetFrameIndices(plant.GetModelInstanceByName("iiwa")))


@dataclass(frozen=True)
class KukaLoadData:
    """The tool's load data as Sunrise Workbench asks for them (the robot's gravity model).

    ``mass`` kg; ``com_mm`` the centre of mass X, Y, Z in the flange frame, mm;
    ``abc_deg`` the orientation A, B, C (rotations about z, y', x'', deg) of the
    principal axes of inertia in the flange frame; ``principal_moments`` Jx, Jy,
    Jz about them, kg m^2.
    """

    mass: float
    com_mm: tuple[float, float, float]
    abc_deg: tuple[float, float, float]
    principal_moments: tuple[float, float, float]


def kuka_load_data(tool: ToolConfig) -> KukaLoadData:
    """The load data of a validated ``tool`` in KUKA's terms: ``I = R diag(J) R^T``, ``R = Rz(A) Ry(B) Rx(C)``.

    Of the principal axes (a permutation and signs of the eigenvectors) the one
    closest to the flange's own axes is taken, so a tool whose inertia is
    diagonal in F has A = B = C = 0 and Jx, Jy, Jz = Ixx, Iyy, Izz.
    """
    from pydrake.math import RollPitchYaw, RotationMatrix

    moments, axes = np.linalg.eigh(tool.rotational_inertia())
    order = max(itertools.permutations(range(3)), key=lambda p: sum(abs(axes[i, p[i]]) for i in range(3)))
    moments, axes = moments[list(order)], axes[:, list(order)]
    axes = axes * np.where(np.diag(axes) < 0, -1.0, 1.0)  # each principal axis on the side of its flange axis
    if np.linalg.det(axes) < 0:
        k = int(np.argmin(np.abs(np.diag(axes))))
        axes[:, k] = -axes[:, k]
    rpy = RollPitchYaw(RotationMatrix(axes)).vector()  # R = Rz(yaw) Ry(pitch) Rx(roll): A = yaw, B = pitch, C = roll
    return KukaLoadData(
        mass=float(tool.mass),
        com_mm=tuple(float(1e3 * c) for c in tool.com),
        abc_deg=tuple(float(math.degrees(a)) + 0.0 for a in (rpy[2], rpy[1], rpy[0])),
        principal_moments=tuple(float(j) for j in moments),
    )


def _resolve_annotations(*classes: type) -> None:
    """pydrake's YAML reader reads ``dataclasses.fields(cls)[i].type`` as written: resolve the strings."""
    for cls in classes:
        hints = typing.get_type_hints(cls)
        for f in dataclasses.fields(cls):
            f.type = hints[f.name]


_resolve_annotations(*TOOL_SHAPES, TcpConfig, ToolConfig)

__all__ = [
    "Box",
    "Capsule",
    "Cylinder",
    "KukaLoadData",
    "MAX_TOOL_MASS",
    "MAX_TOOL_REACH",
    "Sphere",
    "TOOL_SHAPES",
    "TcpConfig",
    "ToolConfig",
    "ToolShape",
    "kuka_load_data",
    "shape_pose",
]
