"""A tool on the flange (``tool:``): in both plants, in gravity compensation, in the walls, refused when wrong.

The gripper of ``diagrams/scenario5_tool.yaml`` (1.0 kg, 0.15 m) is checked
against Drake's own readback: its spatial inertia on the body, its share of the
mass matrix and gravity (``J^T M J`` and ``J^T m g`` of the flange), the TCP
frame as flange pose times the declared transform, its collision shapes as
proximity geometry of a body welded to ``iiwa_link_7``.  The simulated station
compensates gravity with the tool in its drives' model (the load data a real
KUKA is configured with) and holds the arm still; without it the same plant
sags.  The scenario runs and its claims hold.
"""

from pathlib import Path

import numpy as np
import pytest

from pydrake.geometry import Box as DrakeBox
from pydrake.geometry import Cylinder as DrakeCylinder
from pydrake.geometry import Role
from pydrake.math import RigidTransform, RollPitchYaw, RotationMatrix
from pydrake.multibody.plant import AddMultibodyPlantSceneGraph
from pydrake.multibody.tree import JacobianWrtVariable
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder

from drake_energy_ctrl.config.tool import ToolConfig, kuka_load_data
from drake_energy_ctrl.robot.kinematics import RobotKinematics
from drake_energy_ctrl.robot.model import FLANGE_FRAME, LINK_NAMES, add_iiwa, make_controller_plant
from drake_energy_ctrl.wiring.run_model import RunModel
from drake_energy_ctrl.config import ScenarioError, load_scenario, loads_scenario
from drake_energy_ctrl.stations.sim_station import SimulatedIiwaStation

from conftest import random_configuration

ROOT = Path(__file__).resolve().parents[1]
SCENARIO = ROOT / "diagrams" / "scenario5_tool.yaml"

#: A tool with products of inertia, an off-axis centre of mass and a turned TCP, as a 3x3 matrix.
SKEWED = """
name: skewed
tool:
  name: probe
  mass: 2.5
  com: [0.01, -0.02, 0.08]
  inertia_matrix: [[0.011, 0.001, -0.002], [0.001, 0.013, 0.0005], [-0.002, 0.0005, 0.006]]
  collision:
    - !Capsule {radius: 0.02, length: 0.1, xyz: [0, 0, 0.07], rpy: [0.1, 0.0, 0.0]}
    - !Sphere {radius: 0.03, xyz: [0.0, 0.0, 0.14]}
  tcp: {name: probe_tip, xyz: [0.01, 0.0, 0.17], rpy: [0.3, -0.2, 1.1]}
"""


@pytest.fixture(scope="module")
def scenario():
    return load_scenario(SCENARIO)


@pytest.fixture(scope="module")
def tool(scenario):
    return scenario.tool


@pytest.fixture(scope="module")
def skewed():
    return loads_scenario(SKEWED).tool


def _context(plant, q):
    ctx = plant.CreateDefaultContext()
    plant.SetPositions(ctx, q)
    return ctx


# ---------------------------------------------------------------------------- the plants


@pytest.mark.parametrize("which", ["gripper", "skewed"])
def test_the_tools_spatial_inertia_is_on_its_body(which, tool, skewed):
    t = tool if which == "gripper" else skewed
    plant = make_controller_plant(t)
    body = plant.GetBodyByName(t.name)
    M_BBo_B = body.CalcSpatialInertiaInBodyFrame(plant.CreateDefaultContext())
    assert M_BBo_B.get_mass() == pytest.approx(t.mass, abs=1e-12)
    np.testing.assert_allclose(M_BBo_B.get_com(), t.com, atol=1e-12)
    I_Bcm = M_BBo_B.Shift(M_BBo_B.get_com()).CalcRotationalInertia().CopyToFullMatrix3()
    np.testing.assert_allclose(I_Bcm, t.rotational_inertia(), atol=1e-12)
    # Its frame is the flange's, welded to it, on iiwa_link_7.
    (joint,) = [plant.get_joint(j) for j in plant.GetJointIndices() if plant.get_joint(j).child_body() == body]
    assert joint.type_name() == "weld" and joint.parent_body().name() == "iiwa_link_7"
    assert joint.frame_on_parent().name() == FLANGE_FRAME
    assert body.index() in {b.index() for b in plant.GetBodiesWeldedTo(plant.GetBodyByName("iiwa_link_7"))}
    bare = make_controller_plant()
    assert plant.CalcTotalMass(plant.CreateDefaultContext()) == pytest.approx(
        bare.CalcTotalMass(bare.CreateDefaultContext()) + t.mass, abs=1e-12)


@pytest.mark.parametrize("which", ["gripper", "skewed"])
def test_mass_matrix_and_gravity_gain_exactly_the_tools_share(which, tool, skewed, rng):
    """M_tool - M_bare = J_F^T S_F J_F (S_F: the tool's spatial inertia about the flange, in W);
    tau_g,tool - tau_g,bare = Jv_Bcm^T m g."""
    t = tool if which == "gripper" else skewed
    plant, bare = make_controller_plant(t), make_controller_plant()
    flange, world = plant.GetFrameByName(FLANGE_FRAME), plant.world_frame()
    S_F = t.spatial_inertia()
    for _ in range(5):
        q = random_configuration(rng, plant)
        ctx, ctx0 = _context(plant, q), _context(bare, q)
        J_F = plant.CalcJacobianSpatialVelocity(ctx, JacobianWrtVariable.kV, flange, np.zeros(3), world, world)
        R_WF = flange.CalcPoseInWorld(ctx).rotation()
        S_W = S_F.ReExpress(R_WF).CopyToFullMatrix6()
        np.testing.assert_allclose(plant.CalcMassMatrix(ctx) - bare.CalcMassMatrix(ctx0), J_F.T @ S_W @ J_F,
                                   atol=1e-10)
        Jv_cm = plant.CalcJacobianTranslationalVelocity(ctx, JacobianWrtVariable.kV, flange, np.asarray(t.com),
                                                        world, world)
        weight = t.mass * plant.gravity_field().gravity_vector()
        np.testing.assert_allclose(plant.CalcGravityGeneralizedForces(ctx) - bare.CalcGravityGeneralizedForces(ctx0),
                                   Jv_cm.T @ weight, atol=1e-10)
        assert np.abs(Jv_cm.T @ weight).max() > 0.1  # N m: the tool is not negligible at this pose


@pytest.mark.parametrize("which", ["gripper", "skewed"])
def test_the_tcp_frame_is_the_flange_pose_times_the_declared_transform(which, tool, skewed, rng):
    t = tool if which == "gripper" else skewed
    X_FT = RigidTransform(RollPitchYaw(t.tcp.rpy), np.asarray(t.tcp.xyz))
    station = SimulatedIiwaStation(q0=np.zeros(7), tool=t)
    plants = {"controller": make_controller_plant(t), "simulated": station.plant}
    kin = RobotKinematics(plants["controller"], LINK_NAMES, t.tcp.name)
    for _ in range(5):
        q = random_configuration(rng, plants["controller"])
        for name, plant in plants.items():
            ctx = _context(plant, q)
            X_WF = plant.GetFrameByName(FLANGE_FRAME).CalcPoseInWorld(ctx)
            X_WT = plant.GetFrameByName(t.tcp.name).CalcPoseInWorld(ctx)
            np.testing.assert_allclose(X_WT.GetAsMatrix4(), (X_WF @ X_FT).GetAsMatrix4(), atol=1e-12, err_msg=name)
            assert plant.GetFrameByName(t.tcp.name).body().name() == "iiwa_link_7"
        # The controller's end effector and the walls' TCP point are that frame.
        data = kin.compute(q, np.zeros(7))
        np.testing.assert_allclose(data.X_WE.GetAsMatrix4(), (X_WF @ X_FT).GetAsMatrix4(), atol=1e-12)


def test_the_tcp_is_a_constrained_point_of_link_7_named_after_its_frame(skewed, rng):
    s = loads_scenario(SKEWED + """
walls:
  - {name: C1, shape: !Plane {point: [2.0, 0, 0], normal: [-1, 0, 0]}, links: [iiwa_link_7]}
""")
    model = RunModel.from_scenario(s)
    assert model.point_names[-1] == "probe_tip" and model.tool.tcp_frame == "probe_tip"
    point = model.controller.points[-1]
    assert point.link_index == LINK_NAMES.index("iiwa_link_7")
    assert model.acts_on[-1].tolist() == [True]  # a wall on link 7 acts on its TCP
    plant = make_controller_plant(s.tool)
    kin = RobotKinematics(plant, LINK_NAMES, "iiwa_link_7")
    for _ in range(3):
        q = random_configuration(rng, plant)
        data = kin.compute(q, np.zeros(7))
        p = data.point_positions(np.array([point.link_index]), np.array([point.p_LP]))[0]
        np.testing.assert_allclose(p, plant.GetFrameByName("probe_tip").CalcPoseInWorld(_context(plant, q))
                                   .translation(), atol=1e-12)


def test_the_tool_geometry_is_collision_geometry_of_a_body_welded_to_link_7(tool):
    """What a reader of the model's collision geometry (body contact, the metrics) finds on link 7."""
    builder = DiagramBuilder()
    plant, scene_graph = AddMultibodyPlantSceneGraph(builder, time_step=0.0)
    add_iiwa(plant, tool=tool)
    plant.Finalize()
    inspector = scene_graph.model_inspector()
    link7 = plant.GetBodyByName("iiwa_link_7")
    welded = [b for b in plant.GetBodiesWeldedTo(link7) if b.index() != link7.index()]
    assert [b.name() for b in welded] == ["gripper"]
    frame_id = plant.GetBodyFrameIdOrThrow(welded[0].index())
    proximity = inspector.GetGeometries(frame_id, Role.kProximity)
    assert len(proximity) == len(tool.collision) == 3
    shapes = [inspector.GetShape(g) for g in proximity]
    assert [type(s) for s in shapes] == [DrakeCylinder, DrakeBox, DrakeBox]
    assert (shapes[0].radius(), shapes[0].length()) == (0.04, 0.08)
    assert (shapes[1].width(), shapes[1].depth(), shapes[1].height()) == (0.02, 0.015, 0.07)
    for g, declared in zip(proximity, tool.collision):
        np.testing.assert_allclose(inspector.GetPoseInFrame(g).translation(), declared.xyz, atol=1e-15)
    assert len(inspector.GetGeometries(frame_id, Role.kIllustration)) == 3  # drawn too
    # The farthest point of the tool is 0.15 m out of the flange, 0.195 m from link 7's origin.
    ctx = plant.CreateDefaultContext()
    X_7B = plant.CalcRelativeTransform(ctx, link7.body_frame(), welded[0].body_frame())
    tips = [X_7B @ inspector.GetPoseInFrame(g) @ np.array([0, 0, s.height() / 2]) for g, s in
            zip(proximity[1:], shapes[1:])]
    np.testing.assert_allclose([p[2] for p in tips], [0.195, 0.195], atol=1e-12)
    # The controller's plant registers the same geometry when given a SceneGraph.
    from pydrake.geometry import SceneGraph

    sg = SceneGraph()
    cplant = make_controller_plant(tool, scene_graph=sg)
    body = cplant.GetBodyByName("gripper")
    assert len(cplant.GetCollisionGeometriesForBody(body)) == 3
    # And the simulated station's plant has it too.
    station = SimulatedIiwaStation(q0=np.zeros(7), tool=tool)
    assert len(station.plant.GetCollisionGeometriesForBody(station.plant.GetBodyByName("gripper"))) == 3


# ---------------------------------------------------------------------------- gravity


def _tcp_drop(tool, q0, load_data, duration):
    """Open loop, zero torque command: the TCP's displacement (m) after ``duration`` s, frictionless joints."""
    kwargs = {} if load_data == "tool" else {"load_data": load_data}
    builder = DiagramBuilder()
    station = builder.AddSystem(SimulatedIiwaStation(time_step=1e-3, q0=q0, tool=tool, **kwargs))
    diagram = builder.Build()
    simulator = Simulator(diagram)
    context = simulator.get_mutable_context()
    station.GetInputPort("torque_commanded").FixValue(station.GetMyContextFromRoot(context), np.zeros(7))
    plant_context = station.plant.GetMyContextFromRoot(context)
    tcp = station.plant.GetFrameByName(tool.tcp.name)
    p0 = tcp.CalcPoseInWorld(plant_context).translation().copy()
    simulator.AdvanceTo(duration)
    return tcp.CalcPoseInWorld(plant_context).translation() - p0


def test_gravity_compensation_with_the_tool_holds_the_arm_and_without_it_the_arm_sags(scenario, tool,
                                                                                       record_property):
    q0 = np.asarray(scenario.q0)
    held = _tcp_drop(tool, q0, "tool", 0.3)
    sagged = _tcp_drop(tool, q0, None, 0.3)  # the drives' model (load data) without the tool, same plant
    record_property("tcp_displacement_held_m", float(np.linalg.norm(held)))
    record_property("tcp_displacement_sagged_m", float(np.linalg.norm(sagged)))
    assert np.linalg.norm(held) < 1e-9
    assert np.linalg.norm(sagged) > 0.03  # 72 mm after 0.3 s, almost all downwards
    assert sagged[2] < -0.9 * np.linalg.norm(sagged)


def test_the_controllers_gravity_term_is_the_simulated_tools_holding_torque(tool, rng):
    """For a station that leaves gravity to the controller (add_gravity): -tau_g of its plant is the sim plant's."""
    station = SimulatedIiwaStation(q0=np.zeros(7), tool=tool)
    kin = RobotKinematics(make_controller_plant(tool), LINK_NAMES, tool.tcp.name)
    bare = RobotKinematics(make_controller_plant(), LINK_NAMES, "iiwa_link_7")
    for _ in range(3):
        q = random_configuration(rng, station.plant)
        tau_g_sim = station.plant.CalcGravityGeneralizedForces(_context(station.plant, q))
        np.testing.assert_allclose(kin.compute(q, np.zeros(7)).tau_g, tau_g_sim, atol=1e-10)
        assert np.abs(bare.compute(q, np.zeros(7)).tau_g - tau_g_sim).max() > 0.1


# ---------------------------------------------------------------------------- bad input


def _with_tool(tool_yaml: str, extra: str = "") -> str:
    return f"name: t\n{extra}tool:\n" + "".join(f"  {line}\n" for line in tool_yaml.strip().splitlines())


_GOOD_TOOL = """mass: 1.0
com: [0, 0, 0.05]
inertia: [0.002, 0.002, 0.001, 0, 0, 0]
collision:
  - !Cylinder {radius: 0.04, length: 0.1, xyz: [0, 0, 0.05]}
tcp: {xyz: [0, 0, 0.12]}"""


def _bad(old: str, new: str) -> str:
    assert old in _GOOD_TOOL
    return _with_tool(_GOOD_TOOL.replace(old, new))


BAD_TOOLS = [
    (_bad("mass: 1.0\n", ""), "tool.mass: must be given, kg"),
    (_bad("mass: 1.0", "mass: -1.0"), "tool.mass: must be > 0, got -1.0"),
    (_bad("mass: 1.0", "mass: 12.0"), "tool.mass: 12 kg exceeds the iiwa 7 R800's rated payload of 7 kg"),
    (_bad("mass: 1.0", "mass: heavy"), "tool.mass: must be a number"),
    (_bad("mass: 1.0", "masss: 1.0"), "tool.masss: unknown field (did you mean 'mass'?)"),
    (_bad("com: [0, 0, 0.05]", "com: [0, 0.05]"), "tool.com: must be 3 values"),
    (_bad("com: [0, 0, 0.05]", "com: [0, 0, 3.0]"), "tool.com: 3 m from the flange, more than 1 m"),
    (_bad("inertia: [0.002, 0.002, 0.001, 0, 0, 0]", ""), "tool.inertia: give either"),
    (_bad("inertia: [0.002, 0.002, 0.001, 0, 0, 0]", "inertia: [0.002, 0.002, 0.001]"),
     "tool.inertia: must be 6 values"),
    (_bad("inertia: [0.002, 0.002, 0.001, 0, 0, 0]", "inertia: [0.002, 0.002, -0.001, 0, 0, 0]"),
     "tool.inertia: must be positive definite"),
    (_bad("inertia: [0.002, 0.002, 0.001, 0, 0, 0]", "inertia: [0.001, 0.001, 0.003, 0, 0, 0]"),
     "tool.inertia: principal moments [0.001, 0.001, 0.003] kg m^2 break the triangle inequality"),
    (_bad("inertia: [0.002, 0.002, 0.001, 0, 0, 0]", "inertia_matrix: [[0.002, 0.001, 0], [0, 0.002, 0], [0, 0, 0.001]]"),
     "tool.inertia_matrix: must be symmetric"),
    (_bad("inertia: [0.002, 0.002, 0.001, 0, 0, 0]",
          "inertia: [0.002, 0.002, 0.001, 0, 0, 0]\ninertia_matrix: [[0.002, 0, 0], [0, 0.002, 0], [0, 0, 0.001]]"),
     "not both"),
    (_bad("  - !Cylinder {radius: 0.04, length: 0.1, xyz: [0, 0, 0.05]}", "  []").replace("collision:\n    []",
                                                                                          "collision: []"),
     "tool.collision: must list at least one shape"),
    (_bad("radius: 0.04", "radius: 0.0"), "tool.collision[0].radius: must be > 0, got 0.0"),
    (_bad("!Cylinder {radius: 0.04, length: 0.1,", "!Box {size: [0.04, -0.1, 0.1],"),
     "tool.collision[0].size: edge lengths must be > 0 m"),
    (_bad("!Cylinder {radius: 0.04, length: 0.1,", "!Cone {radius: 0.04, length: 0.1,"),
     "tool.collision[0]: unknown type !Cone"),
    (_bad("xyz: [0, 0, 0.05]}", "xyz: [0, 0, 1.5]}"), "tool.collision[0].xyz: 1.5 m from the flange"),
    (_bad("tcp: {xyz: [0, 0, 0.12]}", "tcp: {xyz: [0, 0, .nan]}"), "tool.tcp.xyz: must be finite"),
    (_bad("tcp: {xyz: [0, 0, 0.12]}", "tcp: {name: ' ', xyz: [0, 0, 0.12]}"), "tool.tcp.name: must not be empty"),
    (_bad("tcp: {xyz: [0, 0, 0.12]}", "tcp: {name: iiwa_link_ee_kuka}"),
     "tool.tcp.name: 'iiwa_link_ee_kuka' is already a frame of the iiwa model"),
    (_bad("mass: 1.0", "name: iiwa_link_7\nmass: 1.0"), "tool.name: 'iiwa_link_7' is already a frame"),
    (_bad("mass: 1.0", "name: tool_tcp\nmass: 1.0"), "tool.tcp.name: 'tool_tcp' is the tool body's name too"),
    ("name: t\ncontroller: {end_effector_frame: tool_tcp}\n", "controller.end_effector_frame: unknown frame 'tool_tcp'"),
]


@pytest.mark.parametrize("text, message", BAD_TOOLS, ids=[m[:40] for _, m in BAD_TOOLS])
def test_bad_tool_input_is_one_line_naming_the_field(text, message):
    with pytest.raises(ScenarioError) as e:
        loads_scenario(text)
    assert message in str(e.value)
    assert "\n" not in str(e.value)


def test_the_good_tool_of_the_bad_input_table_loads_and_its_tcp_is_an_end_effector():
    s = loads_scenario(_with_tool(_GOOD_TOOL, "controller: {end_effector_frame: tool_tcp}\n"))
    assert s.tool.tcp.name == "tool_tcp" and s.controller.end_effector_frame == "tool_tcp"


def test_the_run_model_keeps_the_tool_through_its_yaml(scenario):
    model = RunModel.from_scenario(scenario)
    assert (model.tool.name, model.tool.mass, model.tool.tcp_frame) == ("gripper", 1.0, "tool_tcp")
    assert model.tool.tcp_xyz == (0.0, 0.0, 0.15)
    again = RunModel.from_yaml(model.scenario_yaml)
    assert again.tool == model.tool and again.point_names == model.point_names
    assert again.tool.config.collision == scenario.tool.collision
    assert RunModel.from_scenario(loads_scenario("name: bare\n")).tool is None
    skewed = RunModel.from_scenario(loads_scenario(SKEWED))
    again = RunModel.from_yaml(skewed.scenario_yaml)
    assert again.tool.config == skewed.tool.config and again.tool.config.inertia_matrix is not None


def test_kuka_load_data_give_back_the_inertia(skewed):
    data = kuka_load_data(skewed)
    assert data.mass == 2.5
    np.testing.assert_allclose(data.com_mm, [10.0, -20.0, 80.0], atol=1e-12)
    A, B, C = np.radians(data.abc_deg)
    R = (RotationMatrix.MakeZRotation(A) @ RotationMatrix.MakeYRotation(B) @ RotationMatrix.MakeXRotation(C)).matrix()
    np.testing.assert_allclose(R @ np.diag(data.principal_moments) @ R.T, skewed.rotational_inertia(), atol=1e-15)
    assert np.all(np.abs(data.abc_deg) < 45.0)  # the principal axes nearest the flange's


def test_kuka_load_data_of_a_diagonal_inertia_are_its_diagonal(tool):
    data = kuka_load_data(tool)
    assert data.abc_deg == (0.0, 0.0, 0.0)
    assert data.principal_moments == pytest.approx((0.00173, 0.00186, 0.00078), abs=1e-15)
    assert data.com_mm == pytest.approx((0.0, 0.0, 55.0), abs=1e-12)


def test_readme_declaring_a_tool_example_loads():
    text = (ROOT / "docs" / "user" / "tool.md").read_text()
    section = text[text.index("# Declaring a tool"):]
    block = section[section.index("```yaml") + len("```yaml"):]
    block = block[:block.index("```")]
    example = "name: readme\n" + block
    s = loads_scenario(example)
    assert isinstance(s.tool, ToolConfig) and s.controller.end_effector_frame == s.tool.tcp.name
    assert s.tool.collision == load_scenario(SCENARIO).tool.collision  # the docs show the shipped gripper
    # Its error lines are what the loader says.
    section = section[:section.index("\n## ")]
    shown = {line.strip()[len("error: "):] for line in section.splitlines() if line.strip().startswith("error: my.yaml: ")}
    bad = [example.replace("mass: 1.0 ", "mass: 12.0 "),
           example.replace("inertia: [0.00173, 0.00186, 0.00078, 0, 0, 0]", "inertia: [0.001, 0.001, 0.003, 0, 0, 0]"),
           example.replace("radius: 0.04,", "radius: 0.0,"),
           example.replace("tcp: {name: tool_tcp,", "tcp: {name: iiwa_link_ee_kuka,").replace(
               "end_effector_frame: tool_tcp", "end_effector_frame: iiwa_link_7")]
    said = set()
    for text in bad:
        with pytest.raises(ScenarioError) as info:
            loads_scenario(text, source="my.yaml")
        said.add(str(info.value))
    assert shown == said and len(said) == 4


# ---------------------------------------------------------------------------- the scenario


@pytest.fixture(scope="module")
def tool_run(tmp_path_factory, scenario):
    from drake_energy_ctrl.studies.run import run_scenario

    out = tmp_path_factory.mktemp("scenario5")
    log, claims, info = run_scenario(scenario, out, progress=False)
    return out, log, {c.name: c for c in claims}


@pytest.mark.parametrize("claim", ["min_wall_distance", "energy_bound", "return_time", "reversals_walls"])
def test_the_tool_scenario_meets_its_claims(tool_run, claim):
    _, _, claims = tool_run
    c = claims[claim]
    assert c.passed, f"{c.name}: {c.value} vs {c.bound}: {c.detail}"


def test_in_the_tool_scenario_the_tcp_is_the_end_effector_and_what_c1_holds(tool_run, scenario):
    out, log, _ = tool_run
    names, walls = list(log["link_names"]), list(log["wall_names"])
    tcp, link7, c1 = names.index("tool_tcp"), names.index("iiwa_link_7"), walls.index("C1")
    d = np.asarray(log["wall_distance"])
    # The logged end effector is the TCP point the walls act on.
    np.testing.assert_allclose(log["ee_position"], np.asarray(log["link_positions"])[:, tcp], atol=1e-12)
    # Body contact: C1 holds the gripper's shapes (capsules of link 7) in its zone while link 7's own
    # body stays far from it: the wall sees the tool; the TCP point is in the zone too.
    gripper = [i for i, n in enumerate(names) if n.startswith("iiwa_link_7/")]
    assert gripper and d[:, gripper, c1].min() < 0.05 < 0.1 < d[:, link7, c1].min()
    assert 0 < d[:, gripper, c1].min() and 0 < d[:, tcp, c1].min() < 0.05
    assert np.abs(np.asarray(log["wall_force"])[:, gripper]).max() > 1.0
    # The desired TCP is 0.08 m behind C1 for seconds; the TCP stays in front of it.
    assert np.asarray(log["ee_desired_position"])[:, 0].max() == pytest.approx(0.66, abs=1e-9)
    # Held still for the first second (gravity compensation with the tool): within 0.1 mm of the start.
    t = np.asarray(log["time"])
    err = np.linalg.norm(np.asarray(log["ee_position"]) - np.asarray(log["ee_desired_position"]), axis=1)
    assert err[t < 1.0].max() < 1e-4
    # No contact: the tool never touches the arm.
    assert np.abs(np.asarray(log["tau_external"])).max() == 0.0
    assert (out / "fig3_ee_position.png").stat().st_size > 0


def test_a_start_pose_with_the_tcp_behind_a_wall_is_refused(scenario):
    # Scenario 1's start pose points the gripper forward through C1 (x = 0.58 m): the TCP starts at x = 0.60 m,
    # link 7's origin at 0.416 m in front of it.
    text = SCENARIO.read_text().replace("q0: [0.0, -0.5865, 0.0, -1.8157, 0.0, 0.6708, 0.0]",
                                        "q0: [0.0, -0.15, 0.0, -1.7, 0.0, 0.35, 0.0]")
    with pytest.raises(ScenarioError) as e:
        loads_scenario(text, source="my.yaml")
    assert str(e.value) == ("my.yaml: q0: the tool's TCP 'tool_tcp' starts 0.020 m behind wall 'C1'; "
                            "choose a start pose on the allowed side")


def test_fig3_tracks_the_tcp_when_it_is_the_end_effector(scenario):
    from drake_energy_ctrl.analysis.plots.common import _ee_link

    assert _ee_link(RunModel.from_scenario(scenario), None) == "tool_tcp"
    assert _ee_link(RunModel.from_scenario(load_scenario(ROOT / "diagrams" / "scenario1_multi_wall.yaml")),
                    None) == "iiwa_link_7"
