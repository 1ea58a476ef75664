"""fri-sim: a robot-side FRI simulator that plays the KUKA controller for an FRI client.

An application on top of the wire protocol of :mod:`drake_energy_ctrl.stations.fri` and
the simulated station: ``robot.FriRobotSimulator`` (the session; its plant
``arm``, its side of the link ``link``, the connection quality ``quality``),
``faults`` (lost, late, reordered, duplicated and malformed datagrams,
disconnects) and ``cli`` (the ``fri-sim`` command).
"""
