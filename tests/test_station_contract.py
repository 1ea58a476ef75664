"""The station contract cannot be half-met: a station that exports the five ports but does not declare
whether it compensates gravity is refused at build, and a declared one (either way) holds q0 as the shipped one.

The user station is a plain MultibodyPlant with Drake's InverseDynamics(kGravityCompensation) and an Adder
on the command (``tests/user_stations.py``).  Before the contract, the builder guessed "does not compensate"
for it and added gravity a second time: the arm fell 0.052 rad in 0.3 s.
"""

import numpy as np
import pytest

from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder

from drake_energy_ctrl.config import loads_scenario
from drake_energy_ctrl.stations.interface import Station, StationContractError, declare_station
from drake_energy_ctrl.wiring.builder import add_energy_controller, build_diagram

from user_stations import add_user_station

Q0 = [0.0, -0.15, 0.0, -1.7, 0.0, 0.35, 0.0]
HOLD = f"name: hold\nduration: 0.3\nq0: {Q0}\nrobot: !Sim {{friction: !NoFriction {{}}}}\n"


def _drift(diagram, station, duration=0.3) -> float:
    """Largest |q - q0| (rad) at the end of a ``duration`` s run from rest at q0."""
    sim = Simulator(diagram)
    sim.AdvanceTo(duration)
    q = station.GetOutputPort("position_measured").Eval(station.GetMyContextFromRoot(sim.get_context()))
    return float(np.max(np.abs(q - np.asarray(Q0))))


@pytest.fixture(scope="module")
def scenario():
    return loads_scenario(HOLD)


@pytest.fixture(scope="module")
def shipped_drift(scenario):
    built = build_diagram(scenario, log=False)
    return _drift(built.diagram, built.station)


@pytest.mark.parametrize("gravity", [True, False])
def test_an_undeclared_station_is_refused_with_one_line(scenario, gravity):
    builder = DiagramBuilder()
    station = add_user_station(builder, Q0, gravity=gravity)
    assert not isinstance(station, Station)
    with pytest.raises(StationContractError, match="does not declare whether it compensates gravity") as info:
        add_energy_controller(builder, scenario, station=station, log=False)
    assert "\n" not in str(info.value)
    assert "'user_station'" in str(info.value) and "compensates_gravity" in str(info.value)


def test_a_declaration_must_be_a_bool(scenario):
    builder = DiagramBuilder()
    station = add_user_station(builder, Q0, gravity=True)
    station.compensates_gravity = "yes"
    with pytest.raises(StationContractError, match="must be True or False, got 'yes'"):
        add_energy_controller(builder, scenario, station=station, log=False)
    with pytest.raises(StationContractError, match="must be True or False"):
        declare_station(station, compensates_gravity=1)


def test_a_station_missing_a_port_is_refused_before_its_declaration(scenario):
    from pydrake.systems.primitives import PassThrough

    builder = DiagramBuilder()
    lone = builder.AddSystem(PassThrough(7))
    lone.set_name("lone")
    with pytest.raises(StationContractError, match="'lone' has no input port 'torque_commanded'"):
        declare_station(lone, compensates_gravity=True)


@pytest.mark.parametrize("gravity", [True, False])
def test_a_declared_user_station_holds_q0_like_the_shipped_one(scenario, shipped_drift, gravity):
    """Declared True (it adds gravity itself) or False (the controller adds it): the arm holds q0."""
    builder = DiagramBuilder()
    station = declare_station(add_user_station(builder, Q0, gravity=gravity), compensates_gravity=gravity)
    assert isinstance(station, Station)
    parts = add_energy_controller(builder, scenario, station=station, log=False)
    assert parts.controller.systems["sum"].HasInputPort("tau_gravity") is (not gravity)
    drift = _drift(builder.Build(), station)
    assert shipped_drift < 1e-6
    assert drift == pytest.approx(shipped_drift, abs=1e-6)


def test_a_false_declaration_on_a_compensating_station_is_the_double_gravity_the_contract_prevents(scenario):
    """The figure the contract is for: gravity added twice makes the arm fall (> 0.01 rad in 0.3 s)."""
    builder = DiagramBuilder()
    station = declare_station(add_user_station(builder, Q0, gravity=True), compensates_gravity=False)
    add_energy_controller(builder, scenario, station=station, log=False)
    assert _drift(builder.Build(), station) > 0.01


def test_the_shipped_stations_declare_the_contract():
    from drake_energy_ctrl.stations.fri.station import FriStation
    from drake_energy_ctrl.stations.lcm_station import LcmStation
    from drake_energy_ctrl.stations.sim_station import SimulatedIiwaStation

    for cls in (SimulatedIiwaStation, FriStation, LcmStation):
        assert cls.compensates_gravity is True, cls
