"""The simulated iiwa station: a discrete MultibodyPlant that behaves like a KUKA in FRI torque mode.

The station is a Diagram holding

- a discrete MultibodyPlant (time step ``time_step``, default 1 ms) with the
  iiwa of :mod:`drake_energy_ctrl.robot.model` (and a tool on its flange, if given),
  and its SceneGraph;
- :class:`IiwaTorqueDrive`, the drives: it adds gravity compensation (computed
  on a separate controller plant, as Drake's ``SimIiwaDriver`` does in
  ``torque_only`` mode; with the tool, as a KUKA with the tool's load data) to the commanded torque and clamps the *total* motor
  torque to the effort limits, as the real drives do;
- :class:`ExternalTorqueEstimator`, an exact "external torque" signal;
- a demultiplexer splitting the iiwa state into positions and velocities;
- optionally :class:`~drake_energy_ctrl.stations.friction.JointFriction`, the
  joints' viscous and (regularised) Coulomb friction, applied to the plant as a
  generalized force. The controller never sees it (its plant is frictionless,
  as a controller's model of a real robot is).

Why not ``pydrake.manipulation.SimIiwaDriver``: in pydrake 1.51 it adds gravity
compensation but does not clamp, reports the *unclamped* sum as
``torque_measured``, has no clip flag, and its ``torque_external`` is a low-pass
filtered copy of the contact forces only (forces applied through the plant's
``applied_*_force`` inputs are missing). The two small systems here keep its
semantics where they matter (gravity from a separate controller plant, sign of
``torque_external``) and add the rest.

What the discrete plant itself does with effort limits (checked in pydrake
1.51.1, both the default SAP/lagged solver and TAMSI): it clamps the actuation
input of every actuator to its effort limit before the step, and reports the
clamped value on ``net_actuation``. The station's own clamp is therefore not
needed for the physics; it makes the clamping explicit, gives
``torque_measured`` and ``torque_clipped`` exactly what the plant applies, and
stays right if the plant's clamping ever changes. Generalized forces applied
through ``applied_generalized_force`` are *not* actuation and are never clamped.
The model's ``<dynamics><damping>`` is 0 and Drake 1.51 ignores
``<dynamics><friction>``, so all joint friction is the JointFriction system's.
The discrete plant also enforces the joint position limits (as constraints).

Frames: W is the world; ``iiwa_link_0`` is welded to W at identity.
"""

from __future__ import annotations

import copy

import numpy as np

from pydrake.multibody.plant import (
    AddMultibodyPlantSceneGraph,
    ApplyMultibodyPlantConfig,
    MultibodyPlant,
    MultibodyPlantConfig,
)
from pydrake.multibody.tree import JacobianWrtVariable, ModelInstanceIndex
from pydrake.systems.framework import BasicVector, Diagram, DiagramBuilder, LeafSystem
from pydrake.systems.primitives import Demultiplexer

from drake_energy_ctrl.robot.model import NUM_JOINTS, add_iiwa, joint_limits, make_controller_plant
from drake_energy_ctrl.stations.friction import FrictionLaw, JointFriction
from drake_energy_ctrl.stations.interface import (
    POSITION_MEASURED,
    TORQUE_COMMANDED,
    TORQUE_EXTERNAL,
    TORQUE_MEASURED,
    VELOCITY_ESTIMATED,
)

#: Sim-only port names (beyond stations.interface).
APPLIED_SPATIAL_FORCE = "applied_spatial_force"
APPLIED_GENERALIZED_FORCE = "applied_generalized_force"
TORQUE_CLIPPED = "torque_clipped"
STATE = "state"
BODY_POSES = "body_poses"
BODY_SPATIAL_VELOCITIES = "body_spatial_velocities"
QUERY_OBJECT = "query_object"


class IiwaTorqueDrive(LeafSystem):
    """The iiwa's drives in FRI torque mode: command plus gravity compensation, clamped.

    ``actuation = clip(torque_commanded - tau_g(q), -effort, +effort)``, where
    ``tau_g`` is the controller plant's ``CalcGravityGeneralizedForces`` (the
    generalized force *of* gravity, so ``-tau_g`` is the holding torque) and
    ``effort`` the actuator effort limits read from the controller plant, N m.

    .. pydrake_system::

        name: IiwaTorqueDrive
        input_ports:
        - state
        - torque_commanded
        output_ports:
        - actuation
        - torque_clipped
        - gravity_compensation

    - ``state`` (14): q (rad) then v (rad/s) of the iiwa.
    - ``torque_commanded`` (7): torque command without gravity, N m.
    - ``actuation`` (7): motor torque after clamping, N m (goes to the plant).
    - ``torque_clipped`` (1): 1.0 if the clamp is active on any joint, else 0.0.
    - ``gravity_compensation`` (7): ``-tau_g(q)``, N m.

    All outputs are direct feedthrough of the inputs (no state); the discrete
    plant samples ``actuation`` at the start of each step, so the values seen at
    time t are those applied over the step that starts at t.
    """

    def __init__(self, controller_plant: MultibodyPlant):
        """Args:
        controller_plant: a finalized plant holding only the iiwa (7 dof);
            kept by reference, it must outlive this system.
        """
        super().__init__()
        if controller_plant.num_velocities() != NUM_JOINTS:
            raise ValueError(
                f"controller plant must have {NUM_JOINTS} velocities, has {controller_plant.num_velocities()}"
            )
        self._plant = controller_plant
        self._plant_context = controller_plant.CreateDefaultContext()
        self._effort = joint_limits(controller_plant).effort.copy()
        self._last_q: np.ndarray | None = None
        self._last_g_comp = np.zeros(NUM_JOINTS)

        self._state = self.DeclareVectorInputPort(STATE, 2 * NUM_JOINTS)
        self._command = self.DeclareVectorInputPort(TORQUE_COMMANDED, NUM_JOINTS)
        both = {self._state.ticket(), self._command.ticket()}
        self.DeclareVectorOutputPort("actuation", NUM_JOINTS, self._calc_actuation, prerequisites_of_calc=both)
        self.DeclareVectorOutputPort(TORQUE_CLIPPED, 1, self._calc_clipped, prerequisites_of_calc=both)
        self.DeclareVectorOutputPort(
            "gravity_compensation",
            NUM_JOINTS,
            self._calc_gravity_compensation,
            prerequisites_of_calc={self._state.ticket()},
        )

    @property
    def effort_limits(self) -> np.ndarray:
        """The effort limits used by the clamp, N m (copy)."""
        return self._effort.copy()

    def _gravity_compensation(self, context) -> np.ndarray:
        q = self._state.Eval(context)[:NUM_JOINTS]
        # Memo on q: the three outputs and successive evaluations at one step
        # share one gravity computation. Keyed on the value, so it is safe for
        # any number of contexts.
        if self._last_q is None or not np.array_equal(q, self._last_q):
            self._plant.SetPositions(self._plant_context, q)
            self._last_g_comp = -self._plant.CalcGravityGeneralizedForces(self._plant_context)
            self._last_q = np.array(q, copy=True)
        return self._last_g_comp

    def _total(self, context) -> np.ndarray:
        return self._command.Eval(context) + self._gravity_compensation(context)

    def _calc_actuation(self, context, output: BasicVector):
        output.SetFromVector(np.clip(self._total(context), -self._effort, self._effort))

    def _calc_clipped(self, context, output: BasicVector):
        clipped = np.any(np.abs(self._total(context)) > self._effort)
        output.SetFromVector([1.0 if clipped else 0.0])

    def _calc_gravity_compensation(self, context, output: BasicVector):
        output.SetFromVector(self._gravity_compensation(context))


class ExternalTorqueEstimator(LeafSystem):
    """External joint torques on the iiwa: contact plus applied forces, exact.

    ``torque_external = tau_contact + tau_applied + sum_i J_i^T F_i``:

    - ``tau_contact``: the simulated plant's generalized contact forces on the
      iiwa (with the plant's sampled output ports, from the last step);
    - ``tau_applied``: the ``applied_generalized_force`` input;
    - ``J_i^T F_i``: joint torques of each ``ExternallyAppliedSpatialForce`` on
      an iiwa body (``J_i`` the spatial-velocity Jacobian of the application
      point Bq in W, ``F_i = F_Bq_W``); forces on other bodies are ignored.

    Sign: the generalized force exerted *on* the robot by the environment
    (positive pushes the joint towards positive q), the same sign as Drake's
    ``generalized_contact_forces`` and SimIiwaDriver's ``torque_external``.
    Unlike SimIiwaDriver it is not low-pass filtered (it has no contact noise
    to hide in the common case of applied forces, and a filter would add
    continuous state and lag). Unconnected force inputs count as zero.

    .. pydrake_system::

        name: ExternalTorqueEstimator
        input_ports:
        - state
        - generalized_contact_forces
        - applied_generalized_force
        - applied_spatial_force
        output_ports:
        - torque_external
    """

    def __init__(self, controller_plant: MultibodyPlant, sim_plant: MultibodyPlant, iiwa: ModelInstanceIndex):
        """Args:
        controller_plant: finalized plant with only the iiwa (kinematics).
        sim_plant: the simulated plant; used only here, to map its body
            indices (those in ExternallyAppliedSpatialForce) to iiwa bodies.
        iiwa: the iiwa's model instance in ``sim_plant``.
        """
        super().__init__()
        self._plant = controller_plant
        self._plant_context = controller_plant.CreateDefaultContext()
        self._world = controller_plant.world_frame()
        controller_iiwa = controller_plant.GetModelInstanceByName("iiwa")
        # sim-plant BodyIndex -> controller-plant body frame, by body name.
        self._frames = {}
        for index in sim_plant.GetBodyIndices(iiwa):
            name = sim_plant.get_body(index).name()
            if controller_plant.HasBodyNamed(name, controller_iiwa):  # a tool the drives' model lacks: ignored
                self._frames[index] = controller_plant.GetBodyByName(name, controller_iiwa).body_frame()

        self._state = self.DeclareVectorInputPort(STATE, 2 * NUM_JOINTS)
        self._contact = self.DeclareVectorInputPort("generalized_contact_forces", NUM_JOINTS)
        self._generalized = self.DeclareVectorInputPort(APPLIED_GENERALIZED_FORCE, NUM_JOINTS)
        self._spatial = self.DeclareAbstractInputPort(
            APPLIED_SPATIAL_FORCE, sim_plant.get_applied_spatial_force_input_port().Allocate()
        )
        self.DeclareVectorOutputPort(
            TORQUE_EXTERNAL,
            NUM_JOINTS,
            self._calc,
            prerequisites_of_calc={
                self._state.ticket(),
                self._contact.ticket(),
                self._generalized.ticket(),
                self._spatial.ticket(),
            },
        )

    def _calc(self, context, output: BasicVector):
        tau = np.array(self._contact.Eval(context), copy=True)
        if self._generalized.HasValue(context):
            tau += self._generalized.Eval(context)
        if self._spatial.HasValue(context):
            forces = self._spatial.Eval(context)
            if forces:
                q = self._state.Eval(context)[:NUM_JOINTS]
                self._plant.SetPositions(self._plant_context, q)
                for force in forces:
                    frame = self._frames.get(force.body_index)
                    if frame is None:
                        continue
                    J_WBq = self._plant.CalcJacobianSpatialVelocity(
                        self._plant_context,
                        JacobianWrtVariable.kV,
                        frame,
                        force.p_BoBq_B,
                        self._world,
                        self._world,
                    )
                    tau += J_WBq.T @ force.F_Bq_W.get_coeffs()
        output.SetFromVector(tau)


#: ``SimulatedIiwaStation(load_data=...)`` default: the drives know the simulated tool.
_SAME_AS_TOOL = object()


class SimulatedIiwaStation(Diagram):
    """The simulated iiwa 7 R800 in FRI torque mode (gravity compensated, drives clamped).

    .. pydrake_system::

        name: SimulatedIiwaStation
        input_ports:
        - torque_commanded
        - applied_spatial_force (optional)
        - applied_generalized_force (optional)
        output_ports:
        - position_measured
        - velocity_estimated
        - torque_measured
        - torque_external
        - torque_clipped
        - state
        - body_poses
        - body_spatial_velocities
        - query_object

    Inputs

    - ``torque_commanded`` (7): joint torques of eq. (2) *without* gravity, N m.
      Must be connected (or fixed).
    - ``applied_spatial_force`` (abstract, list of
      ExternallyAppliedSpatialForce, body indices of :attr:`plant`): the plant's
      input, e.g. driven by a hand model. Unconnected = no force.
    - ``applied_generalized_force`` (7): extra joint torques from the
      environment, N m; not clamped. Unconnected = zero.

    Outputs

    - ``position_measured`` (7, rad), ``velocity_estimated`` (7, rad/s): the
      plant state (exact, no noise or filter); ``state`` (14): q then v.
    - ``torque_measured`` (7, N m): torque the drives apply,
      ``clip(torque_commanded - tau_g(q), -effort, effort)``; at rest with zero
      command it equals ``-tau_g(q)``.
    - ``torque_external`` (7, N m): generalized force exerted on the robot by
      contact and by the two applied-force inputs (see
      :class:`ExternalTorqueEstimator`; Drake's sign convention).
    - ``torque_clipped`` (1): 1.0 when the drive clamp is active on any joint
      for the step starting now, else 0.0.
    - ``body_poses``, ``body_spatial_velocities``: the plant's abstract outputs
      (indexed by the plant's BodyIndex), for hand models and visualisation.
    - ``query_object``: the SceneGraph's, for visualisers.

    Friction: with a ``friction`` law the joints feel ``law.torque(v)``
    (:mod:`~drake_energy_ctrl.stations.friction`) on top of the applied
    generalized force; it is not part of ``torque_external`` (the environment's
    force) nor of ``torque_measured`` (the drives'). Without one (the
    default of this class; scenarios default to the published values) the
    joints are frictionless and the wiring is exactly that of a station without
    the friction system.

    The station compensates gravity itself (``compensates_gravity``), so the
    controller must not add it. The discrete plant uses Drake's default
    MultibodyPlantConfig apart from the time step (SAP solver, lagged contact
    approximation, sampled output ports), so no output depends directly on
    an input except through the drives and the estimator; a ``plant_config``
    (a scenario's ``robot: !Sim {plant_config: {...}}``) is applied to it with
    ``ApplyMultibodyPlantConfig``, at the station's own time step.
    """

    #: The station adds gravity compensation itself (like a KUKA in FRI torque mode).
    compensates_gravity = True

    def __init__(
        self,
        *,
        time_step: float = 1e-3,
        q0=None,
        friction: FrictionLaw | None = None,
        tool=None,
        load_data=_SAME_AS_TOOL,
        plant_config: MultibodyPlantConfig | None = None,
    ):
        """Args:
        time_step: the plant's discrete time step, s (> 0).
        q0: default joint positions, rad (7 values; default zeros).
        friction: the joints' friction law; None: frictionless.
        tool: a validated ``config.tool.ToolConfig`` on the flange of the
            simulated arm (body, collision and visual geometry), or None.
        load_data: the tool the drives' gravity model knows (the load data
            configured on a real robot): by default ``tool`` itself; None
            compensates the bare arm only.
        plant_config: a ``MultibodyPlantConfig`` for the plant (contact model,
            approximation, ...); its ``time_step`` is replaced by ``time_step``.
            None: Drake's defaults.
        """
        super().__init__()
        time_step = float(time_step)
        if not time_step > 0.0:
            raise ValueError(f"time_step must be > 0 s (a discrete plant), got {time_step}")
        q0 = np.zeros(NUM_JOINTS) if q0 is None else np.asarray(q0, dtype=float).reshape(-1)
        if q0.shape != (NUM_JOINTS,):
            raise ValueError(f"q0 must have {NUM_JOINTS} values, got {q0.size}")

        builder = DiagramBuilder()
        config = MultibodyPlantConfig() if plant_config is None else copy.copy(plant_config)
        config.time_step = time_step
        plant, scene_graph = AddMultibodyPlantSceneGraph(builder, time_step=time_step)
        ApplyMultibodyPlantConfig(config, plant)
        plant.set_name("plant")
        iiwa = add_iiwa(plant, tool=tool)
        plant.Finalize()
        plant.SetDefaultPositions(iiwa, q0)
        lower, upper = plant.GetPositionLowerLimits(), plant.GetPositionUpperLimits()
        if np.any(q0 < lower) or np.any(q0 > upper):
            raise ValueError(f"q0 {q0} is outside the joint limits [{lower}, {upper}] rad")

        # A separate controller plant: the drives' model, as on the real robot, with its load data.
        controller_plant = make_controller_plant(tool if load_data is _SAME_AS_TOOL else load_data)

        drive = builder.AddNamedSystem("drive", IiwaTorqueDrive(controller_plant))
        estimator = builder.AddNamedSystem("external_torque", ExternalTorqueEstimator(controller_plant, plant, iiwa))
        demux = builder.AddNamedSystem("state_demux", Demultiplexer(2 * NUM_JOINTS, NUM_JOINTS))

        state = plant.get_state_output_port(iiwa)
        builder.Connect(state, drive.GetInputPort(STATE))
        builder.Connect(state, estimator.GetInputPort(STATE))
        builder.Connect(state, demux.get_input_port())
        builder.Connect(drive.GetOutputPort("actuation"), plant.get_actuation_input_port(iiwa))
        builder.Connect(
            plant.get_generalized_contact_forces_output_port(iiwa),
            estimator.GetInputPort("generalized_contact_forces"),
        )

        builder.ExportInput(drive.GetInputPort(TORQUE_COMMANDED), TORQUE_COMMANDED)
        builder.ExportInput(plant.get_applied_spatial_force_input_port(), APPLIED_SPATIAL_FORCE)
        builder.ConnectInput(APPLIED_SPATIAL_FORCE, estimator.GetInputPort(APPLIED_SPATIAL_FORCE))
        friction_system = None
        if friction is None:
            builder.ExportInput(plant.get_applied_generalized_force_input_port(), APPLIED_GENERALIZED_FORCE)
        else:
            if not isinstance(friction, FrictionLaw):
                raise TypeError(f"friction must be a FrictionLaw or None, got {friction!r}")
            friction_system = builder.AddNamedSystem("joint_friction", JointFriction(friction))
            builder.Connect(state, friction_system.GetInputPort(STATE))
            builder.ExportInput(friction_system.GetInputPort(APPLIED_GENERALIZED_FORCE), APPLIED_GENERALIZED_FORCE)
            builder.Connect(
                friction_system.GetOutputPort("generalized_force"), plant.get_applied_generalized_force_input_port()
            )
        builder.ConnectInput(APPLIED_GENERALIZED_FORCE, estimator.GetInputPort(APPLIED_GENERALIZED_FORCE))

        builder.ExportOutput(demux.get_output_port(0), POSITION_MEASURED)
        builder.ExportOutput(demux.get_output_port(1), VELOCITY_ESTIMATED)
        builder.ExportOutput(drive.GetOutputPort("actuation"), TORQUE_MEASURED)
        builder.ExportOutput(estimator.GetOutputPort(TORQUE_EXTERNAL), TORQUE_EXTERNAL)
        builder.ExportOutput(drive.GetOutputPort(TORQUE_CLIPPED), TORQUE_CLIPPED)
        builder.ExportOutput(state, STATE)
        builder.ExportOutput(plant.get_body_poses_output_port(), BODY_POSES)
        builder.ExportOutput(plant.get_body_spatial_velocities_output_port(), BODY_SPATIAL_VELOCITIES)
        builder.ExportOutput(scene_graph.get_query_output_port(), QUERY_OBJECT)

        builder.BuildInto(self)

        self._plant = plant
        self._scene_graph = scene_graph
        self._iiwa = iiwa
        self._controller_plant = controller_plant  # keep alive: the drives hold it by reference
        self._drive = drive
        self._friction = friction_system
        self._time_step = time_step

    @property
    def plant(self) -> MultibodyPlant:
        """The simulated (discrete) MultibodyPlant."""
        return self._plant

    @property
    def scene_graph(self):
        """The station's SceneGraph."""
        return self._scene_graph

    @property
    def iiwa(self) -> ModelInstanceIndex:
        """The iiwa's model instance in :attr:`plant`."""
        return self._iiwa

    @property
    def controller_plant(self) -> MultibodyPlant:
        """The drives' own continuous plant (only the iiwa); not the simulated one."""
        return self._controller_plant

    @property
    def time_step(self) -> float:
        """The plant's time step, s."""
        return self._time_step

    @property
    def effort_limits(self) -> np.ndarray:
        """The drives' effort limits, N m (one per joint of JOINT_NAMES)."""
        return self._drive.effort_limits

    @property
    def friction(self) -> JointFriction | None:
        """The joint-friction system (its ``law``), or None for a frictionless station."""
        return self._friction


def add_simulated_iiwa_station(
    builder: DiagramBuilder,
    *,
    time_step: float = 1e-3,
    q0=None,
    friction: FrictionLaw | None = None,
    name: str = "station",
    tool=None,
    plant_config: MultibodyPlantConfig | None = None,
) -> SimulatedIiwaStation:
    """Build a :class:`SimulatedIiwaStation`, add it to ``builder`` as ``name`` and return it.

    Args:
        builder: the DiagramBuilder to add the station to.
        time_step: the plant's discrete time step, s.
        q0: the plant's default joint positions, rad (7 values, default zeros).
        friction: the joints' friction law; None: frictionless.
        name: the station's system name.
        tool: a validated ``config.tool.ToolConfig`` on the flange (in the plant and the drives' gravity model).
        plant_config: a ``MultibodyPlantConfig`` applied to the plant (its time step replaced); None: the defaults.
    """
    station = SimulatedIiwaStation(time_step=time_step, q0=q0, friction=friction, tool=tool, plant_config=plant_config)
    station.set_name(name)
    builder.AddSystem(station)
    return station


__all__ = [
    "APPLIED_GENERALIZED_FORCE",
    "APPLIED_SPATIAL_FORCE",
    "BODY_POSES",
    "BODY_SPATIAL_VELOCITIES",
    "ExternalTorqueEstimator",
    "IiwaTorqueDrive",
    "QUERY_OBJECT",
    "STATE",
    "SimulatedIiwaStation",
    "TORQUE_CLIPPED",
    "add_simulated_iiwa_station",
]
