"""Layer 2: the robot stations, each a Diagram with the same ports (``interface``).

- ``sim_station``: the simulated iiwa (a MultibodyPlant; ``friction``: its joint friction);
- ``lcm_station``, ``lcm_config``: Drake's iiwa driver over LCM;
- ``fri``: the KUKA Fast Robot Interface: the wire protocol and the client station.
"""
