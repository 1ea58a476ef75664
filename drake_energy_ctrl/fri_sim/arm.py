"""fri-sim's arm: the simulated iiwa 7 station it drives, one plant step per send period.

:class:`SimulatedArm` is a mixin of ``fri_sim/robot.py``'s ``FriRobotSimulator``.
It builds the project's simulated station
(:func:`drake_energy_ctrl.stations.sim_station.add_simulated_iiwa_station`: the
iiwa 7 MultibodyPlant, gravity compensation added by the "drives", total motor
torque clamped to the effort limits) with a time step of one send period, and
in the joint-position client command mode the joint controller of
``fri_sim/joint_control.py``.  The drives' torque input is one fixed value,
overwritten in place each tick (``_apply``), and ``_measure`` reads the measured position and torques a
monitoring message carries.  Drake is imported only when a simulator is built,
so ``fri-sim --help`` is fast.
"""

import numpy as np

from drake_energy_ctrl.stations.fri.codec import NUM_JOINTS
from drake_energy_ctrl.fri_sim.joint_control import JointPositionControl


class SimulatedArm:
    """The plant side of the simulator (needs ``config`` and ``_h``, the send period)."""

    def _build_arm(self, q0: np.ndarray) -> None:
        """Build the station, its simulator and contexts, the torque input and, in position mode, the joint controller."""
        # Imported here so `--help` is fast and the module imports without Drake.
        from pydrake.systems.analysis import Simulator
        from pydrake.systems.framework import DiagramBuilder

        from drake_energy_ctrl.stations.sim_station import add_simulated_iiwa_station

        c = self.config
        builder = DiagramBuilder()
        self._station = add_simulated_iiwa_station(builder, time_step=self._h, q0=q0, name="robot")
        self._diagram = builder.Build()
        self._simulator = Simulator(self._diagram)
        self._context = self._simulator.get_mutable_context()
        self._station_context = self._station.GetMyMutableContextFromRoot(self._context)
        self._plant = self._station.plant
        self._plant_context = self._plant.GetMyMutableContextFromRoot(self._context)
        self._torque_port = self._station.GetInputPort("torque_commanded")
        # One fixed input value, overwritten in place each tick (no per-tick allocation).
        self._torque_value = self._torque_port.FixValue(self._station_context, np.zeros(NUM_JOINTS))
        self._measured_ports = [
            self._station.GetOutputPort(name) for name in ("position_measured", "torque_measured", "torque_external")
        ]
        self._simulator.Initialize()
        self._position_mode = c.client_command_mode == "position"
        self._joint_control = (
            JointPositionControl(self._plant, self._plant_context, self._h, c.position_bandwidth)
            if self._position_mode
            else None
        )

    def _measure(self):
        context = self._station_context
        return tuple(port.Eval(context).copy() for port in self._measured_ports)

    def _apply(self, torque) -> None:
        """The drives' commanded torque from now on (the fixed input value, overwritten in place)."""
        self._torque_value.GetMutableData().set_value(np.asarray(torque, dtype=float))
