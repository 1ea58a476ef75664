"""The cell in Meshcat (drake_energy_ctrl/viz): scene tree, wall drawing by shape, sigma colours, replay, view.

Real Meshcat servers on localhost (no browser here; tests/test_replay_browser.py
opens the page in Chromium).
"""

from __future__ import annotations

import dataclasses
import logging
from pathlib import Path

import numpy as np
import pytest

from pydrake.systems.analysis import Simulator

from drake_energy_ctrl.wiring.builder import build_diagram
from drake_energy_ctrl.constraints.base import Wall
from drake_energy_ctrl.constraints.plane import PlaneWall
from drake_energy_ctrl.constraints.rectangle import RectangleWall
from drake_energy_ctrl.constraints.sphere import SphereWall
from drake_energy_ctrl.robot.model import LINK_NAMES
from drake_energy_ctrl.wiring.run_model import WallInfo
from drake_energy_ctrl.config import Fri, load_scenario
from drake_energy_ctrl.viz import make_meshcat
from drake_energy_ctrl.viz.cell import SIGMA_LEVELS, sigma_at_d_min, sigma_level
from drake_energy_ctrl.viz.replay import scene_paths
from drake_energy_ctrl.viz.walls import draw_wall, surface_samples

ROOT = Path(__file__).resolve().parents[1]
SCENARIO1 = ROOT / "diagrams" / "scenario1_multi_wall.yaml"
SCENARIO1_FRI = ROOT / "diagrams" / "scenario1_multi_wall_fri.yaml"


@pytest.fixture(scope="module")
def meshcat():
    return make_meshcat()


def test_meshcat_listens_on_localhost_only(meshcat):
    assert meshcat.web_url().startswith("http://localhost:")


def test_scene_tree_after_building_scenario1_with_meshcat(meshcat):
    built = build_diagram(load_scenario(SCENARIO1), meshcat=meshcat)
    for path in ("walls/C1", "walls/C2", "bands/C1", "bands/C2"):
        assert meshcat.HasPath(path), path  # drawn when the diagram is built, before anything runs
    simulator = Simulator(built.diagram)
    simulator.Initialize()
    expected = [f"points/{n}" for n in LINK_NAMES] + ["desired/x", "trail/0", "robot/iiwa/iiwa_link_7"]
    expected += [f"values/{g}" for g in ("lambda", "beta", "E_total", "closest_wall", "fault")]
    missing = [p for p in expected if not meshcat.HasPath(p)]
    assert not missing
    assert not meshcat.HasPath("walls/C3")
    assert [d.how for d in built.view.walls] == ["plate", "plate"]


class _Torus(Wall):
    """A keep-out torus around the z axis: a shape with no Meshcat drawer (major radius R, minor r)."""

    def capsule_distance(self, a_W, b_W, radius):
        raise NotImplementedError("a stand-in for drawing: the view asks points only")

    def __init__(self, name, R=0.4, r=0.05, z=0.5):
        super().__init__(name)
        self.R, self.r, self.z = R, r, z

    def _ring_point(self, p):
        p = np.asarray(p, dtype=float)
        rho = np.maximum(np.linalg.norm(p[..., :2], axis=-1, keepdims=True), 1e-12)
        ring = np.concatenate([self.R * p[..., :2] / rho, np.full(p.shape[:-1] + (1,), self.z)], axis=-1)
        return p, ring

    def distance_and_direction(self, p_W):
        p, ring = self._ring_point(p_W)
        v = p - ring
        n = np.linalg.norm(v, axis=-1)
        return n - self.r, v / np.maximum(n, 1e-12)[..., None]

    def nearest_point(self, p_W):
        p, ring = self._ring_point(p_W)
        v = p - ring
        return ring + self.r * v / np.maximum(np.linalg.norm(v, axis=-1), 1e-12)[..., None]


def _info(shape, x=0.05):
    return WallInfo(shape.name, shape, tuple(LINK_NAMES), 10.0, x)


def test_each_shape_is_drawn_as_itself_and_an_unknown_one_as_points_with_a_warning(meshcat, caplog):
    rect = RectangleWall.from_corners([[0.5, -1, 0], [0.5, -1, 0.9], [0.5, 1, 0.9], [0.5, 1, 0]], "R",
                                      allowed_point=[0, 0, 0.5])
    shapes = [rect, PlaneWall([0, 0, 0.1], [0, 0, 1], "P"), SphereWall([0.5, 0, 0.7], 0.05, "S"), _Torus("T")]
    with caplog.at_level(logging.WARNING):
        drawn = [draw_wall(meshcat, _info(s)) for s in shapes]
    assert [d.how for d in drawn] == ["plate", "plane", "sphere", "points"]
    for d in drawn:
        assert meshcat.HasPath(d.wall) and meshcat.HasPath(d.band)
    assert "wall 'T': no Meshcat drawer for shape _Torus" in caplog.text
    assert "wall 'S'" not in caplog.text


def test_the_fallback_samples_lie_on_the_surface_and_on_the_band(meshcat):
    torus = _Torus("T")
    on, band = surface_samples(torus, 0.05)
    assert len(on) > 1000 and len(band) > 1000
    d_on, _ = torus.distance_and_direction(on)
    d_band, _ = torus.distance_and_direction(band)
    np.testing.assert_allclose(d_on, 0.0, atol=1e-9)
    np.testing.assert_allclose(d_band, 0.05, atol=1e-9)


def test_points_are_coloured_by_sigma_from_grey_to_red(meshcat):
    model = build_diagram(load_scenario(SCENARIO1), log=False).model
    x, gamma, d_min = 0.05, 2.0, model.d_min
    sigma_max = sigma_at_d_min(model)
    assert sigma_max == pytest.approx(np.full(7, (1 / gamma) * (1 / d_min - 1 / x) ** gamma))
    d = np.array([0.2, 0.049, 0.02, 0.005, 0.0012, 1e-4])
    sigma = np.where(d < x, (1 / gamma) * (1 / np.maximum(d, d_min) - 1 / x) ** gamma, 0.0)
    level = sigma_level(sigma, np.full(len(d), sigma_max[0]))
    assert level[0] == 0 and level[-1] == 3 and level[1] == 1  # outside, at the wall, entering the zone
    assert np.all(np.diff(level) >= 0)  # closer never looks calmer
    frac = np.log1p(sigma) / np.log1p(sigma_max[0])
    np.testing.assert_array_equal(level[1:], 1 + np.searchsorted(SIGMA_LEVELS, frac[1:], side="right"))


def test_view_on_an_fri_scenario_starts_no_station(meshcat, tmp_path):
    from drake_energy_ctrl.cli import main
    from drake_energy_ctrl.stations.fri.station import FriStation
    from drake_energy_ctrl.wiring.view import build_view

    view = build_view(load_scenario(SCENARIO1_FRI), meshcat)
    systems = view.diagram.GetSystems()
    assert not any(isinstance(s, FriStation) for s in systems)
    assert not any("station" in s.get_name() for s in systems)
    # Nothing takes a torque command: the controller's command goes nowhere.
    assert not any(s.HasInputPort("torque_commanded") for s in systems)
    # The command line: the same, and the page holds the walls.
    html = tmp_path / "view.html"
    assert main(["view", str(SCENARIO1_FRI), "--wait", "0", "--html", str(html)]) == 0
    paths = scene_paths(html.read_text())
    assert {"walls/C1", "walls/C2", "bands/C1", "bands/C2"} <= paths
    assert any(p.startswith("robot/iiwa/") for p in paths)


def test_view_refuses_bad_options_with_exit_2(tmp_path, capsys):
    from drake_energy_ctrl.cli import main

    assert main(["view", str(SCENARIO1), "--wait", "-1"]) == 2
    assert "--wait: must be >= 0 s" in capsys.readouterr().err
    assert main(["view", str(SCENARIO1), "--wait", "0", "--html", str(tmp_path / "x.png")]) == 2


def test_simulate_meshcat_writes_a_replay_with_the_walls_and_the_values(tmp_path):
    from drake_energy_ctrl.cli import main

    out = tmp_path / "run"
    assert main(["simulate", str(SCENARIO1), "--out", str(out), "--duration", "0.3", "--meshcat", "--no-plots",
                 "--quiet"]) == 0
    html = (out / "replay.html").read_text()
    paths = scene_paths(html)
    assert {"walls/C1", "walls/C2", "bands/C1", "bands/C2", "points/iiwa_link_7/level0", "desired/x"} <= paths
    assert "values/lambda/marker" in paths and "values/fault/on" in paths
    assert 'id="drake-energy-ctrl-values-data"' in html
    assert '"lambda": [1.0' in html  # the overlay's values, from the log: lambda = 1 at the start


def test_fri_dry_run_draws_the_arm_from_measured_positions(meshcat, tmp_path):
    """Scenario 1 over FRI against fri-sim (lockstep, 127.0.0.1): the drawn arm is where the robot measures it."""
    import subprocess
    import sys

    from drake_energy_ctrl.wiring.logs import collect_log
    from drake_energy_ctrl.viz.replay import write_replay

    duration = 0.5
    scenario = load_scenario(SCENARIO1_FRI)
    scenario.duration = duration
    scenario.robot = Fri(port=0, startup_timeout=30.0, late_factor=10.0, receive_timeout=5.0)
    q0 = np.array(scenario.q0) + np.array([0.1, 0.05, 0.0, 0.1, 0.0, -0.05, 0.0])  # not where the scenario starts
    built = build_diagram(scenario, meshcat=meshcat)
    station = built.station
    assert built.view.robot.plant is not None  # a visualisation plant, not a simulated one
    child = None
    try:
        child = subprocess.Popen([
            sys.executable, "-m", "drake_energy_ctrl.fri_sim", "--client-port", str(station.local_port()),
            "--send-period", str(scenario.robot.send_period), "--q0", ",".join(map(str, q0)),
            "--active-duration", "30", "--lockstep", "--time-scale", "2", "--command-timeout", "0.4",
            "--fair-miss-share", "0.8", "--log-level", "WARNING"])
        simulator = Simulator(built.diagram)
        meshcat.StartRecording()
        simulator.Initialize()
        simulator.AdvanceTo(duration)
        meshcat.StopRecording()
        meshcat.PublishRecording()
        root = simulator.get_context()
        log = collect_log(built, root)
        viz = built.view.robot
        inspector_context = viz.scene_graph.GetMyContextFromRoot(root)
        query = viz.scene_graph.get_query_output_port().Eval(inspector_context)
        body = viz.plant.GetBodyByName("iiwa_link_7")
        frame = viz.plant.GetBodyFrameIdOrThrow(body.index())
        X_W7 = query.GetPoseInWorld(frame)
    finally:
        station.close()
        if child is not None:
            child.terminate()
            child.wait(timeout=20)
    q = log["q"]
    assert np.abs(q[0] - q0).max() < 1e-3  # measured: fri-sim's start, not the scenario's q0
    # The drawn link 7 is at the controller's end effector, computed from the same measured q.
    np.testing.assert_allclose(X_W7.translation(), log["ee_position"][-1], atol=2e-3)
    paths = scene_paths(write_replay(meshcat, tmp_path / "replay.html", log).read_text())
    assert {"walls/C1", "walls/C2", "robot/iiwa/iiwa_link_7"} <= paths


class _Solid(Wall):
    """A stand-in for the solid shapes' classes: the attributes their drawers read, and a sphere's queries."""

    def capsule_distance(self, a_W, b_W, radius):
        raise NotImplementedError("a stand-in for drawing: the view asks points only")

    def __init__(self, name, **attributes):
        super().__init__(name)
        self.p_WC, self.R_WC = np.array([0.6, 0.0, 0.4]), np.eye(3)
        for k, v in attributes.items():
            setattr(self, k, v)

    def distance_and_direction(self, p_W):
        v = np.asarray(p_W, dtype=float) - self.p_WC
        n = np.linalg.norm(v, axis=-1)
        return n - 0.1, v / np.maximum(n, 1e-12)[..., None]

    def nearest_point(self, p_W):
        v = np.asarray(p_W, dtype=float) - self.p_WC
        return self.p_WC + 0.1 * v / np.maximum(np.linalg.norm(v, axis=-1), 1e-12)[..., None]


def test_boxes_cylinders_and_keep_in_boxes_are_drawn_by_their_class_name(meshcat, caplog):
    kinds = {name: type(name, (_Solid,), {}) for name in ("BoxWall", "CylinderWall", "KeepInBoxWall")}
    shapes = [kinds["BoxWall"]("B", half_extents=np.array([0.1, 0.2, 0.3])),
              kinds["CylinderWall"]("Y", radius=0.05, half_length=0.2),
              kinds["KeepInBoxWall"]("K", half_extents=np.array([0.8, 0.8, 0.8])),
              kinds["BoxWall"]("B2")]  # a box class that keeps its size elsewhere: drawn as points
    with caplog.at_level(logging.WARNING):
        drawn = [draw_wall(meshcat, _info(s)) for s in shapes]
    assert [d.how for d in drawn] == ["box", "cylinder", "keep_in_box", "points"]
    assert "wall 'B2': the BoxWall drawer cannot read the shape" in caplog.text
    for d in drawn:
        assert meshcat.HasPath(d.wall) and meshcat.HasPath(d.band)


def test_the_tool_is_drawn_on_the_flange_also_without_a_simulated_plant(meshcat):
    from drake_energy_ctrl.wiring.view import build_view

    scenario = load_scenario(ROOT / "diagrams" / "scenario5_tool.yaml")
    view = build_view(scenario, meshcat)
    Simulator(view.diagram).Initialize()
    assert meshcat.HasPath(f"robot/iiwa/{scenario.tool.name}")
    assert meshcat.HasPath(f"points/{scenario.tool.tcp.name}")  # the TCP is a constrained point
