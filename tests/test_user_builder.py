"""Building the controller into a diagram the user owns: ``add_energy_controller`` and ``examples/02_user_builder.py``.

The example runs as a user runs it (a subprocess, short ``--duration``), with its own station and swapped
for the shipped one; the parts it builds on give the same log as ``build_diagram``.
"""

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import LogVectorOutput

from drake_energy_ctrl.config import load_scenario
from drake_energy_ctrl.wiring.builder import EnergyControllerParts, add_energy_controller, add_station, build_diagram
from drake_energy_ctrl.wiring.logs import collect_log
from drake_energy_ctrl.wiring.run_model import RunModel

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "examples" / "02_user_builder.py"
SCENARIO1 = ROOT / "diagrams" / "scenario1_multi_wall.yaml"


def _example(*args):
    return subprocess.run([sys.executable, str(EXAMPLE), *args], capture_output=True, text=True, timeout=600,
                          cwd=ROOT)


@pytest.mark.parametrize("station", ["mine", "shipped"])
def test_the_example_runs_with_its_own_station_and_with_the_shipped_one(tmp_path, station):
    out = tmp_path / "out"
    r = _example("--duration", "0.5", "--out", str(out), "--station", station)
    assert r.returncode == 0, r.stderr
    lines = r.stdout.splitlines()
    name = "my_station" if station == "mine" else "station"
    assert lines[0] == f"station {name}: 0.5 s of scenario1_multi_wall, 501 samples", r.stdout
    assert "(501 samples of your logger)" in lines[1]
    assert any(line.strip() == "3 passed, 3 not exercised" for line in lines), r.stdout  # 0.5 s: no wall reached
    for f in ("fig3_ee_position.png", "fig4_energy.png", "overview.png"):
        assert (out / f).stat().st_size > 0


def test_the_example_refuses_a_bad_duration_in_one_line():
    r = _example("--duration", "-1")
    assert r.returncode == 2 and "--duration: must be > 0 s" in r.stderr and "Traceback" not in r.stderr


def _run(diagram, duration):
    sim = Simulator(diagram)
    sim.AdvanceTo(duration)
    return sim.get_context()


def test_parts_in_a_user_builder_log_the_same_run_as_build_diagram():
    scenario = load_scenario(SCENARIO1)
    built = build_diagram(scenario)
    reference = collect_log(built, _run(built.diagram, 0.3))

    builder = DiagramBuilder()
    parts = add_energy_controller(builder, scenario, station=add_station(builder, scenario))
    assert isinstance(parts, EnergyControllerParts) and isinstance(parts.model, RunModel)
    assert parts.model.controller is not None and parts.X_WD is not None
    mine = LogVectorOutput(parts.torque_commanded, builder, scenario.robot.time_step)  # the user's own logger
    context = _run(builder.Build(), 0.3)
    log = collect_log(parts, context)

    assert set(log) == set(reference)
    for key, value in reference.items():
        if np.asarray(value).dtype.kind in "fc":
            np.testing.assert_array_equal(log[key], value, err_msg=key)
    np.testing.assert_array_equal(mine.FindLog(context).data().T, log["tau_commanded"])
