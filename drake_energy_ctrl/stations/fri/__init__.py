"""KUKA Fast Robot Interface (FRI) for the iiwa: the wire protocol as KUKA's client SDK speaks it, and the station.

- ``codec``: FRI messages as dataclasses, and the wire codecs (``fri1``, ``fri2.5``, ``fri2.7``);
- ``fri_messages.proto`` / ``fri_messages_v2.proto``: this project's own schemas
  (generated ``*_pb2.py`` checked in);
- ``config``: ``FriConfig``, the settings of a scenario's ``robot: !Fri``;
- ``udp``, ``realtime``: the socket and the real-time settings of the loop;
- ``client``, ``reply``, ``records``, ``checks``: the client side of a session;
- ``station``: ``FriStation``, the station LeafSystem on the client.

The robot-side simulator is ``drake_energy_ctrl.fri_sim`` (``drake-energy-ctrl fri-sim``).
"""
