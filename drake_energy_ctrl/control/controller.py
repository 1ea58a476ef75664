"""The controller of eq. (2) as one Diagram of its terms.

``EnergyAwareController`` is built from the registry ``terms.TERMS`` (one
``terms.base.Term`` per system, in the order of eq. 2): it adds each term's
system, connects the shared kinematics to it, makes the declared couplings and
feeds each torque, with its sign, to the sum::

    position, velocity -> RobotKinematics -> kinematics
    kinematics, X_WD, lambda -> MotionSpring -> tau_motion, U      (eqs. 4-9, 11)
    kinematics, U            -> EnergyScaler -> lambda, T, E_total  (eqs. 10-12)
    kinematics, tau_motion   -> DampingInjector -> tau_damping, beta, P_motion (13-15)
    kinematics               -> WallFields -> tau_walls, d, sigma  (eqs. 16-22)
    kinematics               -> JointLimitField -> tau_jla         (eqs. 23-24)
    kinematics               -> Compensation -> tau_coriolis [, tau_gravity]
    (off by default)            BiasTorque -> tau_bias
    all terms                -> TorqueSum -> torque_commanded       (eq. 2)
    kinematics, d, U, lambda -> FieldEnergy -> V_walls, V_jla, E_fields (V_fields -> EnergyScaler
                                               with count_fields)

The loop over the registry runs once, at construction; the diagram it builds is
the one wired by hand before (docs/dev/terms.md).

The same controller drives the simulated robot, a real iiwa over FRI or a
robot behind Drake's LCM driver; the station says whether it compensates
gravity, and gravity is added here only when it does not.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

import numpy as np

from pydrake.systems.framework import Diagram, DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource

from drake_energy_ctrl.constraints import JointLimitParameters, WallSet
from drake_energy_ctrl.control.desired_pose import FollowCurrentPose
from drake_energy_ctrl.robot.kinematics import RobotKinematics
from drake_energy_ctrl.robot.model import LINK_NAMES, joint_limits
from drake_energy_ctrl.control.terms import TERMS, TORQUE_TERMS, Signal
from drake_energy_ctrl.control.terms.field_energy import make_field_energy
from drake_energy_ctrl.control.terms.torque_sum import TorqueSum
from drake_energy_ctrl.control.terms.wall_fields import ConstrainedPoint


@dataclass
class ControllerParameters:
    """Everything the controller needs, in SI units (see ``scenario`` for the file form).

    ``joint_limits`` and ``effort_limits`` None: read from the controller's
    plant (``model.joint_limits``), the joint limits less 0.05 rad on each side;
    ``for_plant`` fills them in.  ``bias_torque`` (n, N m) None: no bias term.
    ``count_fields``: lambda makes room for the energy the fields store
    (``energy: {count_fields: true}``).
    """

    Kt: np.ndarray = field(default_factory=lambda: 2000.0 * np.eye(3))
    Kr: np.ndarray = field(default_factory=lambda: 100.0 * np.eye(3))
    Kc: np.ndarray = field(default_factory=lambda: np.zeros((3, 3)))
    E_max: float = 2.0
    P_max: float = 0.5
    B: np.ndarray = field(default_factory=lambda: 5.0 * np.eye(7))
    # eq. (15) as printed ("printed", the paper's) or with beta capped from M(q) and the controller period
    # ("bounded", the shipped controller): terms/damping_injector.py.
    damping_injection: str = "bounded"
    # The period h of the loop that applies the command, s (the plant step, a hold's period, the FRI send period).
    controller_period: float = 0.001
    end_effector_frame: str = LINK_NAMES[-1]
    manual_guidance: bool = False
    walls: WallSet = field(default_factory=lambda: WallSet([]))
    points: list = field(default_factory=lambda: [ConstrainedPoint(n, i) for i, n in enumerate(LINK_NAMES)])
    acts_on: np.ndarray | None = None  # (P, W) bool over the wall field's rows; None: every wall on every row
    # Body contact: the link capsules (body_geometry.LinkCapsules) and which walls act on them ((W,) bool);
    # None: every wall on the points (link origins and extra points, the paper).  With body contact the
    # rows of acts_on are terms.wall_fields.field_row_names: the capsules, then the extra points.
    capsules: object | None = None
    body_contact: np.ndarray | None = None
    wall_stiffness: np.ndarray | float = 10.0
    activation_distance: np.ndarray | float = 0.05
    gamma: float = 2.0
    d_min: float = 1e-3
    wall_zone_damping: float = 0.0
    # The speed-aware wall brake's share of the drives' force along each wall's normal (terms/wall_fields.py); 0: off.
    wall_braking: float = 0.5
    # Controller joint limits and field; omega = 0 switches the field off.  None: the model's, less 0.05 rad.
    joint_limits: JointLimitParameters | None = None
    joint_zone_damping: float = 0.0
    # The speed-aware joint-limit brake's share of the effort limits (terms/joint_limit_field.py); 0: off.
    joint_braking: float = 0.5
    effort_limits: np.ndarray | None = None  # None: the model's actuator effort limits
    bias_torque: np.ndarray | None = None  # tau_bias, N m per joint; None: off
    # The energy scaler bounds E_fields = T + lambda U + V_walls + V_jla instead of E_total (terms/energy_scaler.py).
    count_fields: bool = False
    # The controller's ticks (command_hold.ControllerTicks) when it runs every k-th plant step behind a
    # zero-order hold: its discrete state (the wall sides) updates at those ticks only.  None: every step.
    ticks: object | None = None

    def for_plant(self, plant) -> "ControllerParameters":
        """These parameters with the limits left None read from ``plant`` (a copy; self if none is None)."""
        if self.joint_limits is not None and self.effort_limits is not None:
            return self
        model = joint_limits(plant)
        return dataclasses.replace(
            self,
            joint_limits=(
                JointLimitParameters.from_model_limits(model.lower, model.upper)
                if self.joint_limits is None
                else self.joint_limits
            ),
            effort_limits=model.effort if self.effort_limits is None else self.effort_limits,
        )


#: The sum's outputs: (port, exported name, log name).
_SUM_SIGNALS = (
    Signal("torque_commanded", "torque_commanded", log="tau_commanded"),
    Signal("saturated", "saturated"),
    Signal("fault", "fault"),
)


#: The energy the fields store (``terms/field_energy.py``), after every term's signals.
_FIELD_ENERGY_SIGNALS = (
    Signal("V_walls", "V_walls"),
    Signal("V_jla", "V_jla"),
    Signal("E_fields", "E_fields"),
)


def _exported_signals() -> list[tuple[str, Signal]]:
    """(system key, signal) of every exported output, in order: the sum, each term's torque, each term's signals,
    the field energy."""
    out = [("sum", s) for s in _SUM_SIGNALS]
    out += [(t.key, Signal(t.torque, t.name)) for t in TORQUE_TERMS]
    for t in TERMS:
        for s in t.signals:
            key, port = s.port.split(".", 1) if "." in s.port else (t.key, s.port)
            out.append((key, Signal(port, s.name, s.log)))
    out += [("field_energy", s) for s in _FIELD_ENERGY_SIGNALS]
    return out


#: Outputs of the controller diagram: exported name -> (system key, port name), from ``terms.TERMS``.
EXPORTED_OUTPUTS: dict[str, tuple[str, str]] = {s.name: (key, s.port) for key, s in _exported_signals()}

#: The controller outputs the run log records: log name -> exported name (``logs.SIGNALS``).
LOGGED_OUTPUTS: dict[str, str] = {s.log_name: s.name for _, s in _exported_signals() if s.log_name is not None}


class EnergyAwareController(Diagram):
    """The energy-aware impedance controller with walls and joint-limit avoidance.

    .. pydrake_system::

        name: EnergyAwareController
        input_ports:
        - position
        - velocity
        - X_WD
        output_ports:
        - torque_commanded
        - saturated
        - fault
        - tau_motion
        - tau_damping
        - tau_walls
        - tau_jla
        - tau_coriolis
        - tau_bias
        - ee_position
        - ee_desired_position
        - F_E_W
        - link_positions
        - T
        - U
        - lambda
        - E_total
        - beta
        - P_motion
        - beta_printed
        - beta_max
        - P_excess
        - wall_distance
        - sigma
        - point_forces
        - point_positions
        - joint_limit_distance
        - V_walls
        - V_jla
        - E_fields

    ``position``, ``velocity`` (n): the station's measured joint state.
    ``X_WD``: desired pose (abstract ``RigidTransform``); absent in manual
    guidance, where the desired pose follows the robot.  The terms' optional
    inputs (``Kt_scale``, ``E_max_scale``, ``P_max_scale``, ``stiffness_scale``,
    from ``Term.optional_inputs``) are exported under their names; left
    unconnected they give the scenario's values.  ``torque_commanded``
    (n): eq. (2), clipped to the effort limits, without gravity unless
    ``add_gravity``.  The other outputs are the terms and signals of the
    individual systems, for logging (``EXPORTED_OUTPUTS``, from ``terms.TERMS``;
    a term that is off exports zero torque).

    Args:
        plant: the controller's own finalized MultibodyPlant (never the
            simulated one); kept alive by this diagram.
        params: ``ControllerParameters``.
        add_gravity: add gravity compensation (only for a robot that does not
            compensate gravity itself).
    """

    def __init__(self, plant, params: ControllerParameters, add_gravity: bool = False):
        super().__init__()
        self._plant = plant
        params = params.for_plant(plant)
        n = plant.num_velocities()
        b = DiagramBuilder()
        systems = {}

        def add(key, system, name):
            system.set_name(name)
            systems[key] = b.AddSystem(system)
            return systems[key]

        kin = add("kinematics", RobotKinematics(plant, LINK_NAMES, params.end_effector_frame), "kinematics")
        terms = [t for t in TERMS if t.is_enabled(params)]
        # A term that is off is not built; its torque is exported as a constant zero (not summed).
        zero = {}
        for t in TERMS:
            if t.is_enabled(params):
                add(t.key, t.make(params, n), t.system_name)
            elif t.name is not None:
                zero[t.name] = b.AddNamedSystem(f"{t.system_name}_off", ConstantVectorSource(np.zeros(n)))
        summed = [(t.name, t.sign) for t in terms if t.name is not None]
        if add_gravity:
            summed.append(("tau_gravity", +1.0))
        total = add("sum", TorqueSum(params.effort_limits, summed), "torque_sum")

        desired = []  # input ports that read the desired pose X_WD
        for t in terms:
            system = systems[t.key]
            if system.HasInputPort("kinematics"):
                b.Connect(kin.GetOutputPort("kinematics"), system.GetInputPort("kinematics"))
            for port, source in t.inputs.items():
                if source == "X_WD":
                    desired.append(system.GetInputPort(port))
                    continue
                key, out = source.split(".", 1)
                b.Connect(systems[key].GetOutputPort(out), system.GetInputPort(port))
            if t.name is not None:
                b.Connect(system.GetOutputPort(t.torque), total.GetInputPort(t.name))
        if add_gravity:
            b.Connect(systems["compensation"].GetOutputPort("gravity"), total.GetInputPort("tau_gravity"))
        self._add_field_energy(b, add, systems, params)

        b.ExportInput(kin.GetInputPort("position"), "position")
        b.ExportInput(kin.GetInputPort("velocity"), "velocity")
        if params.manual_guidance:
            follow = add("follow", FollowCurrentPose(), "follow_current_pose")
            b.Connect(kin.GetOutputPort("kinematics"), follow.GetInputPort("kinematics"))
            for port in desired:
                b.Connect(follow.GetOutputPort("X_WD"), port)
        elif desired:
            b.ExportInput(desired[0], "X_WD")
            for port in desired[1:]:
                b.ConnectInput("X_WD", port)
        for t in terms:  # optional inputs (gain and bound scales): exported, left unconnected here
            for port in t.optional_inputs:
                b.ExportInput(systems[t.key].GetInputPort(port), port)
        for name, (key, port) in EXPORTED_OUTPUTS.items():
            if key in systems:
                b.ExportOutput(systems[key].GetOutputPort(port), name)
            elif name in zero:
                b.ExportOutput(zero[name].get_output_port(), name)
        b.BuildInto(self)
        self.set_name("controller")
        self._systems = systems
        self._params = params

    @staticmethod
    def _add_field_energy(b, add, systems, params):
        """V_walls, V_jla, E_fields from the wall distances, q, U and lambda; fed to the scaler with count_fields."""
        energy = add("field_energy", make_field_energy(params, systems["walls"]), "field_energy")
        b.Connect(systems["kinematics"].GetOutputPort("kinematics"), energy.GetInputPort("kinematics"))
        b.Connect(systems["walls"].GetOutputPort("wall_distance"), energy.GetInputPort("wall_distance"))
        b.Connect(systems["spring"].GetOutputPort("potential_energy"), energy.GetInputPort("potential_energy"))
        b.Connect(systems["energy"].GetOutputPort("lambda"), energy.GetInputPort("lambda"))
        if params.count_fields:
            b.Connect(energy.GetOutputPort("V_fields"), systems["energy"].GetInputPort("field_energy"))

    @property
    def systems(self) -> dict:
        """The leaf systems by role (``Term.key``): kinematics, spring, energy, damping, walls, jla, compensation,
        the terms switched on (bias), sum, field_energy, and follow in manual guidance."""
        return dict(self._systems)

    @property
    def params(self) -> ControllerParameters:
        """The parameters in use, with the limits read from the plant where they were None."""
        return self._params

    @property
    def plant(self):
        return self._plant
