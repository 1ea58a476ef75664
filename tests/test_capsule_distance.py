"""Capsules against walls: the distance, witness point and direction of ``Wall.capsule_distance``.

Checked against dense samples of the capsule's axis and the wall (the distance
of a point to each shape is the shapes' own ``nearest_point``), the direction
against finite differences of the distance under translation, the side state
of a rectangle around every edge and corner (no jump of ``d`` or the force),
and the link capsules against the model's collision geometry.
"""

import numpy as np
import pytest

from drake_energy_ctrl.robot.body_geometry import LinkCapsule, LinkCapsules, model_link_capsules, shape_capsule
from drake_energy_ctrl.constraints import PlaneWall, RectangleWall, SphereWall, WallSet, wall_field

C1 = RectangleWall.from_corners([[0.5, -0.3, 0.2], [0.5, -0.3, 0.8], [0.5, 0.3, 0.8], [0.5, 0.3, 0.2]], "C1",
                                allowed_point=[0.0, 0.0, 0.5])
FLOOR = PlaneWall([0.0, 0.0, 0.1], [0.0, 0.3, 1.0], "floor")
BALL = SphereWall([0.3, 0.2, 0.5], 0.08, "ball")
WALLS = (C1, FLOOR, BALL)


def _sampled(wall, a, b, r, n=4001):
    """The capsule's distance to the wall from n points along its axis (unsigned for the plate)."""
    lam = np.linspace(0.0, 1.0, n)
    pts = a + lam[:, None] * (b - a)
    gap = np.linalg.norm(pts - wall.nearest_point(pts), axis=1)
    if isinstance(wall, SphereWall):
        gap = np.linalg.norm(pts - wall.center, axis=1) - wall.radius
    elif isinstance(wall, PlaneWall):
        gap = wall.plane_distance(pts)
    return gap.min() - r


def _random_capsules(rng, n):
    a = rng.uniform([0.0, -0.5, 0.0], [0.9, 0.5, 1.0], size=(n, 3))
    b = a + rng.normal(scale=0.15, size=(n, 3))
    return a, b, rng.uniform(0.0, 0.09, size=n)


@pytest.mark.parametrize("wall", WALLS, ids=lambda w: w.name)
def test_distance_equals_dense_samples_where_clear(wall, rng):
    a, b, r = _random_capsules(rng, 400)
    d, p, u = wall.capsule_distance(a, b, r)[:3]
    checked = 0
    for k in range(len(a)):
        if d[k] > 0:
            assert d[k] == pytest.approx(_sampled(wall, a[k], b[k], r[k]), abs=2e-5)
            checked += 1
    assert checked > 100
    assert np.allclose(np.linalg.norm(u, axis=1), 1.0)


@pytest.mark.parametrize("wall", WALLS, ids=lambda w: w.name)
def test_witness_point_is_on_the_capsule_surface_and_its_nearest_point(wall, rng):
    a, b, r = _random_capsules(rng, 200)
    d, p, u = wall.capsule_distance(a, b, r)[:3]
    for k in np.flatnonzero(d > 1e-3):
        e = b[k] - a[k]
        lam = np.clip(np.dot(p[k] - a[k], e) / max(np.dot(e, e), 1e-300), 0.0, 1.0)
        assert np.linalg.norm(p[k] - (a[k] + lam * e)) == pytest.approx(r[k], abs=1e-9)  # on the surface
        # the wall point nearest the witness is d away from it, along -u
        if isinstance(wall, SphereWall):
            gap = np.linalg.norm(p[k] - wall.center) - wall.radius
        elif isinstance(wall, PlaneWall):
            gap = wall.plane_distance(p[k])
        else:
            gap = np.linalg.norm(p[k] - wall.nearest_point(p[k]))
        assert gap == pytest.approx(d[k], abs=1e-9)


@pytest.mark.parametrize("wall", WALLS, ids=lambda w: w.name)
def test_direction_is_the_gradient_under_translation(wall, rng):
    a, b, r = _random_capsules(rng, 200)
    d, _, u = wall.capsule_distance(a, b, r)[:3]
    h = 1e-6
    for k in np.flatnonzero(d > 1e-3)[:60]:
        grad = np.array([(wall.capsule_distance(a[k:k + 1] + h * e, b[k:k + 1] + h * e, r[k:k + 1])[0][0]
                          - wall.capsule_distance(a[k:k + 1] - h * e, b[k:k + 1] - h * e, r[k:k + 1])[0][0])
                         / (2 * h) for e in np.eye(3)])
        np.testing.assert_allclose(grad, u[k], atol=2e-6)


def test_a_penetrating_capsule_is_negative_and_a_plane_signs_by_its_side():
    # A segment through the plate within its extent: its deepest end is 0.03 m behind the front face.
    a, b = np.array([[0.45, 0.0, 0.5]]), np.array([[0.53, 0.0, 0.5]])
    d, _, u, _ = C1.capsule_distance(a, b, [0.01])
    assert d[0] == pytest.approx(-0.03 - 0.01)
    np.testing.assert_allclose(u[0], C1.normal)
    # Behind a plane: negative, pushed along the normal.
    d, _, u = FLOOR.capsule_distance([[0.0, 0.0, 0.0]], [[0.0, 0.0, 0.5]], [0.05])[:3]
    assert d[0] < 0
    np.testing.assert_allclose(u[0], FLOOR.normal, atol=1e-12)
    # Inside the sphere.
    d = BALL.capsule_distance([BALL.center], [BALL.center + [0, 0, 0.01]], [0.0])[0]
    assert d[0] == pytest.approx(-BALL.radius, abs=1e-9)


def test_a_wall_set_answers_as_each_wall_alone(rng):
    walls = WallSet(WALLS)
    a, b, r = _random_capsules(rng, 7)
    d, p, u, _ = walls.capsule_distances(a, b, r)
    for w, wall in enumerate(WALLS):
        d1, p1, u1 = wall.capsule_distance(a, b, r)[:3]
        np.testing.assert_allclose(d[w], d1, atol=1e-12)
        np.testing.assert_allclose(p[w], p1, atol=1e-12)
        np.testing.assert_allclose(u[w], u1, atol=1e-12)


def _edges_and_corners(wall):
    c = wall.corners()
    items = []
    for k in range(4):
        p, q = c[k], c[(k + 1) % 4]
        outward = 0.5 * (p + q) - wall.p_WC
        outward -= np.dot(outward, wall.normal) * wall.normal
        items.append((0.5 * (p + q), (q - p) / np.linalg.norm(q - p), outward / np.linalg.norm(outward)))
    for k in range(4):
        outward = c[k] - wall.p_WC
        outward /= np.linalg.norm(outward)
        items.append((c[k], np.cross(wall.normal, outward), outward))
    return items


@pytest.mark.parametrize("item", range(8), ids=[f"edge{k}" for k in range(4)] + [f"corner{k}" for k in range(4)])
def test_a_capsule_swept_around_every_edge_and_corner_sees_no_jump(item, rng):
    center, axis, outward = _edges_and_corners(C1)[item]
    n = C1.normal
    half = rng.normal(size=3)
    half *= 0.03 / np.linalg.norm(half)
    r = np.array([0.05])
    # A half circle about the edge (corner), 0.09 m from it: from the front, out over it, to the back.
    t = np.linspace(0.0, np.pi, 2001)
    path = center + 0.09 * (np.cos(t)[:, None] * n + np.sin(t)[:, None] * outward)
    side = np.ones(1)
    x = 0.05
    prev = None
    ds, fs = [], []
    for c in path:
        d, p, u, side = C1.capsule_distance((c - half)[None], (c + half)[None], r, side)
        _, mag = wall_field(d, x, 1.0 / x, 10.0, 2.0, 1e-3)
        f = mag[0] * u[0]
        if prev is not None:
            step = np.linalg.norm(c - prev[0])
            assert abs(d[0] - prev[1]) <= step + 1e-12  # 1-Lipschitz: no jump of d
            fs.append(np.linalg.norm(f - prev[2]))
        prev = (c, d[0], f)
        ds.append(d[0])
    ds = np.array(ds)
    assert ds.min() > 0.0, "the capsule never touches the plate on this path"
    # At the back, over the plate, it is pushed away from the back face, never through it.
    assert side[0] == -1.0
    assert np.dot(u[0], n) < 0.0
    # The field acts on the way (d < x), and its force changes by less than 3 N per 0.2 mm step
    # (the slope of eq. 20 at the closest approach); a flip of the side would jump by twice the force.
    assert ds.min() < x
    assert max(fs) < 3.0


def test_the_side_changes_only_around_an_edge_and_holds_through_the_plate():
    # Through the plate within its extent: side stays +1, d goes negative, push back to the front.
    side = np.ones(1)
    half = np.array([0.0, 0.05, 0.0])
    for x in np.linspace(0.40, 0.60, 201):
        c = np.array([x, 0.0, 0.5])
        d, _, u, side = C1.capsule_distance((c - half)[None], (c + half)[None], [0.02], side)
    assert side[0] == 1.0 and d[0] < 0
    np.testing.assert_allclose(u[0], C1.normal)


def test_shapes_become_enclosing_capsules(rng):
    from pydrake.geometry import Box, Capsule, Cylinder, Sphere

    for shape in (Cylinder(0.05, 0.3), Capsule(0.04, 0.2), Sphere(0.07), Box(0.1, 0.3, 0.05), Box(0.2, 0.04, 0.06)):
        a, b, r, _ = shape_capsule(shape)
        # Points of the shape (surface and inside), all within r of the segment.
        if isinstance(shape, Box):
            size = np.array([shape.width(), shape.depth(), shape.height()])
            pts = rng.uniform(-0.5, 0.5, size=(4000, 3)) * size
            pts = np.vstack([pts, np.array(np.meshgrid(*[[-0.5, 0.5]] * 3)).reshape(3, -1).T * size])
        elif isinstance(shape, Sphere):
            pts = rng.normal(size=(4000, 3))
            pts *= shape.radius() / np.linalg.norm(pts, axis=1)[:, None]
        else:
            phi = rng.uniform(0, 2 * np.pi, 4000)
            z = rng.uniform(-0.5, 0.5, 4000) * shape.length()
            pts = np.column_stack([shape.radius() * np.cos(phi), shape.radius() * np.sin(phi), z])
        e = b - a
        lam = np.clip((pts - a) @ e / max(e @ e, 1e-300), 0, 1)
        assert np.max(np.linalg.norm(pts - (a + lam[:, None] * e), axis=1)) <= r + 1e-12


def test_the_link_capsules_are_the_model_collision_cylinders():
    from pydrake.geometry import Cylinder, Role
    from pydrake.multibody.plant import AddMultibodyPlantSceneGraph
    from pydrake.systems.framework import DiagramBuilder

    from drake_energy_ctrl.robot.model import LINK_NAMES, add_iiwa

    caps = model_link_capsules()
    assert [c.name for c in caps.capsules] == list(LINK_NAMES)
    builder = DiagramBuilder()
    plant, sg = AddMultibodyPlantSceneGraph(builder, time_step=0.0)
    add_iiwa(plant)
    plant.Finalize()
    inspector = sg.model_inspector()
    for c in caps.capsules:
        (gid,) = inspector.GetGeometries(plant.GetBodyFrameIdOrThrow(plant.GetBodyByName(LINK_NAMES[c.link_index]).index()),
                                         Role.kProximity)
        shape = inspector.GetShape(gid)
        assert isinstance(shape, Cylinder)
        assert c.radius == shape.radius()
        assert np.linalg.norm(np.subtract(c.b_L, c.a_L)) == pytest.approx(shape.length())
        # the axis runs through the cylinder's centre along its z axis
        X = inspector.GetPoseInFrame(gid)
        np.testing.assert_allclose(0.5 * (np.add(c.a_L, c.b_L)), X.translation(), atol=1e-12)
        np.testing.assert_allclose(np.subtract(c.b_L, c.a_L) / shape.length(), X.rotation().matrix()[:, 2], atol=1e-12)


def test_a_body_welded_to_a_link_belongs_to_that_link():
    from pydrake.geometry import Box, ProximityProperties
    from pydrake.math import RigidTransform, RollPitchYaw
    from pydrake.multibody.plant import AddMultibodyPlantSceneGraph
    from pydrake.multibody.tree import SpatialInertia
    from pydrake.systems.framework import DiagramBuilder

    from drake_energy_ctrl.robot.body_geometry import read_link_capsules
    from drake_energy_ctrl.robot.model import add_iiwa

    builder = DiagramBuilder()
    plant, sg = AddMultibodyPlantSceneGraph(builder, time_step=0.0)
    iiwa = add_iiwa(plant)
    tool = plant.AddRigidBody("tool", iiwa, SpatialInertia.SolidBoxWithMass(1.0, 0.1, 0.1, 0.15))
    X_7T = RigidTransform(RollPitchYaw(0.3, 0.0, 0.0), [0.0, 0.0, 0.1])
    plant.WeldFrames(plant.GetFrameByName("iiwa_link_7"), tool.body_frame(), X_7T)
    X_TG = RigidTransform([0.0, 0.0, 0.05])
    plant.RegisterCollisionGeometry(tool, X_TG, Box(0.04, 0.06, 0.15), "jaw", ProximityProperties())
    plant.Finalize()
    caps = read_link_capsules(plant, sg)
    assert [c.name for c in caps.capsules][-2:] == ["iiwa_link_7", "iiwa_link_7/jaw"]
    jaw = caps.capsules[-1]
    assert jaw.link_index == 6
    X_7G = X_7T @ X_TG
    a, b, r, _ = shape_capsule(Box(0.04, 0.06, 0.15))
    np.testing.assert_allclose(jaw.a_L, X_7G.multiply(a), atol=1e-12)
    np.testing.assert_allclose(jaw.b_L, X_7G.multiply(b), atol=1e-12)
    assert jaw.radius == pytest.approx(0.5 * np.hypot(0.04, 0.06))


def test_capsules_move_with_their_links(kinematics, rng):
    caps = LinkCapsules([LinkCapsule("x", 3, (0.0, 0.1, 0.02), (0.0, -0.05, 0.02), 0.05)])
    for _ in range(5):
        q = rng.uniform(-1.5, 1.5, 7)
        kin = kinematics.compute(q, np.zeros(7))
        a, b = caps.in_world(kin.p_WL, kin.R_WL)
        np.testing.assert_allclose(a[0], kin.point_positions(np.array([3]), np.array([[0.0, 0.1, 0.02]]))[0])
        np.testing.assert_allclose(b[0], kin.point_positions(np.array([3]), np.array([[0.0, -0.05, 0.02]]))[0])
