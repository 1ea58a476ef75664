"""The body judged from logged q on the model's collision geometry (``metrics.body``), against answers known otherwise."""

import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest
from pydrake.math import RigidTransform, RollPitchYaw, RotationMatrix

from drake_energy_ctrl.analysis.metrics import BodyDistance, min_body_distance
from drake_energy_ctrl.robot.model import LINK_NAMES, iiwa_sdf_path
from drake_energy_ctrl.wiring.run_model import RunModel
from drake_energy_ctrl.config import loads_scenario

from conftest import random_configuration

Q0 = np.array([0.0, -0.15, 0.0, -1.7, 0.0, 0.35, 0.0])
SCENARIO1 = Path(__file__).resolve().parents[1] / "diagrams" / "scenario1_multi_wall.yaml"


def _sdf_cylinders():
    """Each link's collision cylinder from the model file itself: (pose in the link frame, radius, length)."""
    out = {}
    for link in ET.parse(iiwa_sdf_path()).getroot().iter("link"):
        col = link.find("collision")
        if col is None:
            continue
        x, y, z, roll, pitch, yaw = (float(v) for v in col.find("pose").text.split())
        cyl = col.find("geometry/cylinder")
        out[link.get("name")] = (RigidTransform(RollPitchYaw(roll, pitch, yaw), [x, y, z]),
                                 float(cyl.find("radius").text), float(cyl.find("length").text))
    return out


CYLINDERS = _sdf_cylinders()


def _cylinder_in_world(plant, context, link):
    X_LG, r, length = CYLINDERS[link]
    X_WG = plant.EvalBodyPoseInWorld(context, plant.GetBodyByName(link)).multiply(X_LG)
    return X_WG.translation(), X_WG.rotation().matrix(), r, length


def _scenario(walls: str) -> str:
    return f"""
name: body_by_hand
duration: 1.0
q0: {Q0.tolist()}
wall_field: {{contact: origins}}   # the controller's rows do not matter here: the judge reads q
walls:
{walls}
trajectory:
  waypoints:
    - {{time: 0.0, position: [0.416, 0.0, 0.718]}}
"""


def test_link_7_at_known_distances_from_a_plane_a_box_and_a_rectangle(controller_plant):
    context = controller_plant.CreateDefaultContext()
    controller_plant.SetPositions(context, Q0)
    c, R, r, length = _cylinder_in_world(controller_plant, context, "iiwa_link_7")
    a, e = R[:, 2], R[:, 0]
    D_plane, D_box, D_plate = 0.03, 0.04, 0.025
    plane_point = c + a * (0.5 * length + D_plane)  # facing the cap
    box_center = c + e * (r + D_box + 0.05)  # a 10 cm thick box facing the side
    rpy = RollPitchYaw(RotationMatrix(R)).vector()
    plate = c - e * (r + D_plate)  # a 30 cm square plate facing the other side
    u, v = R[:, 1] * 0.15, a * 0.15
    corners = [plate - u - v, plate + u - v, plate + u + v, plate - u + v]
    walls = f"""
  - name: P
    shape: !Plane {{point: {plane_point.tolist()}, normal: {(-a).tolist()}}}
    links: [iiwa_link_7]
  - name: B
    shape: !Box {{center: {box_center.tolist()}, size: [0.1, 0.3, 0.3], rpy: {rpy.tolist()}}}
    links: [iiwa_link_7]
  - name: R
    shape: !Rectangle {{corners: {np.round(corners, 12).tolist()}, allowed_point: {c.tolist()}}}
    links: [iiwa_link_7]
"""
    model = RunModel.from_scenario(loads_scenario(_scenario(walls)))
    judge = BodyDistance(model)
    d = judge.at(Q0)
    assert judge.body_names == LINK_NAMES
    assert np.all(np.isnan(d[:6]))  # the walls act on link 7 only
    np.testing.assert_allclose(d[6, 0], D_plane, atol=1e-12)  # a half-space: the closed form
    np.testing.assert_allclose(d[6, 1], D_box, atol=1e-5)  # Drake's cylinder-box query (documented 6e-6)
    np.testing.assert_allclose(d[6, 2], D_plate, atol=1e-5)  # the thin box, its half thickness added back
    # 5 cm further along the cap's axis the cylinder is 5 cm into the plane's forbidden side.
    shifted = model.wall("P").shape
    assert shifted.plane_distance(c + a * 0.5 * length) > 0


def test_cylinder_to_plane_agrees_with_a_closed_form_on_random_configurations(controller_plant, rng):
    context = controller_plant.CreateDefaultContext()
    n = np.array([0.3, -0.5, 0.8])
    n /= np.linalg.norm(n)
    point = np.array([0.1, 0.0, 0.45])
    links = LINK_NAMES[4:]
    walls = f"""
  - name: P
    shape: !Plane {{point: {point.tolist()}, normal: {n.tolist()}}}
    links: {list(links)}
"""
    model = _model_with_walls(walls)  # the judge takes any configuration, not only the run's start
    judge = BodyDistance(model)
    crossed = False
    for _ in range(20):
        q = random_configuration(rng, controller_plant)
        controller_plant.SetPositions(context, q)
        expected = []
        for link in links:
            c, R, r, length = _cylinder_in_world(controller_plant, context, link)
            # The lowest point of a cylinder along n lies on a rim: n.c - L/2 |n.a| - r |n x a|.
            cos = n @ R[:, 2]
            expected.append(n @ (c - point) - 0.5 * length * abs(cos) - r * np.linalg.norm(np.cross(n, R[:, 2])))
        d = judge.at(q)[:, 0]
        assert np.all(np.isnan(d[:4]))
        np.testing.assert_allclose(d[4:], expected, atol=1e-12)
        crossed = crossed or min(expected) < 0
    assert crossed  # the configurations include links through the plane, where d < 0


def _model_with_walls(walls: str) -> RunModel:
    """The run model of a scenario with these walls (its start pose ``Q0`` must be clear of them)."""
    return RunModel.from_scenario(loads_scenario(_scenario(walls)))


def test_a_logged_run_of_scenario_1_matches_a_direct_scene_graph_query(tmp_path):
    from pydrake.geometry import Box
    from pydrake.multibody.plant import AddMultibodyPlantSceneGraph, CoulombFriction
    from pydrake.systems.framework import DiagramBuilder

    from drake_energy_ctrl.wiring.logs import load_log
    from drake_energy_ctrl.robot.model import add_iiwa
    from drake_energy_ctrl.studies.run import run_scenario
    from drake_energy_ctrl.config import load_scenario

    log, claims, info = run_scenario(load_scenario(SCENARIO1), tmp_path, duration=1.0, progress=False, plots=False)
    d = log["body_distance"]
    assert d.shape == (len(log["time"]), 7, 2) and np.all(np.isfinite(d))
    claim = {c.name: c for c in claims}["min_body_distance"]
    assert claim.value == pytest.approx(d.min(), abs=0.0)
    assert info["min_body_distance_m"] == pytest.approx(d.min(), abs=0.0)

    # The same sample straight from SceneGraph, each rectangle a 1 mm plate.
    builder = DiagramBuilder()
    plant, scene_graph = AddMultibodyPlantSceneGraph(builder, 0.0)
    add_iiwa(plant)
    thickness = 1e-3
    wall_ids = []
    for w in log.model.walls:
        h1, h2 = w.shape.half_extents
        X = RigidTransform(RotationMatrix(w.shape.R_WC), w.shape.p_WC)
        wall_ids.append(plant.RegisterCollisionGeometry(plant.world_body(), X, Box(2 * h1, 2 * h2, thickness),
                                                        w.name, CoulombFriction(0.0, 0.0)))
    plant.Finalize()
    diagram = builder.Build()
    context = diagram.CreateDefaultContext()
    i = len(log["time"]) - 1
    plant.SetPositions(plant.GetMyMutableContextFromRoot(context), log["q"][i])
    query = scene_graph.get_query_output_port().Eval(scene_graph.GetMyContextFromRoot(context))
    link_of = {gid: k for k, name in enumerate(LINK_NAMES)
               for gid in plant.GetCollisionGeometriesForBody(plant.GetBodyByName(name))}
    direct = np.full((7, 2), np.nan)
    for pair in query.ComputeSignedDistancePairwiseClosestPoints():
        for link_id, wall_id in ((pair.id_A, pair.id_B), (pair.id_B, pair.id_A)):
            if link_id in link_of and wall_id in wall_ids:
                direct[link_of[link_id], wall_ids.index(wall_id)] = pair.distance + 0.5 * thickness
    assert np.all(np.isfinite(direct))
    # Over a plate's face the half thickness is exact; beyond an edge each differs by < its half thickness.
    np.testing.assert_allclose(d[i], direct, atol=0.5 * thickness)

    saved = load_log(tmp_path / "log.npz")
    np.testing.assert_array_equal(saved["body_distance"], d)
    header = (tmp_path / "log.csv").read_text().splitlines()[0]
    assert "body_distance[iiwa_link_7,C2]" in header


def test_the_claim_fails_when_a_body_crosses_and_names_the_pair():
    walls = """
  - name: P
    shape: !Plane {point: [0.0, 0.0, 0.05], normal: [0, 0, 1]}
"""
    model = _model_with_walls(walls)
    judge = BodyDistance(model)
    q = np.stack([Q0, Q0 + [0, 1.2, 0, 0, 0, 0, 0]])  # the second folds the arm down through the floor
    d = judge.evaluate(q)
    log = {"time": np.array([0.0, 1.0]), "q": q}
    claim = min_body_distance(log, model)
    assert not claim.passed and claim.value == pytest.approx(np.nanmin(d))
    assert "CROSSES" in claim.detail and "/P" in claim.detail
    assert min_body_distance({"time": np.array([0.0]), "q": q[:1]}, model).passed
    # With joint speeds logged, the detail bounds the dip between samples: half a period x sum |qdot| x reach.
    v = np.array([[0.0] * 7, [0, 0.4, 0, 0.2, 0, 0, 0]])
    claim = min_body_distance({"time": np.array([0.0, 0.001]), "q": q[:1].repeat(2, 0), "v": v}, model)
    assert claim.passed and "between two samples at most 0.45 mm closer" in claim.detail


SCENARIO5 = Path(__file__).resolve().parents[1] / "diagrams" / "scenario5_tool.yaml"


def test_the_tool_is_judged_too(controller_plant):
    """Scenario 5's gripper: its fingertips (boxes ending 0.15 m out of the flange) at a known distance from a plane."""
    import re

    context = controller_plant.CreateDefaultContext()
    text = SCENARIO5.read_text()
    q0 = np.array(loads_scenario(text).q0)
    controller_plant.SetPositions(context, q0)
    X_WF = controller_plant.GetFrameByName("iiwa_link_ee_kuka").CalcPoseInWorld(context)
    z = X_WF.rotation().matrix()[:, 2]
    D = 0.04
    point = X_WF.translation() + z * (0.15 + D)
    walls = f"""walls:
  - name: P
    shape: !Plane {{point: {point.tolist()}, normal: {(-z).tolist()}}}
    links: [iiwa_link_7]
"""
    text = re.sub(r"(?ms)^walls:.*?(?=^joint_limits:)", walls, text)
    text = re.sub(r"(?ms)^claims:.*", "claims:\n  - !EnergyBound {}\n", text)
    model = RunModel.from_scenario(loads_scenario(text))
    judge = BodyDistance(model)
    assert judge.body_names == LINK_NAMES + ("gripper",)
    d = judge.at(q0)
    np.testing.assert_allclose(d[7, 0], D, atol=1e-12)  # the fingertips' faces, parallel to the plane
    assert d[6, 0] > D  # link 7's cylinder ends at the flange, 0.15 m further back


def test_the_cli_summary_prints_the_body_distance_next_to_the_origin_distance(tmp_path):
    import json
    import os
    import subprocess
    import sys

    env = {**os.environ, "PYTHONPATH": str(Path(__file__).resolve().parents[1])}
    r = subprocess.run([sys.executable, "-m", "drake_energy_ctrl.cli", "simulate", str(SCENARIO1), "--out",
                        str(tmp_path), "--duration", "0.3", "--no-plots", "--quiet"],
                       capture_output=True, text=True, timeout=300, env=env)
    assert r.returncode == 0, r.stderr
    lines = r.stdout.splitlines()
    k = next(i for i, line in enumerate(lines) if "min wall distance" in line)
    assert "min body distance" in lines[k + 1] and "WARNING" not in r.stderr
    doc = json.loads((tmp_path / "metrics.json").read_text())
    claim = next(c for c in doc["claims"] if c["name"] == "min_body_distance")
    assert doc["run"]["min_body_distance_m"] == claim["value"]
    assert f"{1000 * claim['value']:8.2f} mm" in lines[k + 1]
