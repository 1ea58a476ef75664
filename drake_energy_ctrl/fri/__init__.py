"""KUKA Fast Robot Interface (FRI) for the iiwa: the wire protocol as KUKA's client SDK speaks it.

- ``codec``: FRI messages as dataclasses, and the wire codecs (``fri1``, ``fri2.5``, ``fri2.7``).
- ``fri_messages.proto`` / ``fri_messages_v2.proto``: this project's own schemas
  (generated ``*_pb2.py`` checked in).
- ``config``: ``FriConfig``, the settings of a scenario's ``robot: !Fri``.
- ``simulator``: the robot-side simulator, ``drake-energy-ctrl fri-sim``.
- ``faults``: fault injection for the simulator.

The client station is ``drake_energy_ctrl.stations.fri_station``.
"""
