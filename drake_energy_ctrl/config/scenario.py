"""Scenario files: typed dataclasses, loading and validation.

A scenario file (YAML, see ``diagrams/``) describes one run completely: the
robot (``robot: !Sim {...}``, ``!Fri {...}`` or ``!Lcm {...}``), the
controller gains (Table I defaults), the walls (``shape: !Rectangle {...}`` or
``!Plane {...}``) and the links they act on, the joint limits, the desired
trajectory, scripted pushes and simulated hands, the duration, logging and the
claims to check.  It is read with ``pydrake.common.yaml.yaml_load_typed``
(``config.loading.load_typed``) into ``Scenario``; every field not given keeps
its default.

Loading checks everything before anything runs: an unknown key or tag, a
value of the wrong type or length (``load_typed``), a value out of range (each
section's ``validate()``), an unknown link, joint or frame, joint limits
beyond the model's, a start pose with a constrained point behind a wall
(``config.model_checks``), and the claims (``config.claims``).
Each raises ``ScenarioError`` with one line naming the file, the field and the
value, e.g. ``scenario.yaml: walls[1].shape.corners: wall 'C2': corners are
not a planar rectangle: ...``.

Overlays: a file that starts with ``base: other.yaml`` (a path relative to the
file) is read over that base (``config.loading.load_typed(..., defaults=)``):
it writes only what differs, e.g. ``scenario1_multi_wall_fri.yaml`` is
scenario 1 with ``robot: !Fri {...}``.  Settings (``--set PATH=VALUE`` on the
command line, ``settings=`` here) then set single fields by the same field
paths as the sweeps (``robot.port=30251``, ``walls[0].stiffness=20``); a path
that names no field is refused with one line and a "did you mean".

The module holds ``Scenario``, its loading and ``validate_scenario``; the
sections (``ControllerConfig``, ``WallConfig``, ...) are in
``config/sections.py`` and the checks on the YAML text (aliases, keys written
twice) in ``config/yaml_checks.py``; both are importable from here too.
"""

import typing
from dataclasses import dataclass, field
from pathlib import Path

from pydrake.common.yaml import yaml_load

from drake_energy_ctrl.config.loading import load_typed, set_path, _problem
from drake_energy_ctrl.config.model_checks import check_with_model
from drake_energy_ctrl.config.people import Hand, Push
from drake_energy_ctrl.config.robot import Robot, Sim
from drake_energy_ctrl.config.tool import ToolConfig
from drake_energy_ctrl.config.claims import SPEC_OF_KIND, ClaimSpec, validate_claim_specs
from drake_energy_ctrl.config.figures import FIGURES
from drake_energy_ctrl.config.sections import (
    CONTACT_MODES as CONTACT_MODES,
    CONTROLLER_MODES as CONTROLLER_MODES,
    MAX_E_MAX as MAX_E_MAX,
    MAX_GAINS as MAX_GAINS,
    ControllerConfig,
    EnergyConfig,
    JointLimitConfig,
    LoggingConfig,
    TrajectoryConfig,
    WallConfig,
    WallFieldConfig,
    WaypointConfig as WaypointConfig,
    _check_at_most as _check_at_most,
    _eye as _eye,
)
from drake_energy_ctrl.config.yaml_checks import (
    MAX_YAML_VALUES as MAX_YAML_VALUES,
    _refuse_alias_bombs,
    _refuse_duplicate_keys,
)
from drake_energy_ctrl.common.validation import (
    ConfigError,
    check_finite,
    check_positive,
    within,
)


class ScenarioError(ConfigError):
    """A scenario file is wrong; the message names the file, the field and the value."""


#: Longest run, s (a scenario file describes an experiment, not a service).
MAX_DURATION = 3600.0


@dataclass
class Scenario:
    """Everything one run needs."""

    # Short name, used in titles and file names.
    name: str = "scenario"
    # What the scenario shows and how it is built.
    description: str = ""
    # Simulated duration, s.
    duration: float = 10.0
    # The station that drives the robot, with its settings (config.robot):
    # !Sim {time_step, ...} (the default), !Fri {host, port, ...} or !Lcm {url, ...}.
    robot: Robot = field(default_factory=Sim)
    # Start joint positions, rad (simulation only; a real robot starts where it is).
    q0: list[float] = field(default_factory=lambda: [0.0, 0.5, 0.0, -1.2, 0.0, 0.8, 0.0])
    controller: ControllerConfig = field(default_factory=ControllerConfig)
    # A tool on the flange (config.tool): mass, com, inertia, collision shapes, tcp frame; none: the bare arm.
    tool: typing.Optional[ToolConfig] = None
    walls: list[WallConfig] = field(default_factory=list)
    wall_field: WallFieldConfig = field(default_factory=WallFieldConfig)
    joint_limits: JointLimitConfig = field(default_factory=JointLimitConfig)
    # What the energy bound counts: energy: {count_fields: true} adds the fields' energy to E_total.
    energy: EnergyConfig = field(default_factory=EnergyConfig)
    trajectory: TrajectoryConfig = field(default_factory=TrajectoryConfig)
    # Scripted forces (simulation only): !CartesianPush or !JointPush (config.people).
    pushes: list[Push] = field(default_factory=list)
    # Simulated people's hands (simulation only): !CartesianHand or !JointHand.
    hands: list[Hand] = field(default_factory=list)
    logging: LoggingConfig = field(default_factory=LoggingConfig)
    # Figures to draw (drake_energy_ctrl.config.figures.FIGURES): fig3, fig4, fig6, fig7, overview.
    figures: list[str] = field(default_factory=lambda: ["fig3", "fig4", "fig6", "fig7", "overview"])
    # Claims to check from the logs, one tagged entry per claim
    # (drake_energy_ctrl/config/claims.py: !MinWallDistance {}, !EnergyBound {slack: 0.01}, ...).
    claims: list[ClaimSpec] = field(default_factory=list)

    @property
    def simulated(self) -> bool:
        """The robot is the simulated station (``robot: !Sim``)."""
        return isinstance(self.robot, Sim)

    def validate(self) -> None:
        """Check every section's values; raise ``ConfigError`` naming the field.

        The checks that need the robot model and the claims are
        ``validate_scenario``'s.
        """
        if not self.name.strip():
            raise ConfigError("name: must not be empty")
        check_positive("duration", self.duration)
        if self.duration > MAX_DURATION:
            raise ConfigError(f"duration: must be at most {MAX_DURATION:g} s, got {self.duration!r}")
        for key in ("robot", "controller", "wall_field", "joint_limits", "energy", "trajectory", "logging"):
            with within(key):
                getattr(self, key).validate()
        check_finite("q0", self.q0, shape=(7,))
        if self.tool is not None:
            with within("tool"):
                self.tool.validate()
        names = set()
        for i, wall in enumerate(self.walls):
            with within(f"walls[{i}]"):
                if wall.name in names:
                    raise ConfigError(f"name: duplicate wall name {wall.name!r}")
                wall.validate(self.wall_field)
            names.add(wall.name)
        for key, what in (("pushes", "scripted pushes"), ("hands", "simulated hands")):
            if getattr(self, key) and not self.simulated:
                raise ConfigError(
                    f"{key}: {what} act on the simulated robot only (robot: !Sim), "
                    f"got robot !{type(self.robot).__name__}"
                )
        for i, push in enumerate(self.pushes):
            with within(f"pushes[{i}]"):
                push.validate()
        names = set()
        for i, hand in enumerate(self.hands):
            with within(f"hands[{i}]"):
                if hand.name in names:
                    raise ConfigError(f"name: duplicate hand name {hand.name!r}")
                hand.validate()
                if hand.contact >= self.duration:
                    raise ConfigError(
                        f"contact: {float(hand.contact)!r} s is not before the end of the run "
                        f"(duration {self.duration} s)"
                    )
            names.add(hand.name)
        for i, name in enumerate(self.figures):
            if name not in FIGURES:
                raise ConfigError(f"figures[{i}]: unknown figure {name!r} (figures: {', '.join(FIGURES)})")


# ----------------------------------------------------------------------------
# Loading

#: The key of an overlay file naming the file it overlays.
BASE_KEY = "base"
#: Deepest chain of bases (a base of a base of ...): deeper is almost surely a mistake.
MAX_BASE_DEPTH = 8


def load_scenario(path, *, validate: bool = True, settings=(), _chain: tuple = ()) -> Scenario:
    """Load and validate a scenario file (an overlay on its ``base:``), then ``settings``; ``ScenarioError`` naming the field.

    ``settings``: ``"PATH=VALUE"`` strings (``--set``), applied in order.
    """
    path = Path(path)
    if not path.is_file():
        raise ScenarioError(f"{path}: no such scenario file")
    try:
        data = path.read_bytes()
    except OSError as e:
        raise ScenarioError(f"{path}: cannot read: {e.strerror}") from None
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as e:
        raise ScenarioError(f"{path}: not UTF-8 text: byte 0x{data[e.start]:02x} at offset {e.start}") from None
    return loads_scenario(
        text,
        source=str(path),
        validate=validate,
        base_dir=path.parent,
        settings=settings,
        _chain=_chain + (path.resolve(),),
    )


def _load_base(name, source: str, base_dir, chain: tuple) -> "Scenario":
    """The scenario an overlay's ``base:`` names, unvalidated (the overlay is validated as a whole)."""
    if not isinstance(name, str) or not name.strip():
        raise ConfigError(
            f"{BASE_KEY}: must be a scenario file name, e.g. base: scenario1_multi_wall.yaml, got {name!r}"
        )
    path = Path(name)
    if not path.is_absolute():
        if base_dir is None:
            raise ConfigError(
                f"{BASE_KEY}: {name!r} is relative, and a scenario given as text has no folder to "
                "resolve it in (load it from a file, or give an absolute path)"
            )
        path = Path(base_dir) / path
    if not path.is_file():
        raise ConfigError(f"{BASE_KEY}: no scenario file {name!r} beside {source}")
    if path.resolve() in chain:
        raise ConfigError(
            f"{BASE_KEY}: {name!r} is a base of itself ({' -> '.join(p.name for p in chain)} -> {path.name})"
        )
    if len(chain) >= MAX_BASE_DEPTH:
        raise ConfigError(f"{BASE_KEY}: more than {MAX_BASE_DEPTH} bases deep at {name!r}")
    try:
        return load_scenario(path, validate=False, _chain=chain)
    except ScenarioError as e:
        raise ConfigError(f"{BASE_KEY}: {e}") from None


def apply_settings(scenario: "Scenario", settings) -> "Scenario":
    """``scenario`` with each ``"PATH=VALUE"`` setting applied (unvalidated); ``ConfigError`` naming the setting.

    A path is a field path as the sweeps use (``controller.E_max``,
    ``walls[0].stiffness``, ``robot.port``); the value is YAML
    (``0.5``, ``[0, 0, 1]``, ``!NoFriction {}``).
    """
    from pydrake.common.yaml import yaml_dump_typed

    settings = list(settings or ())
    if not settings:
        return scenario
    raw = yaml_load(data=yaml_dump_typed(scenario))
    for item in settings:
        where = f"--set {item}"
        path, sep, text = str(item).partition("=")
        path = path.strip()
        if not sep or not path:
            raise ConfigError(f"{where}: must be PATH=VALUE, e.g. --set robot.port=30251")
        try:
            value = yaml_load(data=f"value: {text}")["value"] if text.strip() else None
        except Exception as e:  # the YAML parser's own messages are long
            first = str(e).strip().splitlines()[0] if str(e).strip() else type(e).__name__
            raise ConfigError(f"{where}: the value is not YAML: {first}") from None
        try:
            set_path(raw, path, value)
        except ConfigError as e:
            raise ConfigError(f"{where}: {e}") from None
        problem = _problem(raw, Scenario, "", scalars=False)
        if problem is not None:
            raise ConfigError(f"{where}: {problem}")
    try:
        return load_typed(Scenario, raw)
    except ConfigError as e:
        raise ConfigError(f"--set: {e}") from None


def loads_scenario(
    text: str, *, source: str = "<scenario>", validate: bool = True, base_dir=None, settings=(), _chain: tuple = ()
) -> Scenario:
    """Load and validate a scenario from YAML text (an overlay on its ``base:``, resolved in ``base_dir``)."""
    try:
        _refuse_alias_bombs(text)
    except ConfigError as e:
        raise ScenarioError(f"{source}: {e}") from None
    try:
        raw = yaml_load(data=text) if text.strip() else {}
    except Exception as e:  # the YAML parser's own messages are precise but long
        first = str(e).strip().splitlines()[0] if str(e).strip() else type(e).__name__
        mark = getattr(e, "problem_mark", None)
        where = f" (line {mark.line + 1}, column {mark.column + 1})" if mark is not None else ""
        raise ScenarioError(f"{source}: not valid YAML: {first}{where}") from None
    raw = raw if raw is not None else {}
    try:
        _refuse_duplicate_keys(text)
        if not isinstance(raw, dict):
            raise ScenarioError(f"must be a mapping of fields, got {raw!r}")
        for i, entry in enumerate(raw.get("claims") or []):
            if isinstance(entry, dict) and "kind" in entry and "_tag" not in entry:
                tag = SPEC_OF_KIND.get(str(entry["kind"]))
                example = f"!{tag.__name__}" if tag else "a tag such as !EnergyBound"
                raise ScenarioError(
                    f"claims[{i}]: write the claim kind as a tag, e.g. {example} {{...}}, not kind: {entry['kind']}"
                )
        base = None
        if BASE_KEY in raw:
            if base_dir is None and source and Path(source).is_file():  # text read from a file: beside it
                base_dir = Path(source).parent
            base = _load_base(raw.pop(BASE_KEY), source, base_dir, _chain)
        scenario = load_typed(Scenario, raw, defaults=base)
    except ConfigError as e:
        raise ScenarioError(f"{source}: {e}") from None
    try:
        scenario = apply_settings(scenario, settings)
    except ConfigError as e:
        raise ScenarioError(str(e)) from None
    try:
        if validate:
            validate_scenario(scenario)
    except ConfigError as e:
        raise ScenarioError(f"{source}{' (with --set)' if settings else ''}: {e}") from None
    return scenario


# ----------------------------------------------------------------------------
# Validation


def validate_scenario(s: Scenario) -> None:
    """Check every value of a scenario; raise ``ConfigError`` naming the field.

    The sections' own ``validate()``, then the checks against the robot model
    (``config.model_checks``), then the claims.
    """
    s.validate()
    check_with_model(s)

    try:
        validate_claim_specs(s.claims)
    except ValueError as e:
        raise ConfigError(f"claims: {e}") from None
