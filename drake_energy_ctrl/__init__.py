"""Energy-aware impedance control with virtual walls and joint-limit avoidance.

A Drake implementation of "An Energy-based Approach for the Integration of
Collaborative Redundant Robots in Restricted Work Environments" for the KUKA
LBR iiwa 7 R800.  The folders are the layers, each importing only those below it:

0. ``common``, ``kernels``: value checks; the compiled per-tick numerics;
1. ``robot``, ``constraints``: the iiwa model and kinematics; walls and shapes;
2. ``control``, ``stations``, ``people``: eq. (2), one LeafSystem per term; the
   robot stations (simulated plant, FRI, LCM); simulated hands and pushes;
3. ``viz``, ``config``: Meshcat; the scenario schema and its registries;
4. ``wiring``: a scenario's run model and diagram, its loggers;
5. ``analysis``: the paper's claims as measured, the figures;
6. ``studies``, ``fri_sim``: jobs made of runs; the robot-side FRI simulator;
7. ``cli``: the ``drake-energy-ctrl`` command.
"""

from drake_energy_ctrl import _moved

__version__ = "0.2.0"

_moved.install()
