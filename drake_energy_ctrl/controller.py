"""The controller of eq. (2) as one Diagram of its terms.

``EnergyAwareController`` wires the shared kinematics system to the torque
terms and their sum::

    position, velocity -> RobotKinematics -> kinematics
    kinematics, X_WD, lambda -> MotionSpring -> tau_motion, U      (eqs. 4-9, 11)
    kinematics, U            -> EnergyScaler -> lambda, T, E_total  (eqs. 10-12)
    kinematics, tau_motion   -> DampingInjector -> tau_damping, beta, P_motion (13-15)
    kinematics               -> WallFields -> tau_walls, d, sigma  (eqs. 16-22)
    kinematics               -> JointLimitField -> tau_jla         (eqs. 23-24)
    kinematics               -> Compensation -> tau_coriolis [, tau_gravity]
    all terms                -> TorqueSum -> torque_commanded       (eq. 2)

The same controller drives the simulated robot, a real iiwa over FRI or a
robot behind Drake's LCM driver; the station says whether it compensates
gravity, and gravity is added here only when it does not.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from pydrake.systems.framework import Diagram, DiagramBuilder

from drake_energy_ctrl.constraints import JointLimitParameters, WallSet
from drake_energy_ctrl.desired_pose import FollowCurrentPose
from drake_energy_ctrl.kinematics import RobotKinematics
from drake_energy_ctrl.model import LINK_NAMES
from drake_energy_ctrl.terms.compensation import Compensation
from drake_energy_ctrl.terms.damping_injector import DampingInjector
from drake_energy_ctrl.terms.energy_scaler import EnergyScaler
from drake_energy_ctrl.terms.joint_limit_field import JointLimitField
from drake_energy_ctrl.terms.motion_spring import MotionSpring
from drake_energy_ctrl.terms.torque_sum import TorqueSum
from drake_energy_ctrl.terms.wall_fields import ConstrainedPoint, WallFields


@dataclass
class ControllerParameters:
    """Everything the controller needs, in SI units (see ``scenario`` for the file form)."""

    Kt: np.ndarray = field(default_factory=lambda: 2000.0 * np.eye(3))
    Kr: np.ndarray = field(default_factory=lambda: 100.0 * np.eye(3))
    Kc: np.ndarray = field(default_factory=lambda: np.zeros((3, 3)))
    E_max: float = 2.0
    P_max: float = 0.5
    B: np.ndarray = field(default_factory=lambda: 5.0 * np.eye(7))
    end_effector_frame: str = "iiwa_link_7"
    manual_guidance: bool = False
    walls: WallSet = field(default_factory=lambda: WallSet([]))
    points: list = field(default_factory=lambda: [ConstrainedPoint(n, i) for i, n in enumerate(LINK_NAMES)])
    acts_on: np.ndarray | None = None  # (P, W) bool; None: every wall on every point
    wall_stiffness: np.ndarray | float = 10.0
    activation_distance: np.ndarray | float = 0.05
    gamma: float = 2.0
    d_min: float = 1e-3
    wall_zone_damping: float = 0.0
    # Controller joint limits and field; omega = 0 switches the field off.
    joint_limits: JointLimitParameters = field(
        default_factory=lambda: JointLimitParameters.from_model_limits(
            [-2.96706, -2.0944, -2.96706, -2.0944, -2.96706, -2.0944, -3.05433],
            [2.96706, 2.0944, 2.96706, 2.0944, 2.96706, 2.0944, 3.05433],
        )
    )
    joint_zone_damping: float = 0.0
    effort_limits: np.ndarray = field(default_factory=lambda: np.array([176, 176, 110, 110, 110, 40, 40.0]))


#: Outputs of the controller diagram: exported name -> (system key, port name).
EXPORTED_OUTPUTS = {
    "torque_commanded": ("sum", "torque_commanded"),
    "saturated": ("sum", "saturated"),
    "fault": ("sum", "fault"),
    "tau_motion": ("spring", "torque"),
    "tau_damping": ("damping", "torque"),
    "tau_walls": ("walls", "torque"),
    "tau_jla": ("jla", "torque"),
    "tau_coriolis": ("compensation", "coriolis"),
    "ee_position": ("kinematics", "ee_position"),
    "ee_desired_position": ("spring", "p_WD"),
    "F_E_W": ("spring", "F_E_W"),
    "link_positions": ("kinematics", "link_positions"),
    "T": ("energy", "kinetic_energy"),
    "U": ("spring", "potential_energy"),
    "lambda": ("energy", "lambda"),
    "E_total": ("energy", "E_total"),
    "beta": ("damping", "beta"),
    "P_motion": ("damping", "P_motion"),
    "wall_distance": ("walls", "wall_distance"),
    "sigma": ("walls", "sigma"),
    "point_forces": ("walls", "point_forces"),
    "point_positions": ("walls", "point_positions"),
    "joint_limit_distance": ("jla", "joint_limit_distance"),
}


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
        - wall_distance
        - sigma
        - point_forces
        - point_positions
        - joint_limit_distance

    ``position``, ``velocity`` (n): the station's measured joint state.
    ``X_WD``: desired pose (abstract ``RigidTransform``); absent in manual
    guidance, where the desired pose follows the robot.  ``torque_commanded``
    (n): eq. (2), clipped to the effort limits, without gravity unless
    ``add_gravity``.  The other outputs are the terms and signals of the
    individual systems, for logging.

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
        n = plant.num_velocities()
        b = DiagramBuilder()
        systems = {}

        def add(key, system, name):
            system.set_name(name)
            systems[key] = b.AddSystem(system)
            return systems[key]

        kin = add("kinematics", RobotKinematics(plant, LINK_NAMES, params.end_effector_frame), "kinematics")
        spring = add("spring", MotionSpring(params.Kt, params.Kr, params.Kc, n), "motion_spring")
        energy = add("energy", EnergyScaler(params.E_max), "energy_scaler")
        damping = add("damping", DampingInjector(params.B, params.P_max), "damping_injector")
        P, W = len(params.points), len(params.walls)
        acts_on = np.ones((P, W), dtype=bool) if params.acts_on is None else params.acts_on
        walls = add(
            "walls",
            WallFields(
                params.walls, params.points, acts_on, params.wall_stiffness, params.activation_distance,
                params.gamma, params.d_min, params.wall_zone_damping, n,
            ),
            "wall_fields",
        )
        jla = add("jla", JointLimitField(params.joint_limits, params.joint_zone_damping), "joint_limit_field")
        comp = add("compensation", Compensation(n), "compensation")
        total = add("sum", TorqueSum(params.effort_limits, add_gravity=add_gravity), "torque_sum")

        for system in (spring, energy, damping, walls, jla, comp):
            b.Connect(kin.GetOutputPort("kinematics"), system.GetInputPort("kinematics"))
        b.Connect(spring.GetOutputPort("potential_energy"), energy.GetInputPort("potential_energy"))
        b.Connect(energy.GetOutputPort("lambda"), spring.GetInputPort("lambda"))
        b.Connect(spring.GetOutputPort("torque"), damping.GetInputPort("tau_motion"))
        b.Connect(spring.GetOutputPort("torque"), total.GetInputPort("tau_motion"))
        b.Connect(damping.GetOutputPort("torque"), total.GetInputPort("tau_damping"))
        b.Connect(walls.GetOutputPort("torque"), total.GetInputPort("tau_walls"))
        b.Connect(jla.GetOutputPort("torque"), total.GetInputPort("tau_jla"))
        b.Connect(comp.GetOutputPort("coriolis"), total.GetInputPort("tau_coriolis"))
        if add_gravity:
            b.Connect(comp.GetOutputPort("gravity"), total.GetInputPort("tau_gravity"))

        b.ExportInput(kin.GetInputPort("position"), "position")
        b.ExportInput(kin.GetInputPort("velocity"), "velocity")
        if params.manual_guidance:
            follow = add("follow", FollowCurrentPose(), "follow_current_pose")
            b.Connect(kin.GetOutputPort("kinematics"), follow.GetInputPort("kinematics"))
            b.Connect(follow.GetOutputPort("X_WD"), spring.GetInputPort("X_WD"))
        else:
            b.ExportInput(spring.GetInputPort("X_WD"), "X_WD")
        for name, (key, port) in EXPORTED_OUTPUTS.items():
            b.ExportOutput(systems[key].GetOutputPort(port), name)
        b.BuildInto(self)
        self.set_name("controller")
        self._systems = systems
        self._params = params

    @property
    def systems(self) -> dict:
        """The leaf systems by role: kinematics, spring, energy, damping, walls, jla, compensation, sum."""
        return dict(self._systems)

    @property
    def params(self) -> ControllerParameters:
        return self._params

    @property
    def plant(self):
        return self._plant
