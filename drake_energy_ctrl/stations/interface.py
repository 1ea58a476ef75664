"""The one set of ports every robot station exports.

A *station* is the robot as the controller sees it: the simulated iiwa
(``stations.sim_station``), a real iiwa over FRI (``stations.fri_station``) or
a robot behind Drake's LCM driver (``stations.lcm_station``).  All of them are
Diagrams that export the ports named here, so the controller diagram is wired
the same way whichever station it drives.

All of them behave like a KUKA in FRI torque mode: the robot adds gravity
compensation itself and clamps the total motor torque to the effort limits, so
the controller must never add gravity.  Each station says so in its
``compensates_gravity`` attribute.

Input ports
    ``torque_commanded`` (7): joint torque command of eq. (2) without gravity, N m.

Output ports
    ``position_measured`` (7): joint positions, rad.
    ``velocity_estimated`` (7): joint velocities, rad/s.
    ``torque_measured`` (7): joint torques applied by the drives (command plus
    the robot's gravity compensation, after clamping), N m.
    ``torque_external`` (7): estimated external joint torques, N m.
"""

TORQUE_COMMANDED = "torque_commanded"
POSITION_MEASURED = "position_measured"
VELOCITY_ESTIMATED = "velocity_estimated"
TORQUE_MEASURED = "torque_measured"
TORQUE_EXTERNAL = "torque_external"

#: Ports every station must export, with their sizes.
STATION_INPUTS = {TORQUE_COMMANDED: 7}
STATION_OUTPUTS = {
    POSITION_MEASURED: 7,
    VELOCITY_ESTIMATED: 7,
    TORQUE_MEASURED: 7,
    TORQUE_EXTERNAL: 7,
}


def check_station_ports(station):
    """Raise ValueError unless ``station`` exports the station ports with the right sizes."""
    for name, size in STATION_INPUTS.items():
        if not station.HasInputPort(name):
            raise ValueError(f"station {station.get_name()!r} has no input port {name!r}")
        if station.GetInputPort(name).size() != size:
            raise ValueError(f"station input {name!r} must have size {size}")
    for name, size in STATION_OUTPUTS.items():
        if not station.HasOutputPort(name):
            raise ValueError(f"station {station.get_name()!r} has no output port {name!r}")
        if station.GetOutputPort(name).size() != size:
            raise ValueError(f"station output {name!r} must have size {size}")
