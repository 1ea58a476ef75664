"""Scenario overlays (``base: other.yaml``), ``--set PATH=VALUE`` and ``plant_config``, as a user writes them.

An overlay writes only what differs from its base (pydrake's ``yaml_load_typed(..., defaults=base)``); every
shipped ``*_fri.yaml`` is one.  ``--set`` sets one field by the sweeps' field paths, on every command that takes
a scenario; a path that names no field is one line with the path and a "did you mean".
"""

import dataclasses
import subprocess
import sys
from pathlib import Path

import pytest

from pydrake.common.yaml import yaml_dump_typed, yaml_load

from drake_energy_ctrl.config import Fri, ScenarioError, Sim, load_scenario, loads_scenario
from drake_energy_ctrl.wiring.builder import build_diagram

ROOT = Path(__file__).resolve().parents[1]
DIAGRAMS = ROOT / "diagrams"
SCENARIO1 = DIAGRAMS / "scenario1_multi_wall.yaml"
FRI_FILES = sorted(DIAGRAMS.glob("*_fri.yaml"))


def _cli(*args):
    return subprocess.run([sys.executable, "-m", "drake_energy_ctrl.cli", *args], capture_output=True, text=True,
                          timeout=300)


@pytest.mark.parametrize("path", FRI_FILES, ids=[p.name for p in FRI_FILES])
def test_every_shipped_fri_scenario_is_an_overlay_that_changes_only_the_station(path):
    raw = yaml_load(filename=str(path))
    assert set(raw) == {"base", "name", "description", "robot"}, set(raw)
    overlay, base = load_scenario(path), load_scenario(path.parent / raw["base"])
    assert isinstance(overlay.robot, Fri) and isinstance(base.robot, Sim)
    same = dataclasses.replace(overlay, robot=base.robot, name=base.name, description=base.description)
    assert yaml_dump_typed(same) == yaml_dump_typed(base)


def _write(folder, name, text):
    path = folder / name
    path.write_text(text)
    return path


def test_an_overlay_merges_sections_field_by_field_and_chains(tmp_path):
    _write(tmp_path, "a.yaml", SCENARIO1.read_text())
    _write(tmp_path, "b.yaml", "base: a.yaml\nname: b\ncontroller: {E_max: 1.5}\nrobot: !Fri {port: 30251}\n")
    c = load_scenario(_write(tmp_path, "c.yaml", "base: b.yaml\nname: c\nrobot: !Fri {host: 10.0.0.2}\n"))
    a = load_scenario(SCENARIO1)
    assert c.name == "c" and c.controller.E_max == 1.5 and c.controller.Kt == a.controller.Kt
    assert (c.robot.port, c.robot.host) == (30251, "10.0.0.2")  # the same tag merges into the base's entry
    assert c.walls == a.walls and c.trajectory == a.trajectory and c.claims == a.claims


@pytest.mark.parametrize("files, message", [
    ({"o.yaml": "base: nope.yaml\n"}, "o.yaml: base: no scenario file 'nope.yaml' beside"),
    ({"o.yaml": "base: p.yaml\n", "p.yaml": "base: o.yaml\n"}, "is a base of itself (o.yaml -> p.yaml -> o.yaml)"),
    ({"o.yaml": "base: [1]\n"}, "o.yaml: base: must be a scenario file name"),
    ({"o.yaml": "base: p.yaml\nrobot: {port: 30251}\n", "p.yaml": "robot: !Fri {}\n"},
     "robot: the base is !Fri; an overlay entry without a tag is !Sim"),
    ({"o.yaml": "base: p.yaml\ncontroler: {E_max: 1}\n", "p.yaml": "name: p\n"},
     "controler: unknown field (did you mean 'controller'?)"),
    ({"o.yaml": "base: p.yaml\n", "p.yaml": "duration: -1\n"}, "o.yaml: duration: must be > 0"),
])
def test_a_bad_overlay_is_one_line_naming_the_field(tmp_path, files, message):
    for name, text in files.items():
        _write(tmp_path, name, text)
    with pytest.raises(ScenarioError) as info:
        load_scenario(tmp_path / "o.yaml")
    assert message in str(info.value) and "\n" not in str(info.value)


def test_text_with_a_relative_base_and_no_folder_says_so():
    with pytest.raises(ScenarioError, match="is relative, and a scenario given as text has no folder"):
        loads_scenario("base: scenario1_multi_wall.yaml\n")


def test_settings_use_the_sweep_field_paths():
    s = load_scenario(FRI_FILES[0], settings=["robot.port=30251", "walls[0].stiffness=20",
                                             "controller.E_max=1.5", "robot.startup_timeout=3"])
    assert (s.robot.port, s.walls[0].stiffness, s.controller.E_max, s.robot.startup_timeout) == (30251, 20, 1.5, 3)
    s = load_scenario(SCENARIO1, settings=["robot.friction=!NoFriction {}", "q0=[0, -0.15, 0, -1.7, 0, 0.35, 0.1]"])
    assert type(s.robot.friction).__name__ == "NoFriction" and s.q0[-1] == 0.1


@pytest.mark.parametrize("setting, message", [
    ("robot.prot=1", "--set robot.prot=1: robot.prot: unknown field (did you mean 'port'?)"),
    ("controller.E_mx=1", "--set controller.E_mx=1: controller.E_mx: unknown field (did you mean 'E_max'?)"),
    ("robot.port", "--set robot.port: must be PATH=VALUE"),
    ("walls[9].stiffness=1", "--set walls[9].stiffness=1: walls[9]: the scenario has no entry 9 here"),
    ("robot.port=[1", "--set robot.port=[1: the value is not YAML"),
    ("controller.E_max=-1", "(with --set): controller.E_max: must be > 0, got -1.0"),
    ("walls..x=1", "is not a field path like wall_field.stiffness"),
])
def test_a_bad_setting_is_one_line_with_the_path(setting, message):
    with pytest.raises(ScenarioError) as info:
        load_scenario(FRI_FILES[0], settings=[setting])
    assert message in str(info.value) and "\n" not in str(info.value)


def test_a_station_field_set_on_another_station_says_whose_field_it_is():
    with pytest.raises(ScenarioError, match=r"robot.port: unknown field of !Sim, the station this entry is; "
                                            r"port is a field of !Fri"):
        load_scenario(SCENARIO1, settings=["robot.port=30251"])


def test_set_on_the_command_line_takes_and_refuses_in_one_line(tmp_path):
    out = tmp_path / "d.dot"
    r = _cli("diagram", str(FRI_FILES[0]), "--out", str(out), "--set", "robot.port=30251")
    assert r.returncode == 0, r.stderr
    r = _cli("simulate", str(FRI_FILES[0]), "--out", str(tmp_path / "o"), "--set", "robot.prot=30251")
    assert r.returncode == 2
    assert r.stderr.strip() == "error: --set robot.prot=30251: robot.prot: unknown field (did you mean 'port'?)"
    r = _cli("view", str(SCENARIO1), "--set", "controller.E_mx=1", "--wait", "0")
    assert r.returncode == 2 and "did you mean 'E_max'?" in r.stderr and len(r.stderr.strip().splitlines()) == 1


def test_plant_config_is_applied_to_the_simulated_plant_and_checked_at_load():
    s = load_scenario(SCENARIO1, settings=["robot.plant_config={discrete_contact_approximation: similar}"])
    plant = build_diagram(s, log=False).station.plant
    assert plant.get_discrete_contact_approximation().name == "kSimilar"
    assert plant.time_step() == s.robot.time_step
    assert build_diagram(load_scenario(SCENARIO1), log=False).station.plant.get_discrete_contact_approximation().name \
        == "kLagged"  # Drake's default without one
    for setting, message in [
        ("robot.plant_config.discrete_contact_approximation=simlar",
         "robot.plant_config.discrete_contact_approximation: Unknown discrete_contact_approximation: 'simlar'"),
        ("robot.plant_config.contact_mdel=point", "robot.plant_config.contact_mdel: unknown field (did you mean "
                                                  "'contact_model'?)"),
        ("robot.plant_config.time_step=0.002", "robot.plant_config.time_step: the plant steps at robot.time_step"),
    ]:
        with pytest.raises(ScenarioError) as info:
            load_scenario(SCENARIO1, settings=[setting])
        assert message in str(info.value), str(info.value)
