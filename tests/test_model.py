"""Tests of the iiwa 7 R800 model file and drake_energy_ctrl.robot.model.

Reference numbers are the ``drake_iiwa7`` reference values of the iiwa 7 R800
parameter set the model file was written from (computed with pydrake 1.51.1:
link_0 welded at identity, gravity [0, 0, -9.81] m/s^2), written out here.
"""

import logging
import pathlib
import re
import xml.etree.ElementTree as ET

import numpy as np
import pytest

from pydrake.geometry import Role
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import AddMultibodyPlantSceneGraph, MultibodyPlant
from pydrake.multibody.tree import RevoluteJoint
from pydrake.systems.framework import DiagramBuilder

from drake_energy_ctrl.robot.model import (
    BASE_LINK,
    FLANGE_FRAME,
    JOINT_NAMES,
    LINK_NAMES,
    NUM_JOINTS,
    JointLimits,
    add_iiwa,
    iiwa_sdf_path,
    joint_limits,
    make_controller_plant,
    model_directory,
)

Q0 = np.zeros(7)
Q1 = np.array([0.0, 0.5, 0.0, -1.2, 0.0, 0.8, 0.0])

# Generalized force OF gravity (CalcGravityGeneralizedForces), N m.
TAU_G = {
    "q0": [0.0, -0.001658, 0.0, 0.001658, 0.0, 0.0, 0.0],
    "q1": [0.0, 32.821235, 0.157227, -14.889898, 0.3365, 0.285566, 0.0],
}
# Origins in W, m (the table prints 6 decimals).
P_LINK7 = {"q0": [0.0, 0.0, 1.22], "q1": [0.635878, 0.0, 0.575129]}
P_FLANGE = {"q0": [0.0, 0.0, 1.265], "q1": [0.662809, 0.0, 0.539077]}
# Mass-matrix diagonal including reflected rotor inertia, kg m^2.
M_DIAG = {
    "q0": [1.884853, 7.650275, 3.272273, 2.367125, 1.402636, 1.410727, 1.3925],
    "q1": [3.299454, 6.818747, 3.738429, 2.355338, 1.40518, 1.410727, 1.3925],
}
TOTAL_MASS = 19.0863  # kg

# Limits of the iiwa 7 R800 (parameter table).
LOWER = -np.array([2.96706, 2.0944, 2.96706, 2.0944, 2.96706, 2.0944, 3.05433])
UPPER = -LOWER
VELOCITY = np.array(
    [1.7104226670, 1.7104226670, 1.7453292520, 2.2689280276, 2.4434609528, 3.1415926536, 3.1415926536]
)
EFFORT = np.array([176.0, 176.0, 110.0, 110.0, 110.0, 40.0, 40.0])
ACCELERATION = np.array([8.65, 5.44, 5.69, 11.01, 11.78, 13.76, 13.17])
GEAR_RATIO = 160.0
ROTOR_INERTIA = np.array(
    [7.171875e-05, 1.737109e-04, 1.266406e-04, 7.09765e-05, 5.4375e-05, 5.4765e-05, 5.4375e-05]
)

# Parent->child joint offsets of the table (xyz m, rpy rad), for an independent FK.
PI2, PI = np.pi / 2, np.pi
JOINT_OFFSETS = [
    ([0, 0, 0.1575], [0, 0, 0]),
    ([0, 0, 0.183], [PI2, 0, PI]),
    ([0, 0.184, 0], [PI2, 0, PI]),
    ([0, 0, 0.2155], [PI2, 0, 0]),
    ([0, 0.184, 0], [PI2, 0, PI]),
    ([0, 0, 0.2155], [PI2, 0, 0]),
    ([0, 0.0805, 0], [PI2, 0, PI]),
]
P_7F = np.array([0.0, 0.0, 0.045])


def _rot(rpy):
    """R = Rz(yaw) Ry(pitch) Rx(roll), plain numpy."""
    r, p, y = rpy
    cr, sr, cp, sp, cy, sy = np.cos(r), np.sin(r), np.cos(p), np.sin(p), np.cos(y), np.sin(y)
    Rx = np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]])
    Ry = np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
    Rz = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]])
    return Rz @ Ry @ Rx


def _table_fk(q):
    """Return (p_W7, p_WF) from the parameter table alone (no Drake), m."""
    R, p = np.eye(3), np.zeros(3)
    for (xyz, rpy), qi in zip(JOINT_OFFSETS, q):
        p = p + R @ np.array(xyz, dtype=float)
        R = R @ _rot(rpy) @ _rot([0, 0, qi])
    return p, p + R @ P_7F


@pytest.fixture(scope="module")
def plant():
    return make_controller_plant()


@pytest.mark.parametrize("key,q", [("q0", Q0), ("q1", Q1)])
def test_gravity_and_positions_match_table(plant, key, q):
    context = plant.CreateDefaultContext()
    plant.SetPositions(context, q)
    np.testing.assert_allclose(
        plant.CalcGravityGeneralizedForces(context), TAU_G[key], rtol=0, atol=1e-4
    )
    p_W7 = plant.GetBodyByName("iiwa_link_7").EvalPoseInWorld(context).translation()
    p_WF = plant.GetFrameByName(FLANGE_FRAME).CalcPoseInWorld(context).translation()
    # Against the table's independent forward kinematics, at the 1e-9 m level.
    p_W7_table, p_WF_table = _table_fk(q)
    np.testing.assert_allclose(p_W7, p_W7_table, rtol=0, atol=1e-9)
    np.testing.assert_allclose(p_WF, p_WF_table, rtol=0, atol=1e-9)
    # Against the printed reference values (6 decimals, so half a unit in the last place).
    np.testing.assert_allclose(p_W7, P_LINK7[key], rtol=0, atol=5e-7)
    np.testing.assert_allclose(p_WF, P_FLANGE[key], rtol=0, atol=5e-7)


def test_flange_orientation(plant):
    context = plant.CreateDefaultContext()
    plant.SetPositions(context, Q1)
    X_W7 = plant.GetBodyByName("iiwa_link_7").EvalPoseInWorld(context)
    X_WF = plant.GetFrameByName(FLANGE_FRAME).CalcPoseInWorld(context)
    X_7F = X_W7.inverse() @ X_WF
    np.testing.assert_allclose(X_7F.GetAsMatrix4(), RigidTransform(P_7F).GetAsMatrix4(), atol=1e-12)
    # At q1 the flange is rotated about W's y by 0.5 - 1.2 + 0.8 ... = 2.5 rad in total.
    R_expected = RotationMatrix.MakeYRotation(2.5)
    np.testing.assert_allclose(X_WF.rotation().matrix(), R_expected.matrix(), atol=1e-9)


@pytest.mark.parametrize("key,q", [("q0", Q0), ("q1", Q1)])
def test_mass_matrix_includes_rotor_inertia(plant, key, q):
    context = plant.CreateDefaultContext()
    plant.SetPositions(context, q)
    M = plant.CalcMassMatrix(context)
    np.testing.assert_allclose(M.diagonal(), M_DIAG[key], rtol=0, atol=1e-6)
    np.testing.assert_allclose(M, M.T, atol=1e-12)
    # The reflected rotor inertia N^2 Ir is most of the diagonal.
    assert np.all(M.diagonal() > GEAR_RATIO**2 * ROTOR_INERTIA)


def test_total_mass(plant):
    context = plant.CreateDefaultContext()
    assert plant.CalcTotalMass(context) == pytest.approx(TOTAL_MASS, abs=1e-9)


def test_names_and_structure(plant):
    assert NUM_JOINTS == 7
    assert LINK_NAMES == tuple(f"iiwa_link_{i}" for i in range(1, 8))
    assert JOINT_NAMES == tuple(f"iiwa_joint_{i}" for i in range(1, 8))
    assert BASE_LINK == "iiwa_link_0"
    assert plant.time_step() == 0.0
    assert plant.is_finalized()
    assert plant.num_positions() == 7 and plant.num_velocities() == 7
    assert plant.num_actuators() == 7
    np.testing.assert_array_equal(plant.gravity_field().gravity_vector(), [0, 0, -9.81])
    iiwa = plant.GetModelInstanceByName("iiwa")
    for i, name in enumerate(JOINT_NAMES):
        joint = plant.GetJointByName(name, iiwa)
        assert isinstance(joint, RevoluteJoint)
        assert joint.position_start() == i and joint.velocity_start() == i
        assert joint.child_body().name() == LINK_NAMES[i]
        assert joint.default_damping() == 0.0
        np.testing.assert_allclose(joint.revolute_axis(), [0, 0, 1], atol=1e-15)
        actuator = plant.GetJointActuatorByName(name, iiwa)
        assert actuator.joint().index() == joint.index()
        assert actuator.input_start() == i
    # link_0 is welded to the world at identity.
    context = plant.CreateDefaultContext()
    X_W0 = plant.GetBodyByName(BASE_LINK).EvalPoseInWorld(context)
    assert X_W0.IsExactlyIdentity()


def test_limits_read_back_equal_table(plant):
    limits = joint_limits(plant)
    assert isinstance(limits, JointLimits)
    np.testing.assert_array_equal(limits.lower, LOWER)
    np.testing.assert_array_equal(limits.upper, UPPER)
    np.testing.assert_array_equal(limits.velocity, VELOCITY)
    np.testing.assert_array_equal(limits.effort, EFFORT)
    iiwa = plant.GetModelInstanceByName("iiwa")
    np.testing.assert_array_equal(joint_limits(plant, iiwa).effort, EFFORT)
    np.testing.assert_array_equal(plant.GetPositionLowerLimits(), LOWER)
    np.testing.assert_array_equal(plant.GetPositionUpperLimits(), UPPER)
    np.testing.assert_array_equal(plant.GetVelocityLowerLimits(), -VELOCITY)
    np.testing.assert_array_equal(plant.GetVelocityUpperLimits(), VELOCITY)
    np.testing.assert_array_equal(plant.GetAccelerationLowerLimits(), -ACCELERATION)
    np.testing.assert_array_equal(plant.GetAccelerationUpperLimits(), ACCELERATION)
    np.testing.assert_array_equal(plant.GetEffortUpperLimits(), EFFORT)
    np.testing.assert_array_equal(plant.GetEffortLowerLimits(), -EFFORT)
    for i, name in enumerate(JOINT_NAMES):
        actuator = plant.GetJointActuatorByName(name, iiwa)
        assert actuator.default_gear_ratio() == GEAR_RATIO
        assert actuator.default_rotor_inertia() == ROTOR_INERTIA[i]


def test_joint_limits_on_unfinalized_plant_and_other_name():
    plant = MultibodyPlant(time_step=1e-3)
    iiwa = add_iiwa(plant, model_name="arm")
    assert plant.GetModelInstanceName(iiwa) == "arm"
    limits = joint_limits(plant, iiwa)
    np.testing.assert_array_equal(limits.effort, EFFORT)
    np.testing.assert_array_equal(limits.lower, LOWER)


def test_two_iiwas_in_one_plant():
    plant = MultibodyPlant(time_step=0.0)
    a = add_iiwa(plant, "iiwa_a")
    with pytest.raises(RuntimeError):
        # link_0 of the second one is welded to the world as well: fine;
        # the same name twice is not.
        add_iiwa(plant, "iiwa_a")
    assert plant.GetModelInstanceName(a) == "iiwa_a"


def test_add_iiwa_rejects_finalized_plant(plant):
    with pytest.raises(ValueError, match="not yet finalized"):
        add_iiwa(plant)


def test_model_files_are_installed():
    folder = model_directory()
    assert folder.is_dir()
    assert (folder / "iiwa7_r800.sdf").is_file()
    assert (folder / "package.xml").is_file()
    assert iiwa_sdf_path() == folder / "iiwa7_r800.sdf"
    # The folder is the one of the importable package (not a repo-relative guess).
    import drake_energy_ctrl.models

    assert (folder / "__init__.py").samefile(drake_energy_ctrl.models.__file__)
    text = iiwa_sdf_path().read_text()
    assert not re.search(r"<uri>|package://\w", text)  # no meshes or package URIs
    assert "<mesh" not in text
    # package.xml names the package so a PackageMap can find the folder.
    assert ET.parse(folder / "package.xml").getroot().findtext("name") == "drake_energy_ctrl_models"
    plant = MultibodyPlant(time_step=0.0)
    parser = Parser(plant)
    parser.package_map().PopulateFromFolder(str(folder))
    found = parser.package_map().GetPath("drake_energy_ctrl_models")
    assert pathlib.Path(found).samefile(folder)


def test_parsing_emits_no_warnings(caplog):
    plant = MultibodyPlant(time_step=0.0)
    parser = Parser(plant)
    parser.SetStrictParsing()  # turns every parser warning into an error
    parser.AddModels(str(iiwa_sdf_path()))
    with caplog.at_level(logging.WARNING, logger="drake"):
        add_iiwa(MultibodyPlant(time_step=0.0))
    assert not [r for r in caplog.records if r.levelno >= logging.WARNING]


def _plant_with_scene_graph():
    builder = DiagramBuilder()
    plant, scene_graph = AddMultibodyPlantSceneGraph(builder, time_step=0.0)
    add_iiwa(plant)
    plant.Finalize()
    diagram = builder.Build()
    return diagram, plant


def test_collision_filter_link5_link7():
    diagram, plant = _plant_with_scene_graph()
    root = diagram.CreateDefaultContext()
    context = plant.GetMyMutableContextFromRoot(root)
    q = np.zeros(7)
    q[5] = 2.0  # rad: the link_5 and link_7 cylinders overlap here
    plant.SetPositions(context, q)
    query = plant.get_geometry_query_input_port().Eval(context)
    inspector = query.inspector()

    def geometry(link):
        (g,) = plant.GetCollisionGeometriesForBody(plant.GetBodyByName(link))
        return g

    g5, g7 = geometry("iiwa_link_5"), geometry("iiwa_link_7")
    assert query.ComputeSignedDistancePairClosestPoints(g5, g7).distance < -0.01
    assert inspector.CollisionFiltered(g5, g7)
    reported = {
        frozenset((inspector.GetFrameId(p.id_A), inspector.GetFrameId(p.id_B)))
        for p in query.ComputePointPairPenetration()
    }
    frame5 = plant.GetBodyFrameIdOrThrow(plant.GetBodyByName("iiwa_link_5").index())
    frame7 = plant.GetBodyFrameIdOrThrow(plant.GetBodyByName("iiwa_link_7").index())
    assert frozenset((frame5, frame7)) not in reported
    # The filter is only the one pair: link_4/link_6 and link_0/link_5 remain checked.
    assert not inspector.CollisionFiltered(geometry("iiwa_link_4"), geometry("iiwa_link_6"))
    assert not inspector.CollisionFiltered(geometry("iiwa_link_0"), geometry("iiwa_link_5"))
    # Adjacent links are filtered by Drake itself.
    assert inspector.CollisionFiltered(geometry("iiwa_link_6"), geometry("iiwa_link_7"))


def test_no_collision_at_zero_configuration():
    diagram, plant = _plant_with_scene_graph()
    root = diagram.CreateDefaultContext()
    context = plant.GetMyContextFromRoot(root)
    query = plant.get_geometry_query_input_port().Eval(context)
    assert query.ComputePointPairPenetration() == []


def test_geometry_counts_and_colours():
    diagram, plant = _plant_with_scene_graph()
    root = diagram.CreateDefaultContext()
    context = plant.GetMyContextFromRoot(root)
    inspector = plant.get_geometry_query_input_port().Eval(context).inspector()
    for i, link in enumerate((BASE_LINK,) + LINK_NAMES):
        body = plant.GetBodyByName(link)
        assert len(plant.GetCollisionGeometriesForBody(body)) == 1
        frame_id = plant.GetBodyFrameIdOrThrow(body.index())
        (visual,) = inspector.GetGeometries(frame_id, Role.kIllustration)
        rgba = inspector.GetIllustrationProperties(visual).GetProperty("phong", "diffuse")
        expected = [1.0, 0.15, 0.0, 1.0] if i in (2, 4, 6) else [0.2, 0.2, 0.2, 1.0]
        np.testing.assert_allclose([rgba.r(), rgba.g(), rgba.b(), rgba.a()], expected)
