"""One config dataclass per claim kind: what a scenario's ``claims:`` list holds.

Each is read by ``yaml_load_typed`` with the class name as its YAML tag::

    claims:
      - !MinWallDistance {}
      - !EnergyBound {slack: 0.01}
      - !Reversals {walls: [C1, C2], max_per_approach: 2}

(No ``from __future__ import annotations`` here: ``yaml_load_typed`` reads the
field types as objects.)  A field left out (None) takes the default of the claim's function
(``metrics.walls``, ``metrics.robot``), whose docstring says what it means;
``name`` overrides the claim's name.  ``function`` is that function, and
``SPEC_OF_KIND`` maps the snake-case kind (``min_wall_distance``) to its class,
for callers that build specifications as mappings.
"""

import dataclasses
import typing
from dataclasses import dataclass
from typing import Callable, Optional

from drake_energy_ctrl.metrics.body import min_body_distance
from drake_energy_ctrl.metrics.robot import energy_bound, freely_movable, joint_limits, simultaneous_activity
from drake_energy_ctrl.metrics.walls import (
    min_wall_distance,
    return_to_desired,
    reversals,
    sigma_rises,
    tracking_offset,
)


@dataclass
class MinWallDistance:
    """No constrained point crosses a wall (``min_wall_distance``)."""

    links: Optional[list[str]] = None
    walls: Optional[list[str]] = None
    name: Optional[str] = None
    function = staticmethod(min_wall_distance)


@dataclass
class MinBodyDistance:
    """No link's collision geometry crosses a wall it is subject to (``min_body_distance``)."""

    links: Optional[list[str]] = None
    walls: Optional[list[str]] = None
    name: Optional[str] = None
    function = staticmethod(min_body_distance)


@dataclass
class EnergyBound:
    """E_total stays below E_max, with a relative slack (``energy_bound``)."""

    slack: Optional[float] = None
    name: Optional[str] = None
    function = staticmethod(energy_bound)


@dataclass
class Reversals:
    """No oscillation inside the activation zones of walls or joint limits (``reversals``)."""

    links: Optional[list[str]] = None
    walls: Optional[list[str]] = None
    joints: Optional[list[int]] = None
    h: Optional[float] = None
    max_per_approach: Optional[int] = None
    still_window: Optional[float] = None
    use_desired_mask: Optional[bool] = None
    require_approach: Optional[bool] = None
    name: Optional[str] = None
    function = staticmethod(reversals)


@dataclass
class ReturnToDesired:
    """After the walls (or a release) the end effector returns to the trajectory (``return_to_desired``)."""

    tol: Optional[float] = None
    bound: Optional[float] = None
    release_time: Optional[float] = None
    walls: Optional[list[str]] = None
    min_hold: Optional[float] = None
    name: Optional[str] = None
    function = staticmethod(return_to_desired)


@dataclass
class TrackingOffset:
    """Behind a wall the end effector tracks the trajectory with an offset (``tracking_offset``)."""

    walls: Optional[list[str]] = None
    max_tangential: Optional[float] = None
    name: Optional[str] = None
    function = staticmethod(tracking_offset)


@dataclass
class SigmaRises:
    """Sigma rises as soon as a link enters an activation zone (``sigma_rises``)."""

    links: Optional[list[str]] = None
    walls: Optional[list[str]] = None
    rel_tol: Optional[float] = None
    require_entry: Optional[bool] = None
    name: Optional[str] = None
    function = staticmethod(sigma_rises)


@dataclass
class JointLimits:
    """No joint passes its controller limit or touches its hard stop (``joint_limits``)."""

    joints: Optional[list[int]] = None
    touch_tol: Optional[float] = None
    name: Optional[str] = None
    function = staticmethod(joint_limits)


@dataclass
class SimultaneousActivity:
    """Several constraints act together for long enough (``simultaneous_activity``)."""

    links: Optional[list[str]] = None
    walls: Optional[list[str]] = None
    joints: Optional[list[int]] = None
    min_duration: Optional[float] = None
    name: Optional[str] = None
    function = staticmethod(simultaneous_activity)


@dataclass
class FreelyMovable:
    """Under manual guidance a hand moves the robot with little force where no constraint acts (``freely_movable``)."""

    hands: Optional[list[str]] = None
    max_force: Optional[float] = None
    settle: Optional[float] = None
    min_duration: Optional[float] = None
    spring_tol: Optional[float] = None
    name: Optional[str] = None
    function = staticmethod(freely_movable)


#: Every claim kind, in the order of the README.
CLAIM_SPECS = (
    MinWallDistance,
    MinBodyDistance,
    EnergyBound,
    Reversals,
    ReturnToDesired,
    TrackingOffset,
    SigmaRises,
    JointLimits,
    SimultaneousActivity,
    FreelyMovable,
)

#: The type of one entry of a scenario's ``claims:`` list, chosen by its YAML tag.
ClaimSpec = typing.Union[CLAIM_SPECS]

#: Snake-case kind (the claim function's name) -> its class.
SPEC_OF_KIND: dict[str, type] = {cls.function.__name__: cls for cls in CLAIM_SPECS}


def spec_arguments(spec) -> dict:
    """The keyword arguments of a spec for its function: the fields that are set."""
    return {f.name: getattr(spec, f.name) for f in dataclasses.fields(spec) if getattr(spec, f.name) is not None}


def claim_function(spec) -> Callable:
    """The function measuring a spec's claim."""
    return type(spec).function
