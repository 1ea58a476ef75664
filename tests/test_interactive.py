"""--interactive: slider values reach the controller through its scale inputs, ramped and clamped.

The real controller diagram on the real iiwa model and real Meshcat sliders
(on localhost); time is simulated time only.
"""

from __future__ import annotations

import functools
from pathlib import Path

import numpy as np
import pytest

from pydrake.math import RigidTransform
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantValueSource, ConstantVectorSource
from pydrake.common.value import AbstractValue

from drake_energy_ctrl.wiring.builder import build_diagram
from drake_energy_ctrl.constraints import WallSet
from drake_energy_ctrl.constraints.plane import PlaneWall
from drake_energy_ctrl.control.controller import ControllerParameters, EnergyAwareController
from drake_energy_ctrl.robot.kinematics import RobotKinematics
from drake_energy_ctrl.wiring.logs import collect_log
from drake_energy_ctrl.robot.model import LINK_NAMES, make_controller_plant
from drake_energy_ctrl.config import load_scenario
from drake_energy_ctrl.control.terms.damping_injector import damping_scale
from drake_energy_ctrl.control.terms.wall_fields import MIN_STIFFNESS_SCALE
from drake_energy_ctrl.viz import make_meshcat
from drake_energy_ctrl.viz.interactive import (RAMP_TIME, SAMPLE_PERIOD, InteractiveSetpoints, MeshcatSliderSource,
                                               changes, sliders_for)

SCENARIO1 = Path(__file__).resolve().parents[1] / "diagrams" / "scenario1_multi_wall.yaml"
Q = np.array([0.0, -0.15, 0.0, -1.7, 0.0, 0.35, 0.0])
E_MAX, P_MAX = 2.0, 0.5


@pytest.fixture(scope="module")
def meshcat():
    return make_meshcat()


@pytest.fixture(scope="module")
def plant():
    return make_controller_plant()


def _X_WE(plant, q):
    return RobotKinematics(plant, LINK_NAMES, LINK_NAMES[-1]).compute(q, np.zeros(7)).X_WE


def _far_target(plant, offset=(0.0, 0.0, -0.3)):
    """The start pose moved by 0.3 m: U = 1/2 0.09 * 2000 = 90 J, far above E_max, so E_total = E_max."""
    X = _X_WE(plant, Q)
    return RigidTransform(X.rotation(), X.translation() + np.asarray(offset))


def _controller_diagram(plant, params, X_WD, *, setpoints=None, fixed=None, v=None):
    """Controller at the fixed state (Q, v) and target X_WD, its scale inputs from ``setpoints`` or ``fixed``."""
    b = DiagramBuilder()
    controller = b.AddSystem(EnergyAwareController(plant, params))
    b.Connect(b.AddSystem(ConstantVectorSource(Q)).get_output_port(), controller.GetInputPort("position"))
    b.Connect(b.AddSystem(ConstantVectorSource(np.zeros(7) if v is None else v)).get_output_port(),
              controller.GetInputPort("velocity"))
    b.Connect(b.AddSystem(ConstantValueSource(AbstractValue.Make(X_WD))).get_output_port(),
              controller.GetInputPort("X_WD"))
    if setpoints is not None:
        setpoints = b.AddSystem(setpoints)
        for name in ("Kt_scale", "E_max_scale", "P_max_scale", "stiffness_scale"):
            b.Connect(setpoints.GetOutputPort(name), controller.GetInputPort(name))
    for name, value in (fixed or {}).items():
        b.Connect(b.AddSystem(ConstantVectorSource([value])).get_output_port(), controller.GetInputPort(name))
    diagram = b.Build()
    return diagram, controller


def _eval(diagram, controller, context, port):
    return controller.GetOutputPort(port).Eval(controller.GetMyContextFromRoot(context))


def test_an_E_max_slider_change_ramps_over_the_stated_time(meshcat, plant):
    setpoints = InteractiveSetpoints(meshcat, E_MAX, P_MAX)
    diagram, controller = _controller_diagram(plant, ControllerParameters(E_max=E_MAX, P_max=P_MAX),
                                              _far_target(plant), setpoints=setpoints)
    sim = Simulator(diagram)
    sim.AdvanceTo(0.5)
    ctx = sim.get_context()
    assert _eval(diagram, controller, ctx, "E_total")[0] == pytest.approx(E_MAX, abs=1e-12)  # saturated at E_max
    meshcat.SetSliderValue("E_max [J]", 1.0)  # read at the next sample, t = 0.5
    seen = []
    for t in (0.75, 1.0, 1.25, 0.5 + RAMP_TIME, 2.0):
        sim.AdvanceTo(t)
        seen.append(_eval(diagram, controller, ctx, "E_total")[0])
    expected = [E_MAX - (E_MAX - 1.0) * min(1.0, (t - 0.5) / RAMP_TIME) for t in (0.75, 1.0, 1.25, 1.5, 2.0)]
    np.testing.assert_allclose(seen, expected, atol=1e-9)
    meshcat.SetSliderValue("E_max [J]", E_MAX)


def test_a_request_above_the_scenarios_E_max_is_clamped_at_it(meshcat, plant):
    # A source that asks for 5 J (more than the slider's range allows) and 3 x the gains.
    requested = ConstantVectorSource([3.0, 5.0, 10.0, 3.0])
    setpoints = InteractiveSetpoints(meshcat, E_MAX, P_MAX, requested=requested)
    diagram, controller = _controller_diagram(plant, ControllerParameters(E_max=E_MAX, P_max=P_MAX),
                                              _far_target(plant), setpoints=setpoints)
    sim = Simulator(diagram)
    for t in (0.1, 0.6, 1.5):
        sim.AdvanceTo(t)
        assert _eval(diagram, controller, sim.get_context(), "E_total")[0] == pytest.approx(E_MAX, abs=1e-12)
    ramp_ctx = setpoints.ramp.GetMyContextFromRoot(sim.get_context())
    np.testing.assert_array_equal(setpoints.ramp.GetOutputPort("target").Eval(ramp_ctx), [1.0, E_MAX, P_MAX, 1.0])
    # The slider itself cannot be set beyond its range either.
    MeshcatSliderSource(meshcat, sliders_for(E_MAX, P_MAX))
    meshcat.SetSliderValue("E_max [J]", 5.0)
    assert meshcat.GetSliderValue("E_max [J]") <= E_MAX


@pytest.mark.parametrize("scale, expected", [(1.0, E_MAX), (0.25, 0.5), (3.0, E_MAX), (float("nan"), 0.0)])
def test_the_energy_scaler_clamps_its_E_max_input_itself(plant, scale, expected):
    diagram, controller = _controller_diagram(plant, ControllerParameters(E_max=E_MAX), _far_target(plant),
                                              fixed={"E_max_scale": scale})
    ctx = diagram.CreateDefaultContext()
    assert _eval(diagram, controller, ctx, "E_total")[0] == pytest.approx(expected, abs=1e-12)


def test_unconnected_scale_inputs_give_exactly_the_scenarios_values(plant):
    X = _far_target(plant, (0.02, -0.01, 0.03))
    walls = WallSet([PlaneWall([0.0, 0.0, 0.0], [0.0, 0.0, 1.0], "floor")])
    params = ControllerParameters(walls=walls, activation_distance=0.9)  # every link in the floor's zone
    v = np.linspace(0.1, 0.4, 7)
    plain, c1 = _controller_diagram(plant, params, X, v=v)
    ones, c2 = _controller_diagram(plant, params, X, v=v, fixed=dict.fromkeys(
        ("Kt_scale", "E_max_scale", "P_max_scale", "stiffness_scale"), 1.0))
    a, b = plain.CreateDefaultContext(), ones.CreateDefaultContext()
    for port in ("torque_commanded", "tau_motion", "tau_damping", "tau_walls", "E_total", "beta", "U"):
        np.testing.assert_array_equal(_eval(plain, c1, a, port), _eval(ones, c2, b, port))
    assert np.any(_eval(plain, c1, a, "tau_walls") != 0.0)


def test_Kt_and_wall_stiffness_scales_only_soften_and_P_max_only_lowers(plant):
    X = _far_target(plant, (0.02, -0.01, 0.03))  # pure translation: U is linear in Kt
    walls = WallSet([PlaneWall([0.0, 0.0, 0.0], [0.0, 0.0, 1.0], "floor")])
    params = ControllerParameters(walls=walls, activation_distance=0.9)

    def outputs(v, **fixed):
        diagram, c = _controller_diagram(plant, params, X, v=v, fixed=fixed)
        ctx = diagram.CreateDefaultContext()
        return {p: _eval(diagram, c, ctx, p).copy() for p in ("U", "tau_walls", "beta", "tau_motion")}

    # Moving along the spring's torque: the spring injects more than P_max, so beta > 1 (eq. 15).
    tau0 = outputs(np.zeros(7))["tau_motion"]
    v = 0.1 * tau0 / np.linalg.norm(tau0)
    outputs = functools.partial(outputs, v)
    nominal = outputs()
    assert outputs(Kt_scale=0.5)["U"][0] == pytest.approx(0.5 * nominal["U"][0], rel=1e-12)
    assert outputs(Kt_scale=4.0)["U"][0] == pytest.approx(nominal["U"][0], rel=1e-12)  # never above Kt
    np.testing.assert_allclose(outputs(stiffness_scale=0.7)["tau_walls"], 0.7 * nominal["tau_walls"], rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(outputs(stiffness_scale=2.0)["tau_walls"], nominal["tau_walls"], rtol=1e-12, atol=1e-15)
    for low in (0.1, float("nan")):  # never below MIN_STIFFNESS_SCALE: a wall never vanishes
        np.testing.assert_allclose(outputs(stiffness_scale=low)["tau_walls"],
                                   MIN_STIFFNESS_SCALE * nominal["tau_walls"], rtol=1e-12, atol=1e-15)
    half = outputs(P_max_scale=0.5)
    B = np.asarray(params.B)
    assert half["beta"][0] == pytest.approx(damping_scale(nominal["tau_motion"], v, B, 0.5 * params.P_max)[0])
    assert half["beta"][0] > nominal["beta"][0] > 1.0  # P_motion above P_max: a lower P_max damps more
    assert outputs(P_max_scale=3.0)["beta"][0] == pytest.approx(nominal["beta"][0], rel=1e-12)


def test_the_log_records_every_change_with_its_time(meshcat):
    scenario = load_scenario(SCENARIO1)
    built = build_diagram(scenario, meshcat=meshcat, interactive=True)
    sim = Simulator(built.diagram)
    sim.AdvanceTo(0.2)
    meshcat.SetSliderValue("Kt scale", 0.5)
    meshcat.SetSliderValue("target_z", meshcat.GetSliderValue("target_z") - 0.05)
    sim.AdvanceTo(0.4)
    log = collect_log(built, sim.get_context())
    found = changes(log)
    assert [c["channel"] for c in found] == ["Kt_scale", "z"]
    for c in found:
        assert 0.2 <= c["time"] <= 0.2 + SAMPLE_PERIOD
    assert found[0]["from"] == 1.0 and found[0]["to"] == 0.5
    assert found[1]["to"] == pytest.approx(found[1]["from"] - 0.05, abs=1e-9)
    # The ramped value reached the controller: half way at 0.2 + RAMP_TIME / 2 it is not there yet.
    i = np.searchsorted(log["time"], 0.4)
    assert 0.5 < log["interactive_value"][i, 0] < 1.0
    # The walls did not move: the controller has no input for them.
    names = {built.controller.get_input_port(k).get_name() for k in range(built.controller.num_input_ports())}
    assert names == {"position", "velocity", "X_WD", "Kt_scale", "E_max_scale", "P_max_scale", "stiffness_scale"}
    meshcat.SetSliderValue("Kt scale", 1.0)


def test_simulate_interactive_writes_the_changes_file(tmp_path):
    import json

    from drake_energy_ctrl.cli import main
    from drake_energy_ctrl.wiring.logs import load_log

    out = tmp_path / "run"
    assert main(["simulate", str(SCENARIO1), "--out", str(out), "--duration", "0.2", "--interactive", "--no-plots",
                 "--quiet"]) == 0
    assert json.loads((out / "interactive_changes.json").read_text()) == []  # nobody moved a slider
    log = load_log(out / "log.npz")
    assert log["interactive_target"].shape == (len(log["time"]), 10)
    np.testing.assert_array_equal(log["interactive_value"][:, :4], np.tile([1.0, E_MAX, P_MAX, 1.0], (len(log["time"]), 1)))
    assert (out / "replay.html").exists()
