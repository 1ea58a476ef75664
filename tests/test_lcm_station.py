"""LCM station against Drake's own simulated iiwa LCM driver, in one process over memq://.

The robot side is the project's iiwa in a discrete MultibodyPlant driven by
``pydrake.manipulation.BuildIiwaControl`` with ``control_mode: torque_only``
(Drake's SimIiwaDriver: it subscribes IIWA_COMMAND, adds gravity compensation,
publishes IIWA_STATUS), sharing one ``DrakeLcm("memq://")`` with the station.
"""

import threading
import time

import numpy as np
import pytest

from pydrake.lcm import DrakeLcm
from pydrake.manipulation import BuildIiwaControl, IiwaDriver, kIiwaLcmStatusPeriod
from pydrake.multibody.plant import AddMultibodyPlant, MultibodyPlantConfig
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.lcm import LcmInterfaceSystem
from pydrake.systems.primitives import ConstantVectorSource

from drake.lcmt_iiwa_status import lcmt_iiwa_status

from drake_energy_ctrl.robot.model import add_iiwa, make_controller_plant
from drake_energy_ctrl.stations.interface import check_station_ports
from drake_energy_ctrl.stations.lcm_station import LcmConfig, LcmStation, add_lcm_station

Q0 = np.array([0.0, 0.5, 0.0, -1.0, 0.0, 1.0, 0.0])
H = 0.001


def build_with_simulated_driver(torque):
    builder = DiagramBuilder()
    lcm = DrakeLcm("memq://")
    builder.AddNamedSystem("lcm", LcmInterfaceSystem(lcm))  # pumps the shared bus
    plant, _ = AddMultibodyPlant(MultibodyPlantConfig(time_step=H), builder)
    iiwa = add_iiwa(plant)
    plant.Finalize()
    plant.SetDefaultPositions(iiwa, Q0)
    controller_plant = make_controller_plant()
    BuildIiwaControl(builder, lcm, plant, iiwa,
                     IiwaDriver(control_mode="torque_only", lcm_status_period=H), controller_plant)
    station = add_lcm_station(builder, LcmConfig(url="memq://", period=H), lcm=lcm)
    source = builder.AddSystem(ConstantVectorSource(np.asarray(torque, dtype=float)))
    builder.Connect(source.get_output_port(), station.GetInputPort("torque_commanded"))
    diagram = builder.Build()
    return diagram, station, plant, controller_plant, lcm


def station_outputs(station, simulator):
    context = station.GetMyContextFromRoot(simulator.get_context())
    return {station.get_output_port(i).get_name(): station.get_output_port(i).Eval(context).copy()
            for i in range(station.num_output_ports())}


def test_ports_and_gravity_flag():
    diagram, station, *_ = build_with_simulated_driver(np.zeros(7))
    check_station_ports(station)
    assert station.compensates_gravity is True
    assert station.paced is False  # shared LCM: the diagram's LcmInterfaceSystem pumps it
    assert isinstance(station, LcmStation)
    with pytest.raises(ValueError, match="period"):
        LcmStation(LcmConfig(period=0.0))


def test_zero_torque_holds_the_arm_against_gravity():
    diagram, station, plant, _, _ = build_with_simulated_driver(np.zeros(7))
    simulator = Simulator(diagram)
    simulator.AdvanceTo(0.3)
    out = station_outputs(station, simulator)
    # The driver side compensates gravity: with no command the arm stays put.
    np.testing.assert_allclose(out["position_measured"], Q0, atol=1e-4)
    np.testing.assert_allclose(out["velocity_estimated"], np.zeros(7), atol=1e-3)
    # The measured torque is the holding torque, in Drake's sign convention
    # (the station undoes the iiwa's negation): what the simulated station reports.
    from drake_energy_ctrl.stations.sim_station import add_simulated_iiwa_station

    builder = DiagramBuilder()
    sim_station = add_simulated_iiwa_station(builder, q0=Q0, time_step=H)
    sim_station.GetInputPort("torque_commanded").FixValue(
        sim_station.GetMyMutableContextFromRoot(context := builder.Build().CreateDefaultContext()), np.zeros(7))
    holding = sim_station.GetOutputPort("torque_measured").Eval(sim_station.GetMyContextFromRoot(context))
    assert np.linalg.norm(holding) > 1.0
    np.testing.assert_allclose(out["torque_measured"], holding, atol=1e-3 * np.linalg.norm(holding))
    np.testing.assert_allclose(out["torque_commanded_measured"], holding, atol=1e-3 * np.linalg.norm(holding))
    np.testing.assert_allclose(out["torque_external"], np.zeros(7), atol=1e-6)


def test_constant_torque_moves_the_arm_as_the_simulated_station():
    from drake_energy_ctrl.stations.sim_station import add_simulated_iiwa_station

    tau = np.array([0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.5])
    duration = 0.5
    diagram, station, plant, _, _ = build_with_simulated_driver(tau)
    simulator = Simulator(diagram)
    simulator.AdvanceTo(duration)
    out = station_outputs(station, simulator)
    assert out["torque_commanded_measured"][6] == pytest.approx(tau[6], abs=1e-9)  # our command (+ gravity 0)
    # BuildIiwaControl publishes the status every kIiwaLcmStatusPeriod (5 ms) here.
    assert duration - kIiwaLcmStatusPeriod - H <= out["time_measured"][0] <= duration

    builder = DiagramBuilder()
    sim_station = add_simulated_iiwa_station(builder, q0=Q0, time_step=H)
    source = builder.AddSystem(ConstantVectorSource(tau))
    builder.Connect(source.get_output_port(), sim_station.GetInputPort("torque_commanded"))
    reference = Simulator(builder.Build())
    reference.AdvanceTo(duration)
    q_ref = sim_station.GetOutputPort("position_measured").Eval(
        sim_station.GetMyContextFromRoot(reference.get_context()))
    moved = abs(q_ref[6] - Q0[6])
    assert moved > 0.01
    # LCM adds latency (the status comes every 5 ms, the command waits for the
    # next publish), which delays the start by a few ms: a few % of the motion.
    np.testing.assert_allclose(out["position_measured"], q_ref, atol=1e-4 + 0.05 * moved)


def test_paced_station_follows_the_driver_messages():
    """Own LCM: blocks per period on the status messages of a 'driver' thread."""
    config = LcmConfig(url="memq://", period=H)
    builder = DiagramBuilder()
    station = add_lcm_station(builder, config)
    assert station.paced is True
    source = builder.AddSystem(ConstantVectorSource(np.zeros(7)))
    builder.Connect(source.get_output_port(), station.GetInputPort("torque_commanded"))
    diagram = builder.Build()
    commands = []
    station.lcm.Subscribe(channel="IIWA_COMMAND", handler=commands.append)
    stop = threading.Event()
    published = []

    def driver():
        # Like the real driver, answer-paced: status k + 1 only once the station has sent
        # its command to status k (or after 5 s), so machine load cannot make the station
        # see two statuses at once (it would take the newest) and the test is not timing-dependent.
        k = 0
        while not stop.is_set() and k < 400:
            deadline = time.monotonic() + 5.0
            while k > 0 and len(commands) < k and not stop.is_set() and time.monotonic() < deadline:
                time.sleep(1e-4)
            k += 1
            m = lcmt_iiwa_status()
            m.utime, m.num_joints = k * 1000, 7
            m.joint_position_measured = [0.01 * k] * 7
            for field in ("joint_velocity_estimated", "joint_position_commanded", "joint_position_ipo",
                          "joint_torque_measured", "joint_torque_commanded", "joint_torque_external"):
                setattr(m, field, [0.0] * 7)
            station.lcm.Publish("IIWA_STATUS", m.encode())
            published.append(k)

    thread = threading.Thread(target=driver, daemon=True)
    thread.start()
    try:
        simulator = Simulator(diagram)
        simulator.Initialize()
        first = station_outputs(station, simulator)
        simulator.AdvanceTo(0.1)
        out = station_outputs(station, simulator)
    finally:
        stop.set()
        thread.join(timeout=5)
    # The first message is there at t = 0 (no zero outputs), then at least one
    # new one per period (the newest, if two came at once).
    assert first["position_measured"][0] == pytest.approx(0.01)
    k = round(out["position_measured"][0] / 0.01)
    assert 101 <= k <= published[-1]
    assert len(commands) >= 90


def test_paced_station_without_driver_times_out_without_raising(caplog):
    config = LcmConfig(url="memq://", period=H)
    builder = DiagramBuilder()
    station = builder.AddSystem(LcmStation(config, receive_timeout=0.01, startup_timeout=0.05))
    source = builder.AddSystem(ConstantVectorSource(np.zeros(7)))
    builder.Connect(source.get_output_port(), station.GetInputPort("torque_commanded"))
    simulator = Simulator(builder.Build())
    t0 = time.perf_counter()
    simulator.AdvanceTo(5 * H)
    assert time.perf_counter() - t0 < 2.0
    out = station_outputs(station, simulator)
    np.testing.assert_array_equal(out["position_measured"], np.zeros(7))
    assert "no status message" in caplog.text
