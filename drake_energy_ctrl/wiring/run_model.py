"""The typed model of one run: what the builder, the logs, the metrics and the plots know about it.

A ``RunModel`` is built once, from a validated scenario and the robot model
(``RunModel.from_scenario``), and handed down the pipeline::

    scenario file -> Scenario -> RunModel -> diagram -> simulator -> RunLog(model) -> claims, figures

Its walls are the shape objects of ``constraints`` (they answer distance,
normal and crossing), its joint limits a ``JointLimitParameters``, its names those of the
controller's ports, so no consumer parses corners, limits or string keys again.
The scenario itself is kept as YAML text (``scenario_yaml``); a saved log stores
it, and ``logs.load_log`` re-reads the log into the same model.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field

import numpy as np

from drake_energy_ctrl.control.command_hold import controller_ticks
from drake_energy_ctrl.constraints import JointLimitParameters, WallSet
from drake_energy_ctrl.control.controller import ControllerParameters
from drake_energy_ctrl.robot.body_geometry import link_capsules
from drake_energy_ctrl.robot.model import LINK_NAMES, flange_pose_in_link7, joint_limits, make_controller_plant
from drake_energy_ctrl.config import loads_scenario, wall_shapes
from drake_energy_ctrl.control.terms.wall_fields import ConstrainedPoint, field_rows


@dataclass(frozen=True, eq=False)
class WallInfo:
    """One wall of a run: its shape (a ``constraints`` wall), field parameters and links."""

    name: str
    shape: object  # a constraints.Wall: distance_and_direction, nearest_point, normal
    links: tuple[str, ...]  # link names the wall acts on
    stiffness: float  # l, N/m
    activation_distance: float  # x, m
    contact: str = "origins"  # "body": the wall acts on the link capsules; "origins": on the link origins

    @property
    def bounded(self) -> bool:
        """Whether the wall has edges (a rectangle), as opposed to an unbounded plane."""
        return bool(np.all(np.isfinite(getattr(self.shape, "half_extents", np.inf))))


@dataclass(frozen=True)
class HandInfo:
    """A simulated person's hand: what the metrics and plots need of it."""

    name: str
    link: str | None  # Cartesian hand: the link it holds
    joint: str | None  # joint hand: the joint it turns
    contact: float  # s
    release: float | None  # s; None: never lets go
    speed: float  # m/s or rad/s
    max_force: float  # N or N m


@dataclass(frozen=True)
class ToolInfo:
    """The tool on the flange (a scenario's ``tool:``): what consumers need of it.

    ``tcp_xyz`` (m) and ``tcp_rpy`` (rad) place the TCP frame ``tcp_frame`` in
    the flange frame; ``config`` is the whole ``config.tool.ToolConfig``
    (shapes, inertia) for those that build plants with it.
    """

    name: str
    mass: float  # kg
    tcp_frame: str
    tcp_xyz: tuple[float, float, float]
    tcp_rpy: tuple[float, float, float]
    config: object = field(repr=False, compare=False, default=None)


def _tool_info(tool) -> ToolInfo | None:
    if tool is None:
        return None
    return ToolInfo(
        tool.name,
        float(tool.mass),
        tool.tcp.name,
        tuple(map(float, tool.tcp.xyz)),
        tuple(map(float, tool.tcp.rpy)),
        tool,
    )


def _readonly(a, dtype=float) -> np.ndarray:
    a = np.array(a, dtype=dtype)
    a.setflags(write=False)
    return a


@dataclass(frozen=True, eq=False)
class RunModel:
    """Everything known about a run before it starts (see the module docstring).

    ``point_names`` are the rows of the wall field (each link ``iiwa_link_k``: its
    origin, or with body contact its capsule; then extra points ``iiwa_link_k/pN``)
    in the order of the logged ``(N, P, W)`` signals; ``acts_on`` (P, W) says which
    wall acts on which row.  Joint arrays have one entry per joint (7).
    """

    name: str
    point_names: tuple[str, ...]
    walls: tuple[WallInfo, ...]
    acts_on: np.ndarray  # (P, W) bool
    joint_limits: JointLimitParameters  # the controller's limits and activation zones
    hard_lower: np.ndarray  # the model's limits, rad
    hard_upper: np.ndarray
    effort_limits: np.ndarray  # N m
    E_max: float = 2.0  # J
    P_max: float = 0.5  # W
    mode: str = "automatic"  # or "manual_guidance"
    robot: str = "sim"
    description: str = ""
    duration: float = 0.0  # s
    d_min: float = 1e-3  # m
    wall_zone_damping: float = 0.0  # N s/m
    joint_zone_damping: float = 0.0  # N m s/rad
    push_names: tuple[str, ...] = ()
    hands: tuple[HandInfo, ...] = ()
    scenario_yaml: str = ""
    tool: ToolInfo | None = None  # the tool on the flange; None: the bare arm
    controller: ControllerParameters | None = None  # what the controller diagram is built from (None: a log-only model)
    _wall_set: WallSet = field(init=False, repr=False)

    def __post_init__(self):
        acts_on = np.asarray(self.acts_on, dtype=bool).reshape(len(self.point_names), len(self.walls))
        object.__setattr__(self, "acts_on", _readonly(acts_on, bool))
        for key in ("hard_lower", "hard_upper", "effort_limits"):
            object.__setattr__(self, key, _readonly(getattr(self, key)))
        object.__setattr__(self, "_wall_set", WallSet([w.shape for w in self.walls]))

    # ------------------------------------------------------------------ names

    @property
    def wall_names(self) -> tuple[str, ...]:
        return tuple(w.name for w in self.walls)

    @property
    def hand_names(self) -> tuple[str, ...]:
        return tuple(h.name for h in self.hands)

    @property
    def wall_set(self) -> WallSet:
        """The walls' shapes stacked for vectorised distances (``constraints.WallSet``)."""
        return self._wall_set

    def wall(self, name: str) -> WallInfo:
        for w in self.walls:
            if w.name == name:
                return w
        raise KeyError(f"no wall {name!r}; the walls are {list(self.wall_names)}")

    def activation_distances(self, names=None) -> np.ndarray:
        """Activation distance x of each named wall (all walls when None), m."""
        walls = self.walls if names is None else [self.wall(n) for n in names]
        return np.array([w.activation_distance for w in walls], dtype=float)

    @property
    def manual_guidance(self) -> bool:
        return self.mode == "manual_guidance"

    # ---------------------------------------------------------- construction

    @classmethod
    def from_scenario(cls, scenario, plant=None, params=None) -> "RunModel":
        """The model of a validated scenario on the controller's plant.

        Args:
            scenario: a validated ``scenario.Scenario``.
            plant: the controller's MultibodyPlant (made from the shipped model when None).
            params: the scenario's ``ControllerParameters`` when the caller has them already.
        """
        plant = plant if plant is not None else make_controller_plant(scenario.tool)
        params = params if params is not None else controller_parameters(scenario, plant)
        model = joint_limits(plant)
        W = len(params.walls)
        stiffness = np.broadcast_to(np.asarray(params.wall_stiffness, dtype=float), (W,))
        activation = np.broadcast_to(np.asarray(params.activation_distance, dtype=float), (W,))
        rows = field_rows(params.points, params.capsules, params.body_contact)
        acts_on = np.ones((len(rows), W), bool) if params.acts_on is None else params.acts_on
        body = np.zeros(W, bool) if params.body_contact is None else np.asarray(params.body_contact, bool)
        walls = []
        for w, (shape, links) in enumerate(zip(params.walls, _wall_links(rows, acts_on, LINK_NAMES))):
            walls.append(
                WallInfo(
                    shape.name,
                    shape,
                    links,
                    float(stiffness[w]),
                    float(activation[w]),
                    "body" if body[w] else "origins",
                )
            )
        return cls(
            name=scenario.name,
            description=scenario.description,
            duration=float(scenario.duration),
            robot=scenario.robot.kind,
            mode="manual_guidance" if params.manual_guidance else "automatic",
            E_max=float(params.E_max),
            P_max=float(params.P_max),
            point_names=tuple(r.name for r in rows),
            walls=tuple(walls),
            acts_on=acts_on,
            d_min=float(params.d_min),
            wall_zone_damping=float(params.wall_zone_damping),
            joint_zone_damping=float(params.joint_zone_damping),
            joint_limits=params.joint_limits,
            hard_lower=model.lower,
            hard_upper=model.upper,
            effort_limits=model.effort,
            push_names=tuple(p.name for p in scenario.pushes),
            hands=tuple(_hand_info(h) for h in scenario.hands),
            scenario_yaml=scenario_text(scenario),
            tool=_tool_info(scenario.tool),
            controller=params,
        )

    @classmethod
    def from_yaml(cls, text: str, plant=None) -> "RunModel":
        """Re-read a model from the scenario YAML it was built from (``scenario_yaml``).

        The scenario was checked against the robot model when it ran, so only
        its sections' own checks run again here; the model of a text read
        before is the same (immutable) model, not rebuilt (``logs.load_log``).
        """
        if plant is not None:
            return cls.from_scenario(_logged_scenario(text), plant)
        return _model_of_text(text)


def _logged_scenario(text: str):
    """The scenario of a log's ``scenario_yaml``: its sections checked, not the model checks it passed when run."""
    scenario = loads_scenario(text, source="<log>", validate=False)
    scenario.validate()
    return scenario


@functools.lru_cache(maxsize=8)
def _model_of_text(text: str) -> "RunModel":
    return RunModel.from_scenario(_logged_scenario(text))


def constrained_points(scenario) -> list[ConstrainedPoint]:
    """Link-frame origins of all links, the tool's TCP (a point of link 7, named after its frame), extra points."""
    points = [ConstrainedPoint(name, i) for i, name in enumerate(LINK_NAMES)]
    if scenario.tool is not None:
        p_7T = flange_pose_in_link7() @ scenario.tool.tcp.X_FT.translation()
        points.append(ConstrainedPoint(scenario.tool.tcp.name, len(LINK_NAMES) - 1, tuple(float(c) for c in p_7T)))
    for link, extra in scenario.wall_field.extra_points.items():
        i = LINK_NAMES.index(link)
        for k, p in enumerate(extra):
            points.append(ConstrainedPoint(f"{link}/p{k + 1}", i, tuple(float(c) for c in p)))
    return points


def controller_parameters(scenario, plant) -> ControllerParameters:
    """The controller's parameters from a (validated) scenario."""
    c, f, jl = scenario.controller, scenario.wall_field, scenario.joint_limits
    shapes = wall_shapes(scenario)
    walls = WallSet([shape for shape, _ in shapes])
    points = constrained_points(scenario)
    body = np.array([w.contact_mode(f) == "body" for w in scenario.walls], dtype=bool)
    capsules = link_capsules(scenario.tool) if body.any() else None
    rows = field_rows(points, capsules, body)
    acts_on = np.array([[LINK_NAMES[r.link_index] in links for _, links in shapes] for r in rows], dtype=bool).reshape(
        len(rows), len(shapes)
    )
    stiffness = np.array([w.stiffness if w.stiffness is not None else f.stiffness for w in scenario.walls])
    activation = np.array(
        [w.activation_distance if w.activation_distance is not None else f.activation_distance for w in scenario.walls]
    )
    model = joint_limits(plant)
    lower = np.asarray(jl.lower, dtype=float) if jl.lower is not None else model.lower + jl.margin
    upper = np.asarray(jl.upper, dtype=float) if jl.upper is not None else model.upper - jl.margin
    limits = JointLimitParameters(
        lower, upper, jl.activation_lower, jl.activation_upper, jl.omega if jl.enabled else 0.0, jl.dq_min
    )
    return ControllerParameters(
        Kt=np.asarray(c.Kt, dtype=float),
        Kr=np.asarray(c.Kr, dtype=float),
        Kc=np.asarray(c.Kc, dtype=float),
        E_max=c.E_max,
        P_max=c.P_max,
        B=np.asarray(c.B, dtype=float),
        damping_injection=c.damping_injection,
        controller_period=controller_period(scenario.robot),
        end_effector_frame=c.end_effector_frame,
        manual_guidance=c.mode == "manual_guidance",
        walls=walls,
        points=points,
        acts_on=acts_on,
        capsules=capsules,
        body_contact=body if body.any() else None,
        wall_stiffness=stiffness if len(stiffness) else f.stiffness,
        activation_distance=activation if len(activation) else f.activation_distance,
        gamma=f.gamma,
        d_min=f.d_min,
        wall_zone_damping=f.zone_damping,
        wall_braking=f.braking,
        joint_limits=limits,
        joint_zone_damping=jl.zone_damping if jl.enabled else 0.0,
        joint_braking=jl.braking if jl.enabled else 0.0,
        effort_limits=model.effort,
        count_fields=scenario.energy.count_fields,
        ticks=controller_ticks(scenario.robot),
    )


def controller_period(robot) -> float:
    """The period of the loop that applies the command, s: a ``!Sim``'s hold (or plant step), FRI's send period,
    the LCM command period."""
    ticks = controller_ticks(robot)
    return float(ticks.period) if ticks is not None else float(robot.control_period)


def scenario_text(scenario) -> str:
    """The scenario as YAML (``yaml_dump_typed``) that ``scenario.loads_scenario`` reads back into an equal one."""
    from pydrake.common.yaml import yaml_dump_typed

    return yaml_dump_typed(scenario)


def _wall_links(rows, acts_on, link_names) -> list[tuple[str, ...]]:
    """The link names each wall acts on, from the rows (``terms.wall_fields.field_rows``) it acts on."""
    out = []
    for w in range(acts_on.shape[1]):
        links = sorted({rows[p].link_index for p in range(acts_on.shape[0]) if acts_on[p, w]})
        out.append(tuple(link_names[i] for i in links))
    return out


def _hand_info(hand) -> HandInfo:
    return HandInfo(
        name=hand.name,
        link=getattr(hand, "link", None) or None,
        joint=getattr(hand, "joint", None) or None,
        contact=float(hand.contact),
        release=None if hand.release is None else float(hand.release),
        speed=float(hand.speed),
        max_force=float(hand.max_force),
    )
