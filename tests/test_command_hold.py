"""The controller as a zero-order hold (``robot: !Sim {controller_period}``, ``command_hold.py``).

The hold is in the diagram and holds: the command the station receives,
logged at the plant's 1 ms, is the controller's command of the last tick,
constant over each controller period, and it is what the drives apply (plus
gravity).  With ``controller_period`` equal to the plant step the run is
bitwise the run without the field.  The wall sides, the controller's only
memory, change at controller ticks only.  Bad values are in
``tests/test_bad_inputs.py``.
"""

import dataclasses

import numpy as np
import pytest
from pydrake.common.value import AbstractValue
from pydrake.systems.analysis import Simulator

from drake_energy_ctrl.wiring.builder import build_diagram
from drake_energy_ctrl.control.command_hold import ControllerTicks
from drake_energy_ctrl.constraints import WallSet
from drake_energy_ctrl.wiring.logs import collect_log
from drake_energy_ctrl.robot.model import LINK_NAMES, make_controller_plant
from drake_energy_ctrl.wiring.run_model import RunModel
from drake_energy_ctrl.config import loads_scenario
from drake_energy_ctrl.control.terms.wall_fields import ConstrainedPoint, WallFields

# Link 7 pulled 14 cm towards C1 (scenario 1's rectangle, so the sides are state) in 0.4 s, into its zone,
# link 4 pushed down: every term acts within the 0.5 s the runs last.
MOVING = """
name: moving
duration: 0.5
q0: [0.0, -0.15, 0.0, -1.7, 0.0, 0.35, 0.0]
walls:
  - name: C1
    shape: !Rectangle {corners: [[0.58, -1.0, 0.0], [0.58, -1.0, 0.96], [0.58, 1.0, 0.96], [0.58, 1.0, 0.0]]}
  - name: floor
    shape: !Plane {point: [0, 0, 0.05], normal: [0, 0, 1]}
    links: [iiwa_link_4, iiwa_link_6, iiwa_link_7]
trajectory:
  waypoints:
    - {time: 0.0, position: [0.416, 0.0, 0.718]}
    - {time: 0.4, position: [0.56, 0.0, 0.718]}
pushes:
  - !CartesianPush {name: push4, link: iiwa_link_4, force: [0, 0, -20], start: 0.1, ramp: 0.1, hold: 0.1, release: 0.1}
"""


def _run(period):
    scenario = loads_scenario(MOVING)
    if period is not None:
        scenario = dataclasses.replace(scenario, robot=dataclasses.replace(scenario.robot, controller_period=period))
    built = build_diagram(scenario)
    simulator = Simulator(built.diagram)
    simulator.AdvanceTo(scenario.duration)
    return built, collect_log(built, simulator.get_context())


@pytest.fixture(scope="module")
def runs():
    return {period: _run(period) for period in (None, 0.001, 0.005)}


def test_the_hold_is_there_only_with_the_field(runs):
    assert runs[None][0].hold is None and "tau_held" not in runs[None][1]
    for period in (0.001, 0.005):
        built, _ = runs[period]
        assert built.hold is not None and built.hold.ticks.period == pytest.approx(period)
        assert built.model.controller.ticks == built.hold.ticks
        assert f"controller_period: {period}" in built.model.scenario_yaml  # a saved log rebuilds the hold
        assert RunModel.from_yaml(built.model.scenario_yaml).controller.ticks == built.hold.ticks


def test_the_station_receives_the_last_ticks_command_for_a_whole_period(runs):
    built, log = runs[0.005]
    t, held, commanded = log["time"], log["tau_held"], log["tau_commanded"]
    assert len(t) == 501 and np.allclose(np.diff(t), 0.001)  # logged at the plant step
    tick = 5 * (np.arange(len(t)) // 5)  # the sample of each one's last controller tick
    np.testing.assert_array_equal(held, commanded[tick])
    blocks = held[:500].reshape(100, 5, 7)
    assert np.all(blocks == blocks[:, :1])  # constant over each 5 ms
    assert np.all(np.any(np.diff(blocks[:, 0], axis=0) != 0, axis=1))  # and a new value at every tick
    # Between ticks the controller's own output moves on; the station does not see it.
    off_tick = np.arange(len(t)) % 5 != 0
    assert np.all(np.any(commanded[off_tick] != held[off_tick], axis=1))
    # What the drives apply is the held command plus the gravity compensation (no clamp in this run).
    assert not np.any(log["torque_clipped"])
    plant = make_controller_plant()
    context = plant.CreateDefaultContext()
    for i in range(0, len(t), 37):
        plant.SetPositions(context, log["q"][i])
        np.testing.assert_allclose(log["tau_measured"][i], held[i] - plant.CalcGravityGeneralizedForces(context),
                                   rtol=0, atol=1e-9)


def test_a_period_of_one_plant_step_is_bitwise_the_run_without_the_field(runs):
    (_, plain), (_, held) = runs[None], runs[0.001]
    assert set(plain) == set(held) - {"tau_held"}
    for name, value in plain.items():
        if isinstance(value, np.ndarray) and value.dtype.kind == "f":
            np.testing.assert_array_equal(held[name], value, err_msg=name)
    np.testing.assert_array_equal(held["tau_held"], held["tau_commanded"])
    # The run moved: the walls, the push and the spring all acted, so the equality says something.
    assert np.max(plain["sigma"]) > 0 and np.ptp(plain["q"], axis=0).max() > 0.01


def test_a_slower_controller_changes_the_run(runs):
    (_, fast), (_, slow) = runs[None], runs[0.005]
    assert 1e-6 < np.max(np.abs(slow["q"] - fast["q"])) < 0.05


def test_ticks_count_plant_steps_from_zero():
    ticks = ControllerTicks(0.001, 5)
    assert ticks.period == pytest.approx(0.005)
    times = np.arange(40) * 0.001
    assert [k for k, t in enumerate(times) if ticks.is_tick(t)] == [0, 5, 10, 15, 20, 25, 30, 35]
    assert [k for k, t in enumerate(times) if ticks.precedes_tick(t)] == [4, 9, 14, 19, 24, 29, 34, 39]
    assert ticks.is_tick(0.009000000000000001 + 0.001) and not ticks.is_tick(0.0095)  # rounding; between steps
    assert all(ControllerTicks(0.001, 1).precedes_tick(t) for t in times)
    with pytest.raises(ValueError):
        ControllerTicks(0.001, 0)


def _side_flips(kinematics, ticks) -> list[int]:
    """The steps at which link 7's side of a rectangle flips as it goes around the edge
    (``tests/test_wall_continuity.py``'s path), one step per ms, the step k starting at k ms."""
    from test_wall_continuity import _wrapping_configurations

    qs, wall, _ = _wrapping_configurations(kinematics, np.random.default_rng(0))
    acts = np.zeros((7, 1), bool)
    acts[6] = True
    points = [ConstrainedPoint(name, i) for i, name in enumerate(LINK_NAMES)]
    fields = WallFields(WallSet([wall]), points, acts, activation_distance=0.5, ticks=ticks)
    simulator = Simulator(fields)
    context = simulator.get_mutable_context()
    port = fields.GetInputPort("kinematics")
    sides = []
    for k, q in enumerate(qs):
        port.FixValue(context, AbstractValue.Make(kinematics.compute(q, np.zeros(7))))
        simulator.AdvanceTo(1e-3 * (k + 1))  # the step that starts at k ms: its update sees qs[k]
        sides.append(context.get_discrete_state(0).get_value()[6])
    assert sides[-1] == -1.0  # on the back face at the end
    return [k for k in range(1, len(sides)) if sides[k] != sides[k - 1]]


def test_the_wall_sides_change_at_controller_ticks_only(kinematics):
    """Behind a 5 ms hold the side flips at the first update that precedes a tick once the point is around."""
    (every_step,) = _side_flips(kinematics, None)
    (held,) = _side_flips(kinematics, ControllerTicks(0.001, 5))
    assert held % 5 == 4 and every_step <= held < every_step + 5, (every_step, held)
