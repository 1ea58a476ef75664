"""Energy-aware impedance control with virtual walls and joint-limit avoidance.

A Drake implementation of "An Energy-based Approach for the Integration of
Collaborative Redundant Robots in Restricted Work Environments" for the KUKA
LBR iiwa 7 R800.  Each torque term of the paper's eq. (2) is one LeafSystem in
``drake_energy_ctrl.terms``; ``drake_energy_ctrl.builder`` wires them to a robot
station (simulated plant, FRI or LCM) from a scenario file.
"""

__version__ = "0.1.0"
