"""KUKA Fast Robot Interface (FRI) for the iiwa: the wire protocol as KUKA's client SDK speaks it, and the station.

- ``codec``: the wire codecs (``fri1``, ``fri2.5``, ``fri2.7``), where every name of the messages
  and codecs is imported from; its parts ``messages`` (FRI messages as dataclasses, the enums),
  ``protobuf_codec`` (the field-by-field encoding and decoding) and ``framing`` (FRI 2.7's frame);
- ``fri_messages.proto`` / ``fri_messages_v2.proto``: this project's own schemas
  (generated ``*_pb2.py`` checked in);
- ``config``: ``FriConfig``, the settings of a scenario's ``robot: !Fri``;
- ``udp``, ``realtime``: the socket and the real-time settings of the loop;
- ``client``, ``receive``, ``checks``, ``reply``, ``records``: the client side of a session in Python
  (``client_base``: the ports, state and events both clients share);
- ``_core`` (compiled from ``src/fri_core/``), ``core``: the C++ core that owns the socket and answers
  every robot message on its own thread, with the reply-side safety; ``core_client``: the LeafSystem
  that exchanges snapshots with it (the station's default client);
- ``station``: ``FriStation``, the station LeafSystem on the client.

The robot-side simulator is ``drake_energy_ctrl.fri_sim`` (``drake-energy-ctrl fri-sim``).
"""


def _find_installed_core() -> None:
    """Let ``_core`` (the compiled core, built by ``pip install``) import from a source checkout too.

    ``python -m pytest`` in the repository root imports this source tree ahead of
    the installed package, and the compiled module exists only in the installed
    copy: add that copy's folder to this package's path.
    """
    import glob
    import os

    here = os.path.dirname(__file__)
    if glob.glob(os.path.join(here, "_core.*")):
        return
    from importlib import metadata

    # (every copy on the path: an old source build's metadata may come first)
    for distribution in metadata.distributions(name="drake-energy-ctrl"):
        for file in distribution.files or ():
            if file.parts[:3] == ("drake_energy_ctrl", "stations", "fri") and file.name.startswith("_core."):
                folder = os.path.dirname(str(file.locate()))
                if os.path.isdir(folder) and folder not in __path__:
                    __path__.append(folder)
                    return


_find_installed_core()
