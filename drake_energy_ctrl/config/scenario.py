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
"""

import typing
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from pydrake.common.yaml import yaml_load

from drake_energy_ctrl.config.loading import load_typed, set_path, _problem
from drake_energy_ctrl.config.model_checks import check_with_model
from drake_energy_ctrl.config.people import Hand, Push
from drake_energy_ctrl.config.robot import Robot, Sim
from drake_energy_ctrl.config.tool import ToolConfig
from drake_energy_ctrl.constraints.shapes import SHAPES, WallShape
from drake_energy_ctrl.config.claims import SPEC_OF_KIND, ClaimSpec, validate_claim_specs
from drake_energy_ctrl.config.figures import FIGURES
from drake_energy_ctrl.robot.model import LINK_NAMES
from drake_energy_ctrl.control.terms.damping_injector import DAMPING_INJECTIONS
from drake_energy_ctrl.common.validation import (
    ConfigError,
    check_choice,
    check_finite,
    check_positive,
    check_positive_definite,
    check_stiffness,
    within,
)


class ScenarioError(ConfigError):
    """A scenario file is wrong; the message names the file, the field and the value."""


def _eye(n: int, k: float) -> list[list[float]]:
    return (k * np.eye(n)).tolist()


CONTROLLER_MODES = ("automatic", "manual_guidance")

#: Largest gains a scenario may set (the largest eigenvalue): beyond them a 1 ms
#: loop on the iiwa's inertia is no longer a spring but a chatter between the
#: effort limits.  KUKA's own Cartesian impedance stops at 5000 N/m and
#: 300 N m/rad; these bounds leave room above Table I (2000, 100, B = 5) for
#: experiments in simulation.
MAX_GAINS = {"Kt": 2e4, "Kr": 1e3, "Kc": 1e3, "B": 500.0}
#: Largest energy budget, J (ISO/TS 15066 body regions allow 0.52-2.5 J).
MAX_E_MAX = 20.0
#: Longest run, s (a scenario file describes an experiment, not a service).
MAX_DURATION = 3600.0


def _check_at_most(name: str, K, bound: float, unit: str) -> None:
    K = np.asarray(K, dtype=float)
    scale = max(1.0, float(np.max(np.abs(K))))  # eigenvalues of K / scale: no overflow for huge entries
    largest = scale * float(np.max(np.abs(np.linalg.eigvalsh(0.5 * (K / scale + K.T / scale)))))
    if largest > bound:
        raise ConfigError(f"{name}: its largest eigenvalue {largest:.6g} {unit} exceeds {bound:g} {unit}")


@dataclass
class ControllerConfig:
    """Gains of the energy-aware impedance controller (Table I defaults)."""

    # Frame E the spring pulls (the paper's H_7): iiwa_link_7 or a frame on it.
    end_effector_frame: str = "iiwa_link_7"
    # Translational stiffness Kt (3x3, symmetric PSD), N/m.
    Kt: list[list[float]] = field(default_factory=lambda: _eye(3, 2000.0))
    # Rotational stiffness Kr (3x3, symmetric PSD), N m/rad.
    Kr: list[list[float]] = field(default_factory=lambda: _eye(3, 100.0))
    # Coupling stiffness Kc (3x3, symmetric).
    Kc: list[list[float]] = field(default_factory=lambda: _eye(3, 0.0))
    # Energy the controller may store, J (ISO/TS 15066 range 0.52-2.5 J).
    E_max: float = 2.0
    # Power threshold of the damping injection, W.
    P_max: float = 0.5
    # Initial damping B (7x7, symmetric positive definite), N m s/rad.
    B: list[list[float]] = field(default_factory=lambda: _eye(7, 5.0))
    # Damping injection (eqs. 13-15): "bounded", beta capped at 0.5 / (h lambda_max(M(q)^-1 B)) with h
    # the controller period, so the sampled damper never alternates (the shipped controller), or
    # "printed", eq. 15 as the paper prints it (the paper's reproductions): terms/damping_injector.py.
    damping_injection: str = "bounded"
    # "automatic": the spring pulls towards the trajectory; "manual_guidance":
    # the spring is off (the desired pose follows the robot), walls, joint
    # limits, damping and compensation stay active.
    mode: str = "automatic"

    def validate(self) -> None:
        """Raise ``ConfigError`` naming the field (the frame is checked on the model)."""
        check_choice("mode", self.mode, CONTROLLER_MODES)
        check_choice("damping_injection", self.damping_injection, DAMPING_INJECTIONS)
        Kt = check_stiffness("Kt", self.Kt)
        Kr = check_stiffness("Kr", self.Kr)
        Kc = check_stiffness("Kc", self.Kc, psd=False)
        check_positive("E_max", self.E_max)
        if self.E_max > MAX_E_MAX:
            raise ConfigError(f"E_max: must be at most {MAX_E_MAX:g} J, got {self.E_max!r}")
        check_positive("P_max", self.P_max)
        B = check_positive_definite("B", self.B, size=7)
        for name, K, unit in (("Kt", Kt, "N/m"), ("Kr", Kr, "N m/rad"), ("Kc", Kc, "N m/rad"), ("B", B, "N m s/rad")):
            _check_at_most(name, K, MAX_GAINS[name], unit)
        # The spatial spring is the 6x6 stiffness [[Kt, Kc], [Kc, Kr]] (eqs. 4-9): each block can be
        # fine while the whole is indefinite, and then U < 0 and the spring pushes away from the target.
        K6 = np.block([[Kt, Kc], [Kc.T, Kr]])
        lowest = float(np.min(np.linalg.eigvalsh(K6)))
        if lowest < -1e-9 * float(np.max(np.abs(K6))):
            raise ConfigError(
                f"Kc: the spatial stiffness [[Kt, Kc], [Kc, Kr]] must be positive semi-definite "
                f"(smallest eigenvalue {lowest:.6g}); lower Kc or raise Kt, Kr"
            )


#: What a wall acts on: ``body``, each link's collision geometry as capsules (``body_geometry.py``), or
#: ``origins``, the link-frame origins (the paper's exact behaviour).  Extra points count in both.
CONTACT_MODES = ("body", "origins")


@dataclass
class WallFieldConfig:
    """Defaults shared by all walls (eqs. 16-22 of the paper)."""

    # Wall spring L = stiffness * I3, N/m.
    stiffness: float = 10.0
    # Activation distance x, m: the field acts for d <= x.
    activation_distance: float = 0.05
    # Exponent gamma of the potential scale sigma (eq. 19).
    gamma: float = 2.0
    # Below d_min (m), and behind the wall, the force is held at its value at d_min.
    d_min: float = 0.001
    # Zone damping c_wall, N s/m (0 = off, the paper's controller).
    zone_damping: float = 0.0
    # Speed-aware brake (terms/wall_fields.py): the share of the force the drives can push a point with
    # along a wall's normal that it may use to stop a point approaching too fast for the field, in (0, 1);
    # 0 = off (the paper's field).
    braking: float = 0.5
    # Extra constrained points per link, in the link frame, m (the link
    # origin is always constrained), e.g. {iiwa_link_4: [[0, 0.1, 0]]}.
    extra_points: dict[str, list[list[float]]] = field(default_factory=dict)
    # What the walls act on: body (each link's collision geometry, as capsules: the
    # signed distance between the link's body and the wall) or origins (the link-frame
    # origins, the paper).  Extra points are constrained in both modes.
    contact: str = "body"

    def validate(self) -> None:
        """Raise ``ConfigError`` naming the field (the links are checked on the model)."""
        check_choice("contact", self.contact, CONTACT_MODES)
        check_positive("stiffness", self.stiffness, strict=False)
        check_positive("activation_distance", self.activation_distance)
        check_positive("gamma", self.gamma)
        check_positive("d_min", self.d_min)
        if self.d_min >= self.activation_distance:
            raise ConfigError(f"d_min: must be below activation_distance {self.activation_distance}, got {self.d_min}")
        check_positive("zone_damping", self.zone_damping, strict=False)
        check_positive("braking", self.braking, strict=False)
        if self.braking >= 1.0:
            raise ConfigError(f"braking: a share of the drives' force below 1, got {self.braking!r}")
        for link, points in self.extra_points.items():
            for k, p in enumerate(points):
                check_finite(f"extra_points.{link}[{k}]", p, shape=(3,))


@dataclass
class WallConfig:
    """A Cartesian virtual wall: its name, its shape, the links it acts on."""

    # Name used in logs and plots (e.g. C1).
    name: str = ""
    # The wall's geometry, one of constraints.shapes.SHAPES:
    # !Rectangle {corners, allowed_point} (the default) or !Plane {point, normal}.
    shape: WallShape = field(default_factory=SHAPES[0])
    # Links the wall acts on (default: all seven).
    links: list[str] = field(default_factory=lambda: list(LINK_NAMES))
    # Per-wall overrides of wall_field.stiffness / activation_distance.
    stiffness: typing.Optional[float] = None
    activation_distance: typing.Optional[float] = None
    # Per-wall override of wall_field.contact (body or origins).
    contact: typing.Optional[str] = None

    def contact_mode(self, defaults: WallFieldConfig) -> str:
        """``body`` or ``origins``: this wall's ``contact``, else the scenario's ``wall_field.contact``."""
        return self.contact if self.contact is not None else defaults.contact

    def validate(self, defaults: WallFieldConfig) -> None:
        """Raise ``ConfigError`` naming the field; ``defaults`` is the scenario's ``wall_field``."""
        if self.contact is not None:
            check_choice("contact", self.contact, CONTACT_MODES)
        if not self.name.strip():
            raise ConfigError("name: must not be empty")
        if not self.links:
            raise ConfigError("links: must list at least one link")
        if self.stiffness is not None:
            check_positive("stiffness", self.stiffness, strict=False)
        if self.activation_distance is not None:
            check_positive("activation_distance", self.activation_distance)
            if defaults.d_min >= self.activation_distance:
                raise ConfigError(f"activation_distance: must exceed wall_field.d_min {defaults.d_min}")
        with within("shape"):
            self.shape.validate(self.name)
            check = getattr(self.shape, "validate_activation", None)  # a shape whose geometry must fit the field
            if check is not None:
                check(
                    self.activation_distance if self.activation_distance is not None else defaults.activation_distance
                )


@dataclass
class JointLimitConfig:
    """Joint-limit avoidance (eqs. 23-24 of the paper)."""

    # Switch the joint-limit field on or off.
    enabled: bool = True
    # Controller limits = model limits less this margin, rad (unless lower/upper given).
    margin: float = 0.05
    # Explicit controller limits, rad (7 values each).
    lower: typing.Optional[list[float]] = None
    upper: typing.Optional[list[float]] = None
    # Activation distances from the lower and upper limit, rad.
    activation_lower: float = 0.2
    activation_upper: float = 0.2
    # Gain Omega, N m rad^2.
    omega: float = 0.025
    # Below this distance (rad), and beyond the limit, the torque is held.
    dq_min: float = 0.001
    # Zone damping c_joint, N m s/rad (0 = off).
    zone_damping: float = 0.0
    # Speed-aware brake (terms/joint_limit_field.py): the share of each joint's effort limit it may use to
    # stop a joint that approaches a limit too fast for the field, in (0, 1); 0 = off (the paper's field).
    braking: float = 0.5

    def validate(self) -> None:
        """Raise ``ConfigError`` naming the field (the model's range is checked on the model)."""
        check_positive("braking", self.braking, strict=False)
        if self.braking >= 1.0:
            raise ConfigError(f"braking: a share of the effort limits below 1, got {self.braking!r}")
        check_positive("margin", self.margin, strict=False)
        for key in ("lower", "upper"):
            value = getattr(self, key)
            if value is not None:
                check_finite(key, value, shape=(7,))
        check_positive("activation_lower", self.activation_lower)
        check_positive("activation_upper", self.activation_upper)
        check_positive("omega", self.omega, strict=False)
        check_positive("dq_min", self.dq_min)
        if self.dq_min >= min(self.activation_lower, self.activation_upper):
            raise ConfigError(f"dq_min: must be below the activation distances, got {self.dq_min}")
        check_positive("zone_damping", self.zone_damping, strict=False)

    def bounds(self, model_lower: np.ndarray, model_upper: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The controller limits, rad: ``lower``/``upper``, else the model's less ``margin``."""
        lower = np.asarray(self.lower, dtype=float) if self.lower is not None else model_lower + self.margin
        upper = np.asarray(self.upper, dtype=float) if self.upper is not None else model_upper - self.margin
        return lower, upper


@dataclass
class WaypointConfig:
    """A desired end-effector pose at a time."""

    # Time, s.
    time: float = 0.0
    # Position of E in W, m.
    position: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])
    # Orientation of E in W as roll-pitch-yaw, rad; default: the start orientation.
    rpy: typing.Optional[list[float]] = None


@dataclass
class TrajectoryConfig:
    """The desired pose X_WD(t); no waypoints: hold the start pose."""

    waypoints: list[WaypointConfig] = field(default_factory=list)

    def validate(self) -> None:
        """Raise ``ConfigError`` naming ``waypoints[i].field``."""
        last = -np.inf
        for i, wp in enumerate(self.waypoints):
            where = f"waypoints[{i}]"
            t = float(check_finite(f"{where}.time", wp.time, shape=()))
            if t < 0:
                raise ConfigError(f"{where}.time: must be >= 0, got {t}")
            if t <= last:
                raise ConfigError(f"{where}.time: waypoint times must increase, got {t} after {last}")
            last = t
            check_finite(f"{where}.position", wp.position, shape=(3,))
            if wp.rpy is not None:
                check_finite(f"{where}.rpy", wp.rpy, shape=(3,))


@dataclass
class EnergyConfig:
    """Which energy the energy scaler bounds by E_max (terms/energy_scaler.py)."""

    # false: E_total = T + lambda U, the paper's eq. 10; true: E_fields = T + lambda U + V_walls + V_jla,
    # the spring making room for what the wall and joint-limit fields store (they cannot be scaled).
    count_fields: bool = False

    def validate(self) -> None:
        """Raise ``ConfigError`` naming the field."""
        if not isinstance(self.count_fields, bool):
            raise ConfigError(f"count_fields: must be true or false, got {self.count_fields!r}")


@dataclass
class LoggingConfig:
    """What the Drake loggers record."""

    # Logging period, s (0: every control step).
    period: float = 0.0

    def validate(self) -> None:
        """Raise ``ConfigError`` naming the field."""
        check_positive("period", self.period, strict=False)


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


#: Most values a scenario file may expand to through YAML aliases (``*name``): a scenario has a few thousand.
MAX_YAML_VALUES = 100_000


def _refuse_alias_bombs(text: str) -> None:
    """Refuse a recursive alias, and aliases that expand past ``MAX_YAML_VALUES`` values (a "billion laughs").

    The node graph is composed without expanding the aliases (an alias is the
    same node again), so this takes time linear in the text, not in what the
    aliases would expand to.
    """
    if "*" not in text:
        return  # no alias: nothing to expand
    import yaml  # PyYAML, which pydrake's YAML tools are built on

    try:
        root = yaml.compose(text, Loader=yaml.SafeLoader)
    except yaml.YAMLError:
        return  # not YAML: yaml_load says so with its own message
    sizes, open_nodes = {}, set()

    def size(node) -> int:
        key = id(node)
        if key in sizes:
            return sizes[key]
        if key in open_nodes:
            mark = node.start_mark
            raise ConfigError(
                f"a YAML alias refers to the value that contains it (line {mark.line + 1}): "
                "a recursive alias has no end"
            )
        open_nodes.add(key)
        if isinstance(node, yaml.MappingNode):
            n = 1 + sum(size(k) + size(v) for k, v in node.value)
        elif isinstance(node, yaml.SequenceNode):
            n = 1 + sum(size(v) for v in node.value)
        else:
            n = 1
        open_nodes.discard(key)
        if n > MAX_YAML_VALUES:
            raise ConfigError(
                f"YAML aliases expand to more than {MAX_YAML_VALUES} values; a scenario has a few "
                "thousand: write the values out, or alias less"
            )
        sizes[key] = n
        return n

    if root is not None:
        import sys

        limit = sys.getrecursionlimit()
        try:
            sys.setrecursionlimit(max(limit, 10_000))
            size(root)
        except RecursionError:
            raise ConfigError("the YAML nests deeper than a scenario can") from None
        finally:
            sys.setrecursionlimit(limit)


def _refuse_duplicate_keys(text: str) -> None:
    """A key written twice in one mapping: YAML parsers keep the last silently, so the first is lost; refuse it."""
    import yaml  # PyYAML, which pydrake's YAML tools are built on

    def walk(node, path):
        if isinstance(node, yaml.MappingNode):
            seen = {}
            for key, value in node.value:
                name = key.value if isinstance(key, yaml.ScalarNode) else str(key.value)
                here = f"{path}.{name}" if path else name
                if name in seen:
                    raise ConfigError(
                        f"{here}: written twice (lines {seen[name]} and {key.start_mark.line + 1}); keep one"
                    )
                seen[name] = key.start_mark.line + 1
                walk(value, here)
        elif isinstance(node, yaml.SequenceNode):
            for i, item in enumerate(node.value):
                walk(item, f"{path}[{i}]")

    try:
        root = yaml.compose(text, Loader=yaml.SafeLoader)
    except yaml.YAMLError:
        return  # not YAML: yaml_load has already said so
    walk(root, "")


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
