"""The sections of a scenario file: the controller's gains, the walls, the joint limits, the trajectory.

Each dataclass is one section of a ``Scenario`` (``config/scenario.py``) as a
scenario file writes it, every field with its unit and its default (Table I of
the paper for the gains); its ``validate()`` raises ``ConfigError`` naming the
field.  What needs the robot model (links, frames, the model's joint range) is
checked by ``config/model_checks.py``.

- ``ControllerConfig``: the gains of eq. (2), the spatial spring of eqs. (4)-(9), the
  energy budget E_max and the damping injection (eqs. 13-15);
- ``WallFieldConfig``, ``WallConfig``: the wall fields of eqs. (16)-(22) and each wall's
  shape and links;
- ``JointLimitConfig``: joint-limit avoidance, eqs. (23)-(24);
- ``TrajectoryConfig``, ``WaypointConfig``: the desired pose X_WD(t);
- ``EnergyConfig``: which energy the energy scaler bounds (eq. 10, or with the fields');
- ``LoggingConfig``: what the loggers record.
"""

import typing
from dataclasses import dataclass, field

import numpy as np

from drake_energy_ctrl.constraints.shapes import SHAPES, WallShape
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
