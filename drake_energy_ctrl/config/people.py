"""Simulated people and scripted forces: ``hands:`` and ``pushes:`` entries.

A hand (``drake_energy_ctrl.people.hands``) or a push (``drake_energy_ctrl.people.pushes``)
acts either on a point of a link (Cartesian) or on a joint; each kind is its
own dataclass, chosen by the entry's tag::

    hands:
      - !CartesianHand {name: h, link: iiwa_link_7, path: [[0, 0.2, 0]], relative: true}
      - !JointHand {name: j, joint: iiwa_joint_4, path: [-2.3]}
    pushes:
      - !CartesianPush {name: p, link: iiwa_link_4, force: [0, 0, -20]}
      - !JointPush {name: q, joint: iiwa_joint_2, torque: 5.0}

An untagged entry is the Cartesian kind.  ``validate()`` checks the values;
that the link or joint exists is checked against the model with the rest of
the scenario (``config.model_checks``).
"""

import typing
from dataclasses import dataclass, field

import numpy as np

from drake_energy_ctrl.people.hands import JOINT_HAND_DEFAULTS, LINK_HAND_DEFAULTS
from drake_energy_ctrl.common.validation import ConfigError, check_finite, check_positive

#: Upper bound on a hand's target speed: a person's hand, m/s or rad/s.
MAX_HAND_SPEED = 2.0


#: Largest scripted push: well above what a person or a collision test applies
#: (ISO/TS 15066 quasi-static limits are 65-210 N), far below what only a typo writes.
MAX_PUSH_FORCE = 1000.0  # N
MAX_PUSH_TORQUE = 200.0  # N m, above every iiwa 7 effort limit (176 N m)


@dataclass
class CartesianHand:
    """A hand holding a point of a link; its target walks through ``path`` (m, in W)."""

    # Name used in logs and plots (e.g. hand_ee).
    name: str = ""
    # The link it holds ...
    link: str = ""
    # ... at this point, m, in the link frame (default: the link origin).
    point: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])
    # Waypoints of the target in W, m (or offsets from the held point at
    # contact with `relative`); the last one is held.
    path: list[list[float]] = field(default_factory=list)
    # Waypoints are offsets from the held point at contact.
    relative: bool = False
    # Speed of the target along the path, m/s.
    speed: float = 0.05
    # Spring between target and point, N/m.
    stiffness: float = LINK_HAND_DEFAULTS["stiffness"]
    # Damping on the velocity difference, N s/m.
    damping: float = LINK_HAND_DEFAULTS["damping"]
    # Force cap, N.
    max_force: float = LINK_HAND_DEFAULTS["max_force"]
    # Time the hand grips, s.
    contact: float = 0.0
    # Time the hand lets go, s (none: it holds to the end of the run).
    release: typing.Optional[float] = None
    # The force falls linearly to 0 over this time after `release`, s.
    release_ramp: float = 0.2

    unit: typing.ClassVar[str] = "m/s"

    def validate(self) -> None:
        """Raise ``ConfigError`` naming the field."""
        _check_name(self.name)
        check_finite("point", self.point, shape=(3,))
        if not self.path:
            raise ConfigError("path: must list at least one waypoint [x, y, z] (m)")
        for k, p in enumerate(self.path):
            check_finite(f"path[{k}]", p, shape=(3,))
        _check_hand(self)


@dataclass
class JointHand:
    """A hand turning a joint; its target angle walks through ``path`` (rad)."""

    # Name used in logs and plots (e.g. hand_joint4).
    name: str = ""
    # The joint it turns.
    joint: str = ""
    # Waypoints of the target angle, rad (or offsets from the angle at contact
    # with `relative`); the last one is held.
    path: list[float] = field(default_factory=list)
    # Waypoints are offsets from the joint angle at contact.
    relative: bool = False
    # Speed of the target along the path, rad/s.
    speed: float = 0.05
    # Spring between target and joint angle, N m/rad.
    stiffness: float = JOINT_HAND_DEFAULTS["stiffness"]
    # Damping on the rate difference, N m s/rad.
    damping: float = JOINT_HAND_DEFAULTS["damping"]
    # Torque cap, N m.
    max_force: float = JOINT_HAND_DEFAULTS["max_force"]
    # Time the hand grips, s.
    contact: float = 0.0
    # Time the hand lets go, s (none: it holds to the end of the run).
    release: typing.Optional[float] = None
    # The torque falls linearly to 0 over this time after `release`, s.
    release_ramp: float = 0.2

    unit: typing.ClassVar[str] = "rad/s"

    def validate(self) -> None:
        """Raise ``ConfigError`` naming the field."""
        _check_name(self.name)
        if not self.path:
            raise ConfigError("path: must list at least one angle (rad)")
        for k, a in enumerate(self.path):
            check_finite(f"path[{k}]", a, shape=())
        _check_hand(self)


def _check_name(name: str) -> None:
    if not name.strip():
        raise ConfigError("name: must not be empty")


def _check_hand(hand) -> None:
    """The fields both kinds of hand share."""
    speed = check_positive("speed", hand.speed)
    if speed > MAX_HAND_SPEED:
        raise ConfigError(f"speed: a hand moves at most {MAX_HAND_SPEED:g} {hand.unit}, got {speed!r}")
    stiffness = check_positive("stiffness", hand.stiffness, strict=False)
    damping = check_positive("damping", hand.damping, strict=False)
    if not stiffness + damping > 0:
        raise ConfigError("stiffness: stiffness and damping are both 0, the hand would do nothing")
    check_positive("max_force", hand.max_force)
    contact = check_positive("contact", hand.contact, strict=False)
    if hand.release is not None:
        release = float(check_finite("release", hand.release, shape=()))
        if not release > contact:
            raise ConfigError(f"release: must be after contact ({contact} s), got {release!r}")
    check_positive("release_ramp", hand.release_ramp, strict=False)


@dataclass
class CartesianPush:
    """A scripted force ``force`` (N, in W) at ``point`` (m, in the frame of ``link``).

    The profile ramps linearly from 0 at ``start`` to full at ``start + ramp``,
    holds for ``hold`` and ramps back to 0 over ``release`` (all s).
    """

    name: str = ""
    link: str = ""
    point: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])
    force: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])
    start: float = 0.0
    ramp: float = 0.5
    hold: float = 1.0
    release: float = 0.5

    def validate(self) -> None:
        """Raise ``ConfigError`` naming the field."""
        check_finite("point", self.point, shape=(3,))
        check_finite("force", self.force, shape=(3,))
        magnitude = float(np.linalg.norm(self.force))
        if magnitude > MAX_PUSH_FORCE:
            raise ConfigError(f"force: {magnitude:.6g} N is more than a scripted push may apply ({MAX_PUSH_FORCE:g} N)")
        _check_profile(self)


@dataclass
class JointPush:
    """A scripted torque ``torque`` (N m) on ``joint``, with the profile of ``CartesianPush``."""

    name: str = ""
    joint: str = ""
    torque: float = 0.0
    start: float = 0.0
    ramp: float = 0.5
    hold: float = 1.0
    release: float = 0.5

    def validate(self) -> None:
        """Raise ``ConfigError`` naming the field."""
        check_finite("torque", self.torque, shape=())
        if abs(self.torque) > MAX_PUSH_TORQUE:
            raise ConfigError(
                f"torque: {self.torque!r} N m is more than a scripted push may apply ({MAX_PUSH_TORQUE:g} N m)"
            )
        _check_profile(self)


def _check_profile(push) -> None:
    for key in ("start", "ramp", "hold", "release"):
        check_positive(key, getattr(push, key), strict=False)


#: The type of a ``hands:`` entry; untagged: a Cartesian hand.
Hand = typing.Union[CartesianHand, JointHand]
#: The type of a ``pushes:`` entry; untagged: a Cartesian push.
Push = typing.Union[CartesianPush, JointPush]

__all__ = [
    "CartesianHand",
    "CartesianPush",
    "Hand",
    "JointHand",
    "JointPush",
    "MAX_HAND_SPEED",
    "MAX_PUSH_FORCE",
    "MAX_PUSH_TORQUE",
    "Push",
]
