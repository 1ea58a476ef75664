"""Scenario files: typed dataclasses, loading and validation.

A scenario file (YAML, see ``diagrams/``) describes one run completely: the
robot (simulated, FRI or LCM), the controller gains (Table I defaults), the
walls and the links they act on, the joint limits, the desired trajectory,
scripted pushes and simulated hands, the duration, logging and the claims to
check.  It is loaded
with ``pydrake.common.yaml.yaml_load_typed`` into ``Scenario``; every field
not given keeps its default.

Loading checks everything before anything runs: an unknown key, a value of the
wrong type or length, a non-positive E_max or activation distance, a stiffness
that is not symmetric positive semi-definite, a wall whose corners are not a
planar rectangle, an unknown link or joint name, a start pose with a
constrained point behind a wall.  Each raises ``ScenarioError`` with one line
naming the field and the value, e.g.
``scenario.yaml: walls[1].corners: ... are not a planar rectangle``.
"""


import dataclasses
import difflib
import typing
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from pydrake.common.yaml import yaml_dump, yaml_load, yaml_load_typed

from drake_energy_ctrl.fri.config import FriConfig
from drake_energy_ctrl.model import JOINT_NAMES, LINK_NAMES
from drake_energy_ctrl.stations.lcm_config import LcmConfig
from drake_energy_ctrl.validation import (
    ConfigError,
    check_finite,
    check_positive,
    check_positive_definite,
    check_stiffness,
)


class ScenarioError(ConfigError):
    """A scenario file is wrong; the message names the file, the field and the value."""


def _eye(n: int, k: float) -> list[list[float]]:
    return (k * np.eye(n)).tolist()


ROBOT_KINDS = ("sim", "fri", "lcm")
CONTROLLER_MODES = ("automatic", "manual_guidance")


@dataclass
class SimConfig:
    """The simulated robot station."""

    # Time step of the discrete MultibodyPlant, s; the controller runs once per step.
    time_step: float = 0.001
    # Simulator target real-time rate (0: as fast as possible).
    target_realtime_rate: float = 0.0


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
    # "automatic": the spring pulls towards the trajectory; "manual_guidance":
    # the spring is off (the desired pose follows the robot), walls, joint
    # limits, damping and compensation stay active.
    mode: str = "automatic"


@dataclass
class WallFieldConfig:
    """Defaults shared by all walls (eqs. 16-22, controller.md section 4)."""

    # Wall spring L = stiffness * I3, N/m.
    stiffness: float = 10.0
    # Activation distance x, m: the field acts for d <= x.
    activation_distance: float = 0.05
    # Exponent gamma of the potential scale sigma (eq. 19).
    gamma: float = 2.0
    # Below d_min (m), and behind the wall, the force is held at its value at d_min.
    d_min: float = 0.001
    # Zone damping c_wall, N s/m (controller.md 5b; 0 = off, the paper's controller).
    zone_damping: float = 0.0
    # Extra constrained points per link, in the link frame, m (the link
    # origin is always constrained), e.g. {iiwa_link_4: [[0, 0.1, 0]]}.
    extra_points: dict[str, list[list[float]]] = field(default_factory=dict)


@dataclass
class WallConfig:
    """A Cartesian virtual wall: a rectangle by four corners, or a plane."""

    # Name used in logs and plots (e.g. C1).
    name: str = ""
    # Four corners in W, m, counter-clockwise seen from the allowed side.
    corners: list[list[float]] = field(default_factory=list)
    # Instead of corners: an unbounded plane through `point` with `normal`
    # pointing into the allowed side.
    point: typing.Optional[list[float]] = None
    normal: typing.Optional[list[float]] = None
    # Optional point on the allowed side; orients the normal towards it.
    allowed_point: typing.Optional[list[float]] = None
    # Links the wall acts on (default: all seven).
    links: list[str] = field(default_factory=lambda: list(LINK_NAMES))
    # Per-wall overrides of wall_field.stiffness / activation_distance.
    stiffness: typing.Optional[float] = None
    activation_distance: typing.Optional[float] = None


@dataclass
class JointLimitConfig:
    """Joint-limit avoidance (eqs. 23-24, controller.md section 5)."""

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
    # Zone damping c_joint, N m s/rad (controller.md 5b; 0 = off).
    zone_damping: float = 0.0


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


@dataclass
class PushConfig:
    """A scripted external force: ramp up, hold, ramp down (a tool for tests).

    Cartesian: ``force`` (N, in W) at ``point`` (m, in the frame of ``link``).
    Joint: ``torque`` (N m) on ``joint``.  The profile ramps linearly from 0
    at ``start`` to full at ``start + ramp``, holds for ``hold`` and ramps back
    to 0 over ``release`` (all s).
    """

    name: str = ""
    link: str = ""
    point: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])
    force: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])
    joint: str = ""
    torque: float = 0.0
    start: float = 0.0
    ramp: float = 0.5
    hold: float = 1.0
    release: float = 0.5


@dataclass
class HandConfig:
    """A simulated person's hand (experiments.md, "People, simulated"; see ``hands.py``).

    A spring-damper between the point it holds and a target that, from the
    ``contact`` time on, moves at ``speed`` from the held point through the
    waypoints, the force capped at ``max_force``; it lets go at ``release``.
    Cartesian hand: ``link`` (and ``point``) with ``path``.  Joint hand:
    ``joint`` with ``joint_path``.
    """

    # Name used in logs and plots (e.g. hand_ee).
    name: str = ""
    # Cartesian hand: the link it holds ...
    link: str = ""
    # ... at this point, m, in the link frame (default: the link origin).
    point: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])
    # Cartesian hand: waypoints of the target in W, m (or offsets from the
    # held point at contact with `relative`); the last one is held.
    path: list[list[float]] = field(default_factory=list)
    # Joint hand: the joint it turns (in joint space) ...
    joint: str = ""
    # ... and the waypoints of its target angle, rad (or offsets with `relative`).
    joint_path: list[float] = field(default_factory=list)
    # Waypoints are offsets from the held point (angle) at contact.
    relative: bool = False
    # Speed of the target along the path: m/s (Cartesian), rad/s (joint).
    speed: float = 0.05
    # Spring between target and point: N/m (Cartesian, default 500) or
    # N m/rad (joint, default 100).
    stiffness: typing.Optional[float] = None
    # Damping on the velocity difference: N s/m (default 50) or N m s/rad (default 10).
    damping: typing.Optional[float] = None
    # Force cap: N (Cartesian, default 50) or N m (joint, default 20).
    max_force: typing.Optional[float] = None
    # Time the hand grips, s.
    contact: float = 0.0
    # Time the hand lets go, s (none: it holds to the end of the run).
    release: typing.Optional[float] = None
    # The force falls linearly to 0 over this time after `release`, s.
    release_ramp: float = 0.2


@dataclass
class LoggingConfig:
    """What the Drake loggers record."""

    # Logging period, s (0: every control step).
    period: float = 0.0


@dataclass
class Scenario:
    """Everything one run needs."""

    # Short name, used in titles and file names.
    name: str = "scenario"
    # What the scenario shows and how it is built.
    description: str = ""
    # Simulated duration, s.
    duration: float = 10.0
    # Which station drives the robot: sim | fri | lcm.
    robot: str = "sim"
    sim: SimConfig = field(default_factory=SimConfig)
    fri: FriConfig = field(default_factory=FriConfig)
    lcm: LcmConfig = field(default_factory=LcmConfig)
    # Start joint positions, rad (simulation only; a real robot starts where it is).
    q0: list[float] = field(default_factory=lambda: [0.0, 0.5, 0.0, -1.2, 0.0, 0.8, 0.0])
    controller: ControllerConfig = field(default_factory=ControllerConfig)
    walls: list[WallConfig] = field(default_factory=list)
    wall_field: WallFieldConfig = field(default_factory=WallFieldConfig)
    joint_limits: JointLimitConfig = field(default_factory=JointLimitConfig)
    trajectory: TrajectoryConfig = field(default_factory=TrajectoryConfig)
    pushes: list[PushConfig] = field(default_factory=list)
    # Simulated people's hands (simulation only), see HandConfig.
    hands: list[HandConfig] = field(default_factory=list)
    logging: LoggingConfig = field(default_factory=LoggingConfig)
    # Figures to draw (drake_energy_ctrl.plots.FIGURES): fig3, fig4, fig6, fig7, overview.
    figures: list[str] = field(default_factory=lambda: ["fig3", "fig4", "fig6", "fig7", "overview"])
    # Claims to check from the logs: entries {kind: ..., <parameters>} of
    # drake_energy_ctrl.metrics (CLAIM_KINDS); checked when the file is loaded.
    claims: list[dict[str, typing.Any]] = field(default_factory=list)


# ----------------------------------------------------------------------------
# Loading


def _check_schema(data, schema, path: str) -> None:
    """Walk raw YAML against the dataclass schema; raise naming the first bad field."""
    origin = typing.get_origin(schema)
    args = typing.get_args(schema)
    if schema is typing.Any:
        return
    if origin is typing.Union:
        if data is None and type(None) in args:
            return
        (inner,) = [a for a in args if a is not type(None)]
        return _check_schema(data, inner, path)
    if dataclasses.is_dataclass(schema):
        if not isinstance(data, dict):
            raise ScenarioError(f"{path or 'scenario'}: must be a mapping of fields, got {data!r}")
        hints = typing.get_type_hints(schema)
        for key, value in data.items():
            if key not in hints:
                near = difflib.get_close_matches(str(key), hints.keys(), n=1)
                hint = f" (did you mean {near[0]!r}?)" if near else f" (known: {', '.join(hints)})"
                raise ScenarioError(f"{path + '.' if path else ''}{key}: unknown field{hint}")
            _check_schema(value, hints[key], f"{path + '.' if path else ''}{key}")
        return
    if origin is list:
        if not isinstance(data, list):
            raise ScenarioError(f"{path}: must be a list, got {data!r}")
        for i, item in enumerate(data):
            _check_schema(item, args[0], f"{path}[{i}]")
        return
    if origin is dict:
        if not isinstance(data, dict):
            raise ScenarioError(f"{path}: must be a mapping, got {data!r}")
        for key, item in data.items():
            _check_schema(item, args[1], f"{path}.{key}")
        return
    if schema is float:
        if isinstance(data, bool) or not isinstance(data, (int, float)):
            raise ScenarioError(f"{path}: must be a number, got {data!r}")
        return
    if schema is int:
        if isinstance(data, bool) or not isinstance(data, int):
            raise ScenarioError(f"{path}: must be an integer, got {data!r}")
        return
    if schema is bool:
        if not isinstance(data, bool):
            raise ScenarioError(f"{path}: must be true or false, got {data!r}")
        return
    if schema is str:
        if not isinstance(data, str):
            raise ScenarioError(f"{path}: must be a string, got {data!r}")
        return


def load_scenario(path, *, validate: bool = True) -> Scenario:
    """Load and validate a scenario file; raise ``ScenarioError`` naming the field."""
    path = Path(path)
    if not path.is_file():
        raise ScenarioError(f"{path}: no such scenario file")
    return loads_scenario(path.read_text(), source=str(path), validate=validate)


def loads_scenario(text: str, *, source: str = "<scenario>", validate: bool = True) -> Scenario:
    """Load and validate a scenario from YAML text."""
    try:
        raw = yaml_load(data=text) if text.strip() else {}
    except Exception as e:  # the YAML parser's own messages are precise but long
        first = str(e).strip().splitlines()[0] if str(e).strip() else type(e).__name__
        raise ScenarioError(f"{source}: not valid YAML: {first}") from None
    raw = raw if raw is not None else {}
    try:
        if not isinstance(raw, dict):
            raise ScenarioError(f"must be a mapping of fields, got {raw!r}")
        claims = raw.pop("claims", None) or []
        if not isinstance(claims, list) or not all(isinstance(c, dict) for c in claims):
            raise ScenarioError(f"claims: must be a list of mappings with a 'kind', got {claims!r}")
        _check_schema(raw, Scenario, "")
        # The claims are free-form parameter maps; everything else is typed.
        try:
            scenario = yaml_load_typed(schema=Scenario, data=yaml_dump(raw)) if raw else Scenario()
        except (RuntimeError, TypeError, ValueError) as e:
            raise ScenarioError(str(e).strip().splitlines()[0]) from None
        scenario.claims = claims
        if validate:
            validate_scenario(scenario)
    except ConfigError as e:
        raise ScenarioError(f"{source}: {e}") from None
    return scenario


# ----------------------------------------------------------------------------
# Validation


def _check_link(name: str, value: str) -> None:
    if value not in LINK_NAMES:
        near = difflib.get_close_matches(value, LINK_NAMES, n=1)
        hint = f" (did you mean {near[0]!r}?)" if near else f" (links: {', '.join(LINK_NAMES)})"
        raise ConfigError(f"{name}: unknown link {value!r}{hint}")


def _check_joint(name: str, value: str) -> None:
    if value not in JOINT_NAMES:
        near = difflib.get_close_matches(value, JOINT_NAMES, n=1)
        hint = f" (did you mean {near[0]!r}?)" if near else f" (joints: {', '.join(JOINT_NAMES)})"
        raise ConfigError(f"{name}: unknown joint {value!r}{hint}")


def validate_scenario(s: Scenario) -> None:
    """Check every value of a scenario; raise ``ConfigError`` naming the field."""
    # Imported here: they need the model, and loading the schema must not.
    from drake_energy_ctrl.model import joint_limits, make_controller_plant

    if not s.name.strip():
        raise ConfigError("name: must not be empty")
    check_positive("duration", s.duration)
    if s.robot not in ROBOT_KINDS:
        raise ConfigError(f"robot: must be one of {', '.join(ROBOT_KINDS)}, got {s.robot!r}")
    check_positive("sim.time_step", s.sim.time_step)
    if s.sim.time_step > 0.01:
        raise ConfigError(f"sim.time_step: must be <= 0.01 s for a stable 1 kHz-class controller, got {s.sim.time_step!r}")
    check_positive("sim.target_realtime_rate", s.sim.target_realtime_rate, strict=False)

    c = s.controller
    if c.mode not in CONTROLLER_MODES:
        raise ConfigError(f"controller.mode: must be one of {', '.join(CONTROLLER_MODES)}, got {c.mode!r}")
    check_stiffness("controller.Kt", c.Kt)
    check_stiffness("controller.Kr", c.Kr)
    check_stiffness("controller.Kc", c.Kc, psd=False)
    check_positive("controller.E_max", c.E_max)
    check_positive("controller.P_max", c.P_max)
    check_positive_definite("controller.B", c.B, size=7)

    plant = make_controller_plant()
    if not plant.HasFrameNamed(c.end_effector_frame):
        raise ConfigError(f"controller.end_effector_frame: unknown frame {c.end_effector_frame!r}")
    limits = joint_limits(plant)
    q0 = check_finite("q0", s.q0, shape=(7,))
    for i, (lo, hi) in enumerate(zip(limits.lower, limits.upper)):
        if not lo <= q0[i] <= hi:
            raise ConfigError(f"q0[{i}]: {q0[i]!r} rad is outside the joint range [{lo}, {hi}]")

    f = s.wall_field
    check_positive("wall_field.stiffness", f.stiffness, strict=False)
    check_positive("wall_field.activation_distance", f.activation_distance)
    check_positive("wall_field.gamma", f.gamma)
    check_positive("wall_field.d_min", f.d_min)
    if f.d_min >= f.activation_distance:
        raise ConfigError(f"wall_field.d_min: must be below activation_distance {f.activation_distance}, got {f.d_min}")
    check_positive("wall_field.zone_damping", f.zone_damping, strict=False)
    for link, points in f.extra_points.items():
        _check_link(f"wall_field.extra_points.{link}", link)
        for k, p in enumerate(points):
            check_finite(f"wall_field.extra_points.{link}[{k}]", p, shape=(3,))

    names = set()
    for i, w in enumerate(s.walls):
        where = f"walls[{i}]"
        if not w.name.strip():
            raise ConfigError(f"{where}.name: must not be empty")
        if w.name in names:
            raise ConfigError(f"{where}.name: duplicate wall name {w.name!r}")
        names.add(w.name)
        if not w.links:
            raise ConfigError(f"{where}.links: must list at least one link")
        for k, link in enumerate(w.links):
            _check_link(f"{where}.links[{k}]", link)
        if w.stiffness is not None:
            check_positive(f"{where}.stiffness", w.stiffness, strict=False)
        if w.activation_distance is not None:
            check_positive(f"{where}.activation_distance", w.activation_distance)
            if f.d_min >= w.activation_distance:
                raise ConfigError(f"{where}.activation_distance: must exceed wall_field.d_min {f.d_min}")
    # Geometry checks (corners form a planar rectangle, plane normal nonzero)
    # live with the shapes; they raise naming walls[i].
    walls = wall_shapes(s)

    jl = s.joint_limits
    check_positive("joint_limits.margin", jl.margin, strict=False)
    for key in ("lower", "upper"):
        value = getattr(jl, key)
        if value is not None:
            check_finite(f"joint_limits.{key}", value, shape=(7,))
    lower = np.asarray(jl.lower) if jl.lower is not None else limits.lower + jl.margin
    upper = np.asarray(jl.upper) if jl.upper is not None else limits.upper - jl.margin
    for i in range(7):
        if not lower[i] < upper[i]:
            raise ConfigError(f"joint_limits: lower limit {lower[i]} of joint {i + 1} is not below upper {upper[i]}")
        if lower[i] < limits.lower[i] or upper[i] > limits.upper[i]:
            raise ConfigError(
                f"joint_limits: limits of joint {i + 1} [{lower[i]}, {upper[i]}] exceed the model's range "
                f"[{limits.lower[i]}, {limits.upper[i]}]"
            )
    check_positive("joint_limits.activation_lower", jl.activation_lower)
    check_positive("joint_limits.activation_upper", jl.activation_upper)
    check_positive("joint_limits.omega", jl.omega, strict=False)
    check_positive("joint_limits.dq_min", jl.dq_min)
    if jl.dq_min >= min(jl.activation_lower, jl.activation_upper):
        raise ConfigError(f"joint_limits.dq_min: must be below the activation distances, got {jl.dq_min}")
    check_positive("joint_limits.zone_damping", jl.zone_damping, strict=False)
    if s.robot == "sim" and jl.enabled:
        for i in range(7):
            if not lower[i] <= q0[i] <= upper[i]:
                raise ConfigError(f"q0[{i}]: {q0[i]!r} rad is beyond the controller limits [{lower[i]:.4f}, {upper[i]:.4f}]")

    last = -np.inf
    for i, wp in enumerate(s.trajectory.waypoints):
        where = f"trajectory.waypoints[{i}]"
        t = float(check_finite(f"{where}.time", wp.time, shape=()))
        if t < 0:
            raise ConfigError(f"{where}.time: must be >= 0, got {t}")
        if t <= last:
            raise ConfigError(f"{where}.time: waypoint times must increase, got {t} after {last}")
        last = t
        check_finite(f"{where}.position", wp.position, shape=(3,))
        if wp.rpy is not None:
            check_finite(f"{where}.rpy", wp.rpy, shape=(3,))

    for i, push in enumerate(s.pushes):
        where = f"pushes[{i}]"
        if bool(push.link) == bool(push.joint):
            raise ConfigError(f"{where}: give either link (a Cartesian push) or joint (a joint push), not both or neither")
        if push.link:
            _check_link(f"{where}.link", push.link)
            check_finite(f"{where}.point", push.point, shape=(3,))
            check_finite(f"{where}.force", push.force, shape=(3,))
        else:
            _check_joint(f"{where}.joint", push.joint)
            check_finite(f"{where}.torque", push.torque, shape=())
        check_positive(f"{where}.start", push.start, strict=False)
        for key in ("ramp", "hold", "release"):
            check_positive(f"{where}.{key}", getattr(push, key), strict=False)
    if s.pushes and s.robot != "sim":
        raise ConfigError(f"pushes: scripted pushes act on the simulated robot only (robot: sim), got robot {s.robot!r}")
    validate_hands(s)

    check_positive("logging.period", s.logging.period, strict=False)
    from drake_energy_ctrl.plots import FIGURES

    for i, name in enumerate(s.figures):
        if name not in FIGURES:
            raise ConfigError(f"figures[{i}]: unknown figure {name!r} (figures: {', '.join(FIGURES)})")

    # A start pose with a constrained point behind a wall would be pushed
    # through the robot's own links: refuse it.
    if s.robot == "sim" and walls:
        from drake_energy_ctrl.kinematics import RobotKinematics

        kin = RobotKinematics(plant, LINK_NAMES, c.end_effector_frame).compute(q0, np.zeros(7))
        for wall, links in walls:
            idx = np.array([LINK_NAMES.index(name) for name in links])
            d, _ = wall.distance_and_direction(kin.p_WL[idx])
            for name, dist in zip(links, d):
                if dist <= 0:
                    raise ConfigError(
                        f"q0: the origin of {name} starts {-dist:.3f} m behind wall {wall.name!r}; "
                        "choose a start pose on the allowed side"
                    )

    from drake_energy_ctrl.metrics import validate_claim_specs

    try:
        validate_claim_specs(s.claims)
    except ValueError as e:
        raise ConfigError(f"claims: {e}") from None


#: Upper bound on a hand's target speed: a person's hand, m/s or rad/s.
MAX_HAND_SPEED = 2.0


def validate_hands(s: Scenario) -> None:
    """Check every field of every hand; raise ``ConfigError`` naming ``hands[i].field``."""
    if s.hands and s.robot != "sim":
        raise ConfigError(f"hands: simulated hands act on the simulated robot only (robot: sim), got robot {s.robot!r}")
    names = set()
    for i, hand in enumerate(s.hands):
        where = f"hands[{i}]"
        if not hand.name.strip():
            raise ConfigError(f"{where}.name: must not be empty")
        if hand.name in names:
            raise ConfigError(f"{where}.name: duplicate hand name {hand.name!r}")
        names.add(hand.name)
        if bool(hand.link) == bool(hand.joint):
            raise ConfigError(f"{where}: give either link (a Cartesian hand) or joint (a joint hand), not both or neither")
        if hand.link:
            _check_link(f"{where}.link", hand.link)
            check_finite(f"{where}.point", hand.point, shape=(3,))
            if hand.joint_path:
                raise ConfigError(f"{where}.joint_path: a Cartesian hand (link {hand.link!r}) takes path, not joint_path")
            if not hand.path:
                raise ConfigError(f"{where}.path: must list at least one waypoint [x, y, z] (m)")
            for k, p in enumerate(hand.path):
                check_finite(f"{where}.path[{k}]", p, shape=(3,))
            unit = "m/s"
        else:
            _check_joint(f"{where}.joint", hand.joint)
            if hand.path:
                raise ConfigError(f"{where}.path: a joint hand (joint {hand.joint!r}) takes joint_path (rad), not path")
            if not hand.joint_path:
                raise ConfigError(f"{where}.joint_path: must list at least one angle (rad)")
            for k, a in enumerate(hand.joint_path):
                check_finite(f"{where}.joint_path[{k}]", a, shape=())
            unit = "rad/s"
        speed = check_positive(f"{where}.speed", hand.speed)
        if speed > MAX_HAND_SPEED:
            raise ConfigError(f"{where}.speed: a hand moves at most {MAX_HAND_SPEED:g} {unit}, got {speed!r}")
        for key in ("stiffness", "damping"):
            if getattr(hand, key) is not None:
                check_positive(f"{where}.{key}", getattr(hand, key), strict=False)
        from drake_energy_ctrl.hands import hand_parameter

        if not hand_parameter(hand, "stiffness") + hand_parameter(hand, "damping") > 0:
            raise ConfigError(f"{where}.stiffness: stiffness and damping are both 0, the hand would do nothing")
        if hand.max_force is not None:
            check_positive(f"{where}.max_force", hand.max_force)
        contact = check_positive(f"{where}.contact", hand.contact, strict=False)
        if contact >= s.duration:
            raise ConfigError(f"{where}.contact: {contact!r} s is not before the end of the run (duration {s.duration} s)")
        if hand.release is not None:
            release = float(check_finite(f"{where}.release", hand.release, shape=()))
            if not release > contact:
                raise ConfigError(f"{where}.release: must be after contact ({contact} s), got {release!r}")
        check_positive(f"{where}.release_ramp", hand.release_ramp, strict=False)


def wall_shapes(s: Scenario) -> list:
    """The scenario's walls as ``(RectangleWall or PlaneWall, link names)`` pairs.

    Raises ``ConfigError`` naming ``walls[i]`` for corners that are not a
    planar rectangle, a zero normal, or both corners and a plane given.
    """
    from drake_energy_ctrl.constraints import PlaneWall, RectangleWall

    out = []
    for i, w in enumerate(s.walls):
        where = f"walls[{i}]"
        has_plane = w.point is not None or w.normal is not None
        try:
            if w.corners and has_plane:
                raise ConfigError("give either corners or point and normal, not both")
            if w.corners:
                shape = RectangleWall.from_corners(w.corners, w.name, allowed_point=w.allowed_point)
            elif w.point is not None and w.normal is not None:
                normal = np.asarray(w.normal, dtype=float)
                if w.allowed_point is not None and np.dot(np.asarray(w.allowed_point) - np.asarray(w.point), normal) < 0:
                    normal = -normal
                shape = PlaneWall(w.point, normal, w.name)
            else:
                raise ConfigError("needs corners (4 points) or point and normal")
        except ConfigError as e:
            raise ConfigError(f"{where}: {e}") from None
        except ValueError as e:
            raise ConfigError(f"{where}.corners: {e}" if w.corners else f"{where}: {e}") from None
        out.append((shape, list(w.links)))
    return out
