"""The claim kinds a scenario's ``claims:`` list holds: one dataclass per kind, with its parameter checks.

Each is read by ``yaml_load_typed`` with the class name as its YAML tag::

    claims:
      - !MinWallDistance {}
      - !EnergyBound {slack: 0.01}
      - !Reversals {walls: [C1, C2], max_per_approach: 2}

(No ``from __future__ import annotations`` here: ``yaml_load_typed`` reads the
field types as objects.)  A field left out (None) takes the default of the claim's
function in ``drake_energy_ctrl.analysis.metrics`` (the class's ``kind`` is that
function's name), whose docstring says what it means; ``name`` overrides the
claim's name.  This registry lives below the scenario loader so that a scenario
is checked without the analysis layer: ``check()`` raises ``ValueError`` for a
parameter out of range, and the claim functions call the same checks.
"""

import dataclasses
import typing
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any, Optional

#: Joints are numbered from 1, as in the paper.
FIRST_JOINT = 1


def joint_indices(joints: Optional[Sequence[int]]) -> list[int]:
    """0-based indices from joint numbers 1-7 (ValueError: a specification error)."""
    if joints is None:
        return list(range(7))
    out = []
    for j in joints:
        if isinstance(j, bool) or int(j) != j or not FIRST_JOINT <= int(j) <= 7:
            raise ValueError(f"joints are numbered 1 to 7 as in the paper, got {j!r}")
        out.append(int(j) - FIRST_JOINT)
    if not out:
        raise ValueError("the list of joints is empty; give joint numbers 1 to 7 or leave it out")
    return out


def _either_joints_or_walls(spec, what: str = "") -> None:
    if spec.joints is not None and (spec.links is not None or spec.walls is not None):
        raise ValueError(f"give either joints or links/walls{what}, not both")
    if spec.joints is not None:
        joint_indices(spec.joints)


def _value(x, default):
    return default if x is None else x


@dataclass
class MinWallDistance:
    """No constrained point crosses a wall (``min_wall_distance``)."""

    links: Optional[list[str]] = None
    walls: Optional[list[str]] = None
    name: Optional[str] = None
    kind = "min_wall_distance"

    def check(self) -> None:
        """Nothing to check beyond the field types."""


@dataclass
class MinBodyDistance:
    """No link's collision geometry crosses a wall it is subject to (``min_body_distance``)."""

    links: Optional[list[str]] = None
    walls: Optional[list[str]] = None
    name: Optional[str] = None
    kind = "min_body_distance"

    def check(self) -> None:
        """Nothing to check beyond the field types."""


@dataclass
class EnergyBound:
    """E_total stays below E_max, with a relative slack (``energy_bound``)."""

    slack: Optional[float] = None
    name: Optional[str] = None
    kind = "energy_bound"

    def check(self) -> None:
        slack = _value(self.slack, 0.01)
        if not 0 <= slack < 1:
            raise ValueError(f"slack is a fraction of E_max in [0, 1), got {slack}")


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
    kind = "reversals"

    def check(self) -> None:
        if self.joints is not None and (self.links is not None or self.walls is not None):
            raise ValueError("give either joints or links/walls for a reversal count, not both")
        if self.h is not None and not float(self.h) > 0:
            raise ValueError(f"the hysteresis h must be positive, got {float(self.h)}")
        still_window = _value(self.still_window, 0.5)
        if not still_window >= 0:
            raise ValueError(f"still_window is a duration in s and must be >= 0, got {still_window}")
        n = _value(self.max_per_approach, 2)
        if int(n) != n or n < 0:
            raise ValueError(f"max_per_approach must be a non-negative integer, got {n}")
        if self.joints is not None:
            joint_indices(self.joints)

    def default_name(self) -> str:
        return f"reversals_{'joints' if self.joints is not None else 'walls'}"


@dataclass
class ReturnToDesired:
    """After the walls (or a release) the end effector returns to the trajectory (``return_to_desired``)."""

    tol: Optional[float] = None
    bound: Optional[float] = None
    release_time: Optional[float] = None
    walls: Optional[list[str]] = None
    min_hold: Optional[float] = None
    name: Optional[str] = None
    kind = "return_to_desired"

    def check(self) -> None:
        tol, bound, min_hold = _value(self.tol, 0.005), _value(self.bound, 5.0), _value(self.min_hold, 0.5)
        if not tol > 0 or not bound > 0 or not min_hold >= 0:
            raise ValueError(f"tol and bound must be positive and min_hold >= 0, got {tol}, {bound}, {min_hold}")

    def default_name(self) -> str:
        return "return_time"


@dataclass
class TrackingOffset:
    """Behind a wall the end effector tracks the trajectory with an offset (``tracking_offset``)."""

    walls: Optional[list[str]] = None
    max_tangential: Optional[float] = None
    name: Optional[str] = None
    kind = "tracking_offset"

    def check(self) -> None:
        if self.max_tangential is not None and not self.max_tangential > 0:
            raise ValueError(f"max_tangential must be positive (m) or left out, got {self.max_tangential}")


@dataclass
class SigmaRises:
    """Sigma rises as soon as a link enters an activation zone (``sigma_rises``)."""

    links: Optional[list[str]] = None
    walls: Optional[list[str]] = None
    rel_tol: Optional[float] = None
    require_entry: Optional[bool] = None
    name: Optional[str] = None
    kind = "sigma_rises"

    def check(self) -> None:
        """Nothing to check beyond the field types."""


@dataclass
class JointLimits:
    """No joint passes its controller limit or touches its hard stop (``joint_limits``)."""

    joints: Optional[list[int]] = None
    touch_tol: Optional[float] = None
    name: Optional[str] = None
    kind = "joint_limits"

    def check(self) -> None:
        joint_indices(self.joints)
        touch_tol = _value(self.touch_tol, 1e-3)
        if not touch_tol >= 0:
            raise ValueError(f"touch_tol must be non-negative, got {touch_tol}")


@dataclass
class SimultaneousActivity:
    """Several constraints act together for long enough (``simultaneous_activity``)."""

    links: Optional[list[str]] = None
    walls: Optional[list[str]] = None
    joints: Optional[list[int]] = None
    min_duration: Optional[float] = None
    name: Optional[str] = None
    kind = "simultaneous_activity"

    def check(self) -> None:
        min_duration = _value(self.min_duration, 4.0)
        if not min_duration >= 0:
            raise ValueError(f"min_duration must be non-negative, got {min_duration}")
        _either_joints_or_walls(self)

    def default_name(self) -> str:
        return f"simultaneous_{'joints' if self.joints is not None else 'walls'}"


@dataclass
class FreelyMovable:
    """Under manual guidance a hand moves the robot with little force where no constraint acts (``freely_movable``)."""

    hands: Optional[list[str]] = None
    max_force: Optional[float] = None
    settle: Optional[float] = None
    min_duration: Optional[float] = None
    spring_tol: Optional[float] = None
    name: Optional[str] = None
    kind = "freely_movable"

    def check(self) -> None:
        max_force, settle = _value(self.max_force, 20.0), _value(self.settle, 0.3)
        min_duration, spring_tol = _value(self.min_duration, 1.0), _value(self.spring_tol, 1e-6)
        if not max_force > 0 or not settle >= 0 or not min_duration >= 0 or not spring_tol >= 0:
            raise ValueError(
                f"max_force must be > 0 (N), settle, min_duration and spring_tol >= 0, got "
                f"{max_force}, {settle}, {min_duration}, {spring_tol}"
            )


#: Every claim kind, in the order of the docs.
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
SPEC_OF_KIND: dict[str, type] = {cls.kind: cls for cls in CLAIM_SPECS}


def spec_arguments(spec) -> dict:
    """The keyword arguments of a spec for its function: the fields that are set."""
    return {f.name: getattr(spec, f.name) for f in dataclasses.fields(spec) if getattr(spec, f.name) is not None}


def spec_name(spec) -> str:
    """The name a spec's claim is reported under: ``name``, or the kind's default."""
    if spec.name is not None:
        return spec.name
    default = getattr(spec, "default_name", None)
    return default() if default is not None else spec.kind


def claim_entries(spec: Iterable[Any]) -> list[tuple[str, dict]]:
    """(kind, keyword arguments) of each entry of a claim list; ValueError for a malformed entry.

    An entry is a typed spec (``!EnergyBound {slack: 0.01}``), another dataclass,
    or a mapping with a ``kind`` and the parameters, flat or under ``params``.
    """
    if isinstance(spec, (Mapping, str)):
        raise ValueError("the claim specification must be a list of entries, each with a 'kind'")
    out = []
    for n, entry in enumerate(spec):
        if isinstance(entry, CLAIM_SPECS):  # a scenario's typed entry: !EnergyBound {slack: 0.01}
            entry = {"kind": entry.kind, **spec_arguments(entry)}
        elif dataclasses.is_dataclass(entry) and not isinstance(entry, type):
            entry = dataclasses.asdict(entry)
        if not isinstance(entry, Mapping):
            raise ValueError(f"claim entry {n} must be a mapping with a 'kind', got {entry!r}")
        entry = dict(entry)
        params = entry.pop("params", None) or {}
        if not isinstance(params, Mapping):
            raise ValueError(f"claim entry {n}: 'params' must be a mapping, got {params!r}")
        kind = entry.pop("kind", None)
        if kind not in SPEC_OF_KIND:
            raise ValueError(f"claim entry {n}: unknown kind {kind!r}; known kinds are {sorted(SPEC_OF_KIND)}")
        kwargs = {**entry, **params}
        kwargs = {k: v for k, v in kwargs.items() if not (k == "name" and v is None)}
        allowed = [f.name for f in dataclasses.fields(SPEC_OF_KIND[kind])]
        unknown = sorted(set(kwargs) - set(allowed))
        if unknown:
            raise ValueError(f"claim entry {n} ({kind}): unknown parameter(s) {unknown}; allowed: {allowed}")
        out.append((kind, kwargs))
    return out


def validate_claim_specs(spec: Iterable[Any]) -> None:
    """Raise ValueError if a claim specification is malformed (before any run)."""
    specs = [SPEC_OF_KIND[kind](**kwargs) for kind, kwargs in claim_entries(spec)]
    for s in specs:
        s.check()
    names = [spec_name(s) for s in specs]
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise ValueError(f"claim names must be unique; give a 'name' to tell apart {dup}")
