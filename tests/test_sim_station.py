"""Tests of the simulated iiwa station (real discrete plant and simulator, no mocks)."""

import numpy as np
import pytest

from pydrake.common.value import Value
from pydrake.multibody.math import SpatialForce
from pydrake.multibody.plant import ExternallyAppliedSpatialForce
from pydrake.multibody.tree import JacobianWrtVariable
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder

from drake_energy_ctrl.robot.model import JOINT_NAMES, make_controller_plant
from drake_energy_ctrl.stations.interface import STATION_INPUTS, STATION_OUTPUTS, check_station_ports
from drake_energy_ctrl.stations.sim_station import SimulatedIiwaStation, add_simulated_iiwa_station

Q1 = np.array([0.0, 0.5, 0.0, -1.2, 0.0, 0.8, 0.0])
EFFORT = np.array([176.0, 176.0, 110.0, 110.0, 110.0, 40.0, 40.0])
# -CalcGravityGeneralizedForces at Q1 (design parameter table), N m.
HOLDING_TORQUE_Q1 = -np.array([0.0, 32.821235, 0.157227, -14.889898, 0.3365, 0.285566, 0.0])


def _build(q0=None, time_step=1e-3):
    builder = DiagramBuilder()
    station = add_simulated_iiwa_station(builder, time_step=time_step, q0=q0)
    diagram = builder.Build()
    simulator = Simulator(diagram)
    root = simulator.get_mutable_context()
    context = station.GetMyMutableContextFromRoot(root)
    return station, simulator, context


def _out(station, context, name):
    return np.array(station.GetOutputPort(name).Eval(context), copy=True)


def test_ports():
    station, _, _ = _build()
    check_station_ports(station)
    inputs = {station.get_input_port(i).get_name() for i in range(station.num_input_ports())}
    outputs = {station.get_output_port(i).get_name() for i in range(station.num_output_ports())}
    assert inputs == set(STATION_INPUTS) | {"applied_spatial_force", "applied_generalized_force"}
    assert outputs == set(STATION_OUTPUTS) | {
        "torque_clipped",
        "state",
        "body_poses",
        "body_spatial_velocities",
        "query_object",
    }
    assert station.GetInputPort("applied_generalized_force").size() == 7
    assert station.GetOutputPort("torque_clipped").size() == 1
    assert station.GetOutputPort("state").size() == 14
    assert station.get_name() == "station"
    assert SimulatedIiwaStation.compensates_gravity is True
    assert station.plant.time_step() == 1e-3
    assert station.plant.num_positions(station.iiwa) == 7
    assert station.scene_graph is not None
    assert station.controller_plant is not station.plant
    assert station.controller_plant.time_step() == 0.0


def test_time_step_and_q0_are_used():
    station, _, context = _build(q0=Q1, time_step=5e-4)
    assert station.plant.time_step() == 5e-4
    np.testing.assert_array_equal(_out(station, context, "position_measured"), Q1)
    np.testing.assert_array_equal(_out(station, context, "state"), np.concatenate([Q1, np.zeros(7)]))


@pytest.mark.parametrize(
    "kwargs,match",
    [
        ({"time_step": 0.0}, "time_step"),
        ({"time_step": -1e-3}, "time_step"),
        ({"q0": np.zeros(6)}, "7 values"),
        ({"q0": [3.0, 0, 0, 0, 0, 0, 0]}, "joint limits"),
    ],
)
def test_invalid_arguments(kwargs, match):
    with pytest.raises(ValueError, match=match):
        SimulatedIiwaStation(**kwargs)


@pytest.mark.parametrize("q0", [np.zeros(7), Q1])
def test_holds_still_under_gravity_with_zero_command(q0):
    # The force inputs stay unconnected: the plant must treat them as zero.
    station, simulator, context = _build(q0=q0)
    assert not station.GetInputPort("applied_spatial_force").HasValue(context)
    assert not station.GetInputPort("applied_generalized_force").HasValue(context)
    station.GetInputPort("torque_commanded").FixValue(context, np.zeros(7))
    simulator.AdvanceTo(1.0)
    # Gravity compensation is computed on a model identical to the simulated
    # one, at the same state the discrete step uses, so it cancels gravity to
    # round-off. Uncompensated, J2 would fall ~0.1 rad in 0.1 s at Q1; 1e-9 rad
    # over 1 s leaves room only for round-off.
    np.testing.assert_allclose(_out(station, context, "position_measured"), q0, rtol=0, atol=1e-9)
    np.testing.assert_allclose(_out(station, context, "velocity_estimated"), 0.0, rtol=0, atol=1e-9)
    np.testing.assert_allclose(_out(station, context, "torque_external"), 0.0, atol=1e-9)
    assert _out(station, context, "torque_clipped")[0] == 0.0


def test_torque_measured_is_holding_torque_at_rest():
    station, simulator, context = _build(q0=Q1)
    station.GetInputPort("torque_commanded").FixValue(context, np.zeros(7))
    np.testing.assert_allclose(_out(station, context, "torque_measured"), HOLDING_TORQUE_Q1, atol=1e-4)
    controller_plant = make_controller_plant()
    plant_context = controller_plant.CreateDefaultContext()
    controller_plant.SetPositions(plant_context, Q1)
    tau_g = controller_plant.CalcGravityGeneralizedForces(plant_context)
    simulator.AdvanceTo(0.1)
    np.testing.assert_allclose(_out(station, context, "torque_measured"), -tau_g, atol=1e-9)
    # And it is what the plant applied over the last step.
    plant_context_sim = station.plant.GetMyContextFromRoot(simulator.get_context())
    np.testing.assert_allclose(
        station.plant.get_net_actuation_output_port(station.iiwa).Eval(plant_context_sim), -tau_g, atol=1e-9
    )


def test_command_adds_to_gravity_compensation():
    station, _, context = _build(q0=Q1)
    command = np.array([1.0, -2.0, 3.0, -4.0, 5.0, -6.0, 7.0])
    station.GetInputPort("torque_commanded").FixValue(context, command)
    np.testing.assert_allclose(_out(station, context, "torque_measured"), command + HOLDING_TORQUE_Q1, atol=1e-4)
    assert _out(station, context, "torque_clipped")[0] == 0.0


def test_large_command_is_clamped_to_effort_limits():
    station, simulator, context = _build(q0=Q1)
    command = 1000.0 * np.array([1, -1, 1, -1, 1, -1, 1], dtype=float)
    station.GetInputPort("torque_commanded").FixValue(context, command)
    measured = _out(station, context, "torque_measured")
    np.testing.assert_array_equal(measured, np.sign(command) * EFFORT)
    assert _out(station, context, "torque_clipped")[0] == 1.0
    np.testing.assert_array_equal(station.effort_limits, EFFORT)
    # The simulated plant applies exactly the clamped torque.
    simulator.AdvanceTo(station.plant.time_step())
    plant_context = station.plant.GetMyContextFromRoot(simulator.get_context())
    applied = station.plant.get_net_actuation_output_port(station.iiwa).Eval(plant_context)
    np.testing.assert_allclose(applied, np.sign(command) * EFFORT, rtol=0, atol=1e-12)
    assert np.all(np.abs(_out(station, context, "torque_measured")) <= EFFORT)


def test_clamp_acts_on_total_torque_including_gravity():
    # At Q1 joint 2 holds 32.8 N m of gravity: a command of -150 N m gives a
    # total of -182.8 N m (beyond 176, clamped), +150 N m gives 117.2 (not).
    station, _, context = _build(q0=Q1)
    j2 = JOINT_NAMES.index("iiwa_joint_2")
    command = np.zeros(7)
    command[j2] = -150.0
    station.GetInputPort("torque_commanded").FixValue(context, command)
    assert _out(station, context, "torque_measured")[j2] == -176.0
    assert _out(station, context, "torque_clipped")[0] == 1.0
    command[j2] = 150.0
    station.GetInputPort("torque_commanded").FixValue(context, command)
    assert _out(station, context, "torque_measured")[j2] == pytest.approx(150.0 + HOLDING_TORQUE_Q1[j2], abs=1e-4)
    assert _out(station, context, "torque_clipped")[0] == 0.0


@pytest.mark.parametrize("joint", range(7))
@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_generalized_force_accelerates_joint_in_its_sense(joint, sign):
    station, simulator, context = _build(q0=Q1)
    station.GetInputPort("torque_commanded").FixValue(context, np.zeros(7))
    tau = np.zeros(7)
    tau[joint] = sign * 2.0  # N m
    station.GetInputPort("applied_generalized_force").FixValue(context, tau)
    np.testing.assert_allclose(_out(station, context, "torque_external"), tau, atol=1e-12)
    simulator.AdvanceTo(0.05)
    v = _out(station, context, "velocity_estimated")
    dq = _out(station, context, "position_measured") - Q1
    assert sign * v[joint] > 0.0
    assert sign * dq[joint] > 0.0
    # First step against the rigid-body prediction dv = M^-1 tau h.
    controller_plant = station.controller_plant
    plant_context = controller_plant.CreateDefaultContext()
    controller_plant.SetPositions(plant_context, Q1)
    M = controller_plant.CalcMassMatrix(plant_context)
    _, simulator1, context1 = _build(q0=Q1)
    station1 = simulator1.get_system().GetSubsystemByName("station")
    station1.GetInputPort("torque_commanded").FixValue(context1, np.zeros(7))
    station1.GetInputPort("applied_generalized_force").FixValue(context1, tau)
    simulator1.AdvanceTo(1e-3)
    np.testing.assert_allclose(
        _out(station1, context1, "velocity_estimated"), np.linalg.solve(M, tau) * 1e-3, rtol=1e-6, atol=1e-12
    )


@pytest.mark.parametrize("q0", [np.zeros(7), Q1])
def test_spatial_force_on_link7_moves_it_along_the_force(q0):
    station, simulator, context = _build(q0=q0)
    plant = station.plant
    link7 = plant.GetBodyByName("iiwa_link_7", station.iiwa)
    station.GetInputPort("torque_commanded").FixValue(context, np.zeros(7))
    force = ExternallyAppliedSpatialForce()
    force.body_index = link7.index()
    force.p_BoBq_B = np.zeros(3)
    f_W = np.array([10.0, 5.0, 0.0])  # N, at the link_7 origin
    force.F_Bq_W = SpatialForce(tau=np.zeros(3), f=f_W)
    station.GetInputPort("applied_spatial_force").FixValue(context, Value([force]))

    plant_context = plant.GetMyContextFromRoot(simulator.get_context())
    p_W7_start = link7.EvalPoseInWorld(plant_context).translation().copy()
    # torque_external = J^T F for the applied force.
    J = plant.CalcJacobianTranslationalVelocity(
        plant_context,
        JacobianWrtVariable.kV,
        link7.body_frame(),
        np.zeros(3),
        plant.world_frame(),
        plant.world_frame(),
    )
    np.testing.assert_allclose(_out(station, context, "torque_external"), J.T @ f_W, atol=1e-12)

    simulator.AdvanceTo(0.05)
    plant_context = plant.GetMyContextFromRoot(simulator.get_context())
    d = link7.EvalPoseInWorld(plant_context).translation() - p_W7_start
    assert np.linalg.norm(d) > 1e-5
    # Moves along the force: positive work, and mostly in its direction.
    cosine = d @ f_W / (np.linalg.norm(d) * np.linalg.norm(f_W))
    assert cosine > 0.5
    assert _out(station, context, "torque_clipped")[0] == 0.0


def test_body_poses_and_query_object_outputs():
    station, _, context = _build(q0=Q1)
    station.GetInputPort("torque_commanded").FixValue(context, np.zeros(7))
    plant = station.plant
    poses = station.GetOutputPort("body_poses").Eval(context)
    link7 = plant.GetBodyByName("iiwa_link_7")
    np.testing.assert_allclose(poses[link7.index()].translation(), [0.635878, 0.0, 0.575129], atol=5e-7)
    velocities = station.GetOutputPort("body_spatial_velocities").Eval(context)
    np.testing.assert_allclose(velocities[link7.index()].get_coeffs(), 0.0)
    query = station.GetOutputPort("query_object").Eval(context)
    assert query.ComputePointPairPenetration() == []
