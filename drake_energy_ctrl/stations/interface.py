"""The one set of ports every robot station exports.

A *station* is the robot as the controller sees it: the simulated iiwa
(``stations.sim_station``), a real iiwa over FRI (``stations.fri_station``) or
a robot behind Drake's LCM driver (``stations.lcm_station``).  All of them are
Diagrams that export the ports named here, so the controller diagram is wired
the same way whichever station it drives.

The contract has two halves, and a station must meet both:

- the five ports below, by name and size (``check_station_ports``);
- the gravity decision, declared: ``compensates_gravity`` is ``True`` when the
  station adds gravity compensation itself (a KUKA in FRI torque mode, Drake's
  LCM iiwa driver, the simulated station's drives, or a user's plant with
  Drake's ``InverseDynamics(kGravityCompensation)`` added to the command) and
  ``False`` when the controller must add it.  There is no default: a station
  that does not say is refused (``check_station``), since guessing either way
  is unsafe (guessed False on a station that compensates: gravity twice, the
  arm falls; guessed True on one that does not: no gravity, the arm falls).

The shipped stations declare it as a class attribute (all three compensate
gravity, as the real robot does).  A station built as a plain ``Diagram`` (a
``DiagramBuilder().Build()``) declares it with ``declare_station``::

    station = declare_station(builder.AddSystem(my_diagram), compensates_gravity=True)

which checks the ports too.  ``Station`` is the same contract as a
``typing.Protocol`` for type checkers.

Input ports
    ``torque_commanded`` (7): joint torque command of eq. (2) without gravity, N m.

Output ports
    ``position_measured`` (7): joint positions, rad.
    ``velocity_estimated`` (7): joint velocities, rad/s.
    ``torque_measured`` (7): joint torques applied by the drives (command plus
    the robot's gravity compensation, after clamping), N m.
    ``torque_external`` (7): estimated external joint torques, N m.
"""

from typing import Protocol, runtime_checkable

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


#: The attribute by which a station declares its gravity decision.
GRAVITY_DECLARATION = "compensates_gravity"


class StationContractError(ValueError):
    """A station does not meet the station contract; the message is one line saying what to declare or export."""


def _port_list() -> str:
    return ", ".join([f"input {n}" for n in STATION_INPUTS] + [f"output {n}" for n in STATION_OUTPUTS])


def check_station_ports(station):
    """Raise ``StationContractError`` (a ValueError) unless ``station`` exports the station ports with the right sizes."""
    for name, size in STATION_INPUTS.items():
        if not station.HasInputPort(name):
            raise StationContractError(
                f"station {_name(station)!r} has no input port {name!r} (a station exports {_port_list()})"
            )
        if station.GetInputPort(name).size() != size:
            raise StationContractError(
                f"station {_name(station)!r}: input {name!r} must have size {size}, "
                f"got {station.GetInputPort(name).size()}"
            )
    for name, size in STATION_OUTPUTS.items():
        if not station.HasOutputPort(name):
            raise StationContractError(
                f"station {_name(station)!r} has no output port {name!r} (a station exports {_port_list()})"
            )
        if station.GetOutputPort(name).size() != size:
            raise StationContractError(
                f"station {_name(station)!r}: output {name!r} must have size {size}, "
                f"got {station.GetOutputPort(name).size()}"
            )


@runtime_checkable
class Station(Protocol):
    """The station contract as a type: a Drake ``System`` with the five ports and the gravity decision.

    ``compensates_gravity``: True when the station adds gravity compensation to
    ``torque_commanded`` itself, False when the controller must add it.
    """

    compensates_gravity: bool

    def HasInputPort(self, name: str) -> bool: ...

    def HasOutputPort(self, name: str) -> bool: ...

    def GetInputPort(self, name: str): ...

    def GetOutputPort(self, name: str): ...


def _name(station) -> str:
    try:
        return station.get_name()
    except Exception:  # noqa: BLE001 - only used to word a message
        return type(station).__name__


def gravity_decision(station) -> bool:
    """The station's declared ``compensates_gravity`` (a bool), or ``StationContractError`` saying how to declare it."""
    value = getattr(station, GRAVITY_DECLARATION, None)
    if value is None:
        raise StationContractError(
            f"station {_name(station)!r} does not declare whether it compensates gravity: set "
            f"{GRAVITY_DECLARATION} = True (it adds gravity compensation itself, e.g. Drake's "
            f"InverseDynamics(kGravityCompensation) on the command) or False (the controller adds it), "
            f"e.g. with stations.interface.declare_station(station, compensates_gravity=...)"
        )
    if not isinstance(value, bool):
        raise StationContractError(
            f"station {_name(station)!r}: {GRAVITY_DECLARATION} must be True or False, got {value!r}"
        )
    return value


def check_station(station) -> bool:
    """Check both halves of the contract (ports, gravity decision); return ``compensates_gravity``.

    Raises ``StationContractError`` (a ``ValueError``) with one line.
    """
    check_station_ports(station)
    return gravity_decision(station)


def declare_station(station, *, compensates_gravity: bool):
    """Declare a station's gravity decision (``compensates_gravity``) after checking its ports; return the station.

    For a station that is a plain Drake ``Diagram`` or ``LeafSystem`` instance;
    a class of one's own may set the class attribute instead.
    """
    if not isinstance(compensates_gravity, bool):
        raise StationContractError(f"compensates_gravity: must be True or False, got {compensates_gravity!r}")
    check_station_ports(station)
    setattr(station, GRAVITY_DECLARATION, compensates_gravity)
    return station
