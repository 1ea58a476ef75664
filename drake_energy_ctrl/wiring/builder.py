"""From a scenario to a wired Drake diagram: station, controller, hands, pushes, loggers.

``add_energy_controller(builder, scenario, station=...)`` adds all of it to a
``DiagramBuilder`` the caller owns and returns the ``EnergyControllerParts``
(the station, the controller, its ports, the loggers, the ``RunModel``), so the
caller can keep wiring (a ``LogVectorOutput``, a system of one's own) before
``Build()``; ``build_diagram(scenario)`` is that plus ``Build()``::

    DesiredPoseSource --X_WD--> EnergyAwareController --torque_commanded--> [CommandHold] --> station
          station --position_measured, velocity_estimated--> controller
    station --body_poses, body_spatial_velocities, state--> HumanHands (sim)
    HumanHands, ExternalPushes --applied_spatial_force, applied_generalized_force-->
          [AppliedForceAdder when both exist] --> station (sim)

and a Drake ``VectorLogSink`` on every signal of ``logs.SIGNALS``.  The
``CommandHold`` (``command_hold.py``) is there only when the scenario sets
``robot: !Sim {controller_period}``: the controller then runs every k-th plant
step and the station holds its command in between.  The station
is chosen by ``scenario.robot`` (``!Sim``, ``!Fri``, ``!Lcm``), or is the
caller's own (``station=``); all meet the station contract of
``stations.interface`` (the five ports and a declared ``compensates_gravity``;
a station that does not declare it is refused), so nothing else changes
between simulation and the real robot.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from pydrake.math import RigidTransform, RollPitchYaw
from pydrake.systems.framework import DiagramBuilder

from drake_energy_ctrl.control.command_hold import COMMAND, HELD, CommandHold, controller_ticks
from drake_energy_ctrl.control.controller import EnergyAwareController
from drake_energy_ctrl.control.desired_pose import DesiredPoseSource, DesiredPoseTrajectory, PoseWaypoint
from drake_energy_ctrl.people.hands import AppliedForceAdder, HumanHands
from drake_energy_ctrl.robot.kinematics import RobotKinematics
from drake_energy_ctrl.robot.model import LINK_NAMES, make_controller_plant
from drake_energy_ctrl.people.pushes import ExternalPushes
from drake_energy_ctrl.wiring.run_model import RunModel
from drake_energy_ctrl.config import Fri, Lcm, Scenario, Sim
from drake_energy_ctrl.stations.interface import (
    POSITION_MEASURED,
    TORQUE_COMMANDED,
    VELOCITY_ESTIMATED,
    check_station,
)
from drake_energy_ctrl.common.validation import ConfigError, within


@dataclass
class EnergyControllerParts:
    """What ``add_energy_controller`` added to the caller's builder: typed handles to wire and analyse a run.

    The systems are those of the builder (connect to their ports before
    ``Build()``); ``loggers`` maps each signal of ``logs.SIGNALS`` to its
    ``SignalLog``, read after a run by ``logs.collect_log(parts, root_context)``;
    ``model`` is the run's ``RunModel``, which metrics and plots read.
    """

    scenario: Scenario
    station: object  # a system meeting stations.interface's contract
    controller: EnergyAwareController
    desired: DesiredPoseSource | None
    pushes: ExternalPushes | None
    hands: HumanHands | None = None
    hold: CommandHold | None = None  # robot: !Sim {controller_period}: the zero-order hold before the station
    model: RunModel | None = None  # the typed run model metrics and plots read
    loggers: dict = field(default_factory=dict)  # signal name -> SignalLog
    view: object = None  # viz.scene.CellViewParts when drawn in Meshcat
    interactive: object = None  # viz.interactive.InteractiveSetpoints under --interactive

    @property
    def torque_commanded(self):
        """The controller's ``torque_commanded`` output port (eq. 2; what the station receives, held or not)."""
        return self.controller.GetOutputPort("torque_commanded")

    @property
    def position_measured(self):
        """The station's ``position_measured`` output port (7, rad)."""
        return self.station.GetOutputPort(POSITION_MEASURED)

    @property
    def velocity_estimated(self):
        """The station's ``velocity_estimated`` output port (7, rad/s)."""
        return self.station.GetOutputPort(VELOCITY_ESTIMATED)

    @property
    def X_WD(self):
        """The desired pose's ``X_WD`` output port, or None (manual guidance: no desired pose)."""
        return None if self.desired is None else self.desired.GetOutputPort("X_WD")


@dataclass
class BuiltDiagram(EnergyControllerParts):
    """A built run: the parts of ``add_energy_controller`` and the ``diagram`` they were built into."""

    diagram: object = None


def start_pose(scenario: Scenario, plant) -> RigidTransform:
    """X_WE at the scenario's start configuration q0."""
    kin = RobotKinematics(plant, LINK_NAMES, scenario.controller.end_effector_frame)
    return kin.compute(np.asarray(scenario.q0, dtype=float), np.zeros(len(scenario.q0))).X_WE


def desired_trajectory(scenario: Scenario, plant) -> DesiredPoseTrajectory:
    """The desired pose through the scenario's waypoints; no waypoints: the start pose."""
    X_WE0 = start_pose(scenario, plant)
    waypoints = []
    for wp in scenario.trajectory.waypoints:
        R = RollPitchYaw(wp.rpy).ToRotationMatrix() if wp.rpy is not None else X_WE0.rotation()
        waypoints.append(PoseWaypoint(wp.time, RigidTransform(R, np.asarray(wp.position, dtype=float))))
    return DesiredPoseTrajectory(waypoints or [PoseWaypoint(0.0, X_WE0)])


def control_period(scenario: Scenario) -> float:
    """The station's update period, s: the plant step, the FRI send period or the LCM period."""
    return scenario.robot.control_period


def add_station(builder: DiagramBuilder, scenario: Scenario):
    """Add the station ``scenario.robot`` configures and return it.

    Raises ``ConfigError`` naming ``robot.<field>`` for a bad station setting
    (a scenario built in code need not have been validated).
    """
    robot = scenario.robot
    with within("robot"):
        robot.validate()
    if isinstance(robot, Sim):
        from drake_energy_ctrl.stations.sim_station import add_simulated_iiwa_station

        q0 = np.asarray(scenario.q0, dtype=float)
        station = add_simulated_iiwa_station(
            builder,
            time_step=robot.time_step,
            q0=q0,
            friction=robot.friction.law(),
            tool=scenario.tool,
            plant_config=robot.plant_config,
        )
    elif isinstance(robot, Fri):
        from drake_energy_ctrl.stations.fri.station import add_fri_station

        try:
            station = add_fri_station(builder, robot)
        except OSError as e:  # the station binds its UDP port when built
            raise ConfigError(_fri_bind_problem(e, robot)) from None
    elif isinstance(robot, Lcm):
        from drake_energy_ctrl.stations.lcm_station import add_lcm_station

        station = add_lcm_station(builder, robot)
    else:
        raise TypeError(f"robot: must be Sim, Fri or Lcm, got {robot!r}")
    return station


def _fri_bind_problem(error: OSError, robot) -> str:
    """One line for an FRI station that cannot bind its port: the field to change and how."""
    import errno

    what = error.strerror or str(error)
    if error.errno == errno.EADDRNOTAVAIL:
        return f"robot.bind_host: {what} (no interface of this machine has that address; set robot.bind_host)"
    if error.errno == errno.EADDRINUSE:
        return (
            f"robot.port: {what} (another process has the port; stop it, or choose another: "
            f"--set robot.port=N, and the same port in the robot's FRIConfiguration)"
        )
    return f"robot.port: {what}"


def add_command_hold(builder: DiagramBuilder, scenario: Scenario, controller, station) -> CommandHold | None:
    """Connect the controller's command to the station, through a ``CommandHold`` when the scenario sets a
    controller period (``robot: !Sim {controller_period}``); return the hold, or None (a direct connection)."""
    command = controller.GetOutputPort("torque_commanded")
    ticks = controller_ticks(scenario.robot)
    if ticks is None:
        builder.Connect(command, station.GetInputPort(TORQUE_COMMANDED))
        return None
    hold = builder.AddNamedSystem("command_hold", CommandHold(command.size(), ticks))
    builder.Connect(command, hold.GetInputPort(COMMAND))
    builder.Connect(hold.GetOutputPort(HELD), station.GetInputPort(TORQUE_COMMANDED))
    return hold


def add_energy_controller(
    builder: DiagramBuilder,
    scenario: Scenario,
    *,
    station=None,
    meshcat=None,
    log: bool = True,
    interactive: bool = False,
) -> EnergyControllerParts:
    """Add the scenario's controller, desired pose, pushes, hands and loggers to ``builder``; return the parts.

    Args:
        builder: a ``DiagramBuilder`` the caller owns (and later builds).
        scenario: a validated ``Scenario``.
        station: a system already in ``builder`` that meets the station contract
            (``stations.interface``: the five ports and a declared
            ``compensates_gravity``); None: add the station ``scenario.robot``
            configures.  Pushes and hands need ``station.plant`` and its
            ``body_poses``, ``body_spatial_velocities``, ``state``,
            ``applied_spatial_force`` and ``applied_generalized_force`` ports.
        meshcat: an optional ``Meshcat`` to draw the cell in (``viz``): walls, bands,
            the arm (simulated or measured), points, target and live values.
        log: add the Drake loggers of ``logs.SIGNALS``.
        interactive: add Meshcat sliders for the gains, bounds and target
            (``viz.interactive``; needs ``meshcat``).

    Raises ``StationContractError`` (one line) for a station that does not meet the contract.
    """
    from drake_energy_ctrl.wiring.logs import add_loggers

    if station is None:
        station = add_station(builder, scenario)
    compensates_gravity = check_station(station)
    plant = make_controller_plant(scenario.tool)
    model = RunModel.from_scenario(scenario, plant)
    params = model.controller
    controller = builder.AddSystem(EnergyAwareController(plant, params, add_gravity=not compensates_gravity))
    builder.Connect(station.GetOutputPort(POSITION_MEASURED), controller.GetInputPort("position"))
    builder.Connect(station.GetOutputPort(VELOCITY_ESTIMATED), controller.GetInputPort("velocity"))
    hold = add_command_hold(builder, scenario, controller, station)

    desired = desired_port = setpoints = None
    if not params.manual_guidance:
        desired = builder.AddNamedSystem("desired_pose", DesiredPoseSource(desired_trajectory(scenario, plant)))
        desired_port = desired.GetOutputPort("X_WD")
    if interactive:
        if meshcat is None:
            raise ValueError("interactive: needs a Meshcat (--meshcat)")
        from drake_energy_ctrl.viz.interactive import add_interactive

        setpoints, desired_port = add_interactive(builder, meshcat, controller, model, desired_port)
    if desired_port is not None:
        builder.Connect(desired_port, controller.GetInputPort("X_WD"))

    pushes, hands = add_people(builder, scenario, station)

    view = None
    if meshcat is not None:
        from drake_energy_ctrl.viz import add_cell_view

        view = add_cell_view(builder, station, controller, meshcat, model, desired_port)

    parts = EnergyControllerParts(
        scenario=scenario,
        station=station,
        controller=controller,
        desired=desired,
        pushes=pushes,
        hands=hands,
        model=model,
        view=view,
        interactive=setpoints,
        hold=hold,
    )
    if log:
        period = scenario.logging.period or control_period(scenario)
        parts.loggers = add_loggers(builder, parts, period)
    return parts


def add_people(builder: DiagramBuilder, scenario: Scenario, station):
    """Add the scenario's scripted pushes and simulated hands, driving ``station``'s plant; return (pushes, hands)."""
    pushes = hands = None
    if not (scenario.pushes or scenario.hands):
        return pushes, hands
    if not scenario.simulated:
        raise ValueError("pushes, hands: act on the simulated robot only (robot: !Sim)")
    plant = getattr(station, "plant", None)
    if plant is None:
        raise ValueError(
            f"pushes, hands: need the station's MultibodyPlant as station.plant; station "
            f"{station.get_name()!r} has none"
        )
    sources = []
    if scenario.pushes:
        pushes = builder.AddNamedSystem("pushes", ExternalPushes(plant, scenario.pushes))
        sources.append(pushes)
    if scenario.hands:
        hands = builder.AddNamedSystem("hands", HumanHands(plant, scenario.hands, scenario.robot.time_step))
        for port in ("body_poses", "body_spatial_velocities", "state"):
            builder.Connect(station.GetOutputPort(port), hands.GetInputPort(port))
        sources.append(hands)
    if len(sources) == 1:
        (source,) = sources
    else:
        source = builder.AddNamedSystem(
            "applied_forces",
            AppliedForceAdder(
                len(sources), plant.num_velocities(), plant.get_applied_spatial_force_input_port().Allocate()
            ),
        )
        for i, system in enumerate(sources):
            builder.Connect(
                system.GetOutputPort("applied_spatial_force"), source.GetInputPort(f"applied_spatial_force_{i}")
            )
            builder.Connect(
                system.GetOutputPort("applied_generalized_force"), source.GetInputPort(f"applied_generalized_force_{i}")
            )
    builder.Connect(source.GetOutputPort("applied_spatial_force"), station.GetInputPort("applied_spatial_force"))
    builder.Connect(
        source.GetOutputPort("applied_generalized_force"), station.GetInputPort("applied_generalized_force")
    )
    return pushes, hands


def build_diagram(
    scenario: Scenario, *, meshcat=None, log: bool = True, interactive: bool = False, station=None
) -> BuiltDiagram:
    """``add_energy_controller`` into a new ``DiagramBuilder``, built; ``station`` as there (None: the scenario's).

    ``station`` here is a function ``station(builder) -> system`` that adds the
    station to the new builder (the builder does not exist before this call).
    """
    builder = DiagramBuilder()
    system = station(builder) if station is not None else None
    parts = add_energy_controller(builder, scenario, station=system, meshcat=meshcat, log=log, interactive=interactive)
    built = BuiltDiagram(**{f: getattr(parts, f) for f in parts.__dataclass_fields__})
    built.diagram = builder.Build()
    built.diagram.set_name(f"scenario_{scenario.name}")
    return built
