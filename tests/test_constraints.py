"""Wall shapes: signed distance, repelling direction, corner validation, WallSet."""

import numpy as np
import pytest

from drake_energy_ctrl.constraints import (
    PlaneWall,
    RectangleWall,
    Wall,
    WallSet,
)

from field_formulas import WallFieldParameters

# Table I of the paper, as docs/theory.md reads it (C3 at z = 0.2 m).
C1_CORNERS = [(0.5, -1, 0), (0.5, -1, 0.9), (0.5, 1, 0.9), (0.5, 1, 0)]  # x = 0.5, allowed x < 0.5
C2_CORNERS = [(0.5, -1, 0.9), (-1, -1, 0.9), (-1, 1, 0.9), (0.5, 1, 0.9)]  # z = 0.9, allowed z < 0.9


def random_rotation(rng) -> np.ndarray:
    Q, R = np.linalg.qr(rng.normal(size=(3, 3)))
    Q = Q * np.sign(np.diag(R))
    if np.linalg.det(Q) < 0:
        Q[:, 0] = -Q[:, 0]
    return Q


def random_rectangle(rng, name="R") -> RectangleWall:
    R = random_rotation(rng)
    center = rng.uniform(-1, 1, 3)
    h = rng.uniform(0.1, 0.6, 2)
    a1, a2 = R[:, 0], R[:, 1]
    corners = [center + s1 * h[0] * a1 + s2 * h[1] * a2 for s1, s2 in ((-1, -1), (1, -1), (1, 1), (-1, 1))]
    return RectangleWall.from_corners(corners, name)


def local(wall: RectangleWall, p):
    """(s, t, z) coordinates of points in the wall frame."""
    return (np.asarray(p) - wall.p_WC) @ wall.R_WC


def sample_points(rng, wall: RectangleWall, n: int):
    """Points in front of, behind, beyond the edges and beyond the corners of a rectangle."""
    h1, h2 = wall.half_extents
    pts = []
    for _ in range(n):
        kind = rng.integers(4)
        s = rng.uniform(-0.95, 0.95) * h1
        t = rng.uniform(-0.95, 0.95) * h2
        z = rng.choice([-1, 1]) * rng.uniform(0.01, 0.3)
        if kind == 1:  # beyond an edge along a1
            s = rng.choice([-1, 1]) * (h1 + rng.uniform(0.01, 0.3))
        elif kind == 2:  # beyond an edge along a2
            t = rng.choice([-1, 1]) * (h2 + rng.uniform(0.01, 0.3))
        elif kind == 3:  # beyond a corner
            s = rng.choice([-1, 1]) * (h1 + rng.uniform(0.01, 0.3))
            t = rng.choice([-1, 1]) * (h2 + rng.uniform(0.01, 0.3))
            if rng.random() < 0.2:
                z = 0.0  # in the plane, beyond the corner
        pts.append(wall.p_WC + wall.R_WC @ np.array([s, t, z]))
    return np.array(pts)


# ---------------------------------------------------------------- construction


def test_from_corners_frame_of_table_one_walls():
    C1 = RectangleWall.from_corners(C1_CORNERS, "C1")
    C2 = RectangleWall.from_corners(C2_CORNERS, "C2")
    assert isinstance(C1, Wall) and C1.name == "C1"
    np.testing.assert_allclose(C1.normal, [-1, 0, 0], atol=1e-15)
    np.testing.assert_allclose(C2.normal, [0, 0, -1], atol=1e-15)
    np.testing.assert_allclose(C1.p_WC, [0.5, 0, 0.45])
    np.testing.assert_allclose(sorted(C1.half_extents), [0.45, 1.0])
    np.testing.assert_allclose(sorted(C2.half_extents), [0.75, 1.0])
    for wall, corners in ((C1, C1_CORNERS), (C2, C2_CORNERS)):
        R = wall.R_WC
        np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-15)
        assert np.linalg.det(R) == pytest.approx(1.0)
        got = wall.corners()
        # Same corner set...
        for c in corners:
            assert np.min(np.linalg.norm(got - np.asarray(c, float), axis=1)) < 1e-12
        # ... still counter-clockwise seen from the allowed side.
        assert np.dot(np.cross(got[1] - got[0], got[2] - got[1]), wall.normal) > 0


def test_corner_order_sets_the_normal_unless_allowed_point_is_given():
    reversed_C1 = C1_CORNERS[::-1]
    assert RectangleWall.from_corners(reversed_C1, "C1r").normal[0] == pytest.approx(1.0)
    for corners in (C1_CORNERS, reversed_C1, C1_CORNERS[2:] + C1_CORNERS[:2]):
        wall = RectangleWall.from_corners(corners, "C1", allowed_point=(0.0, 0.0, 0.5))
        np.testing.assert_allclose(wall.normal, [-1, 0, 0], atol=1e-15)
        assert np.linalg.det(wall.R_WC) == pytest.approx(1.0)
        d, _ = wall.distance_and_direction([0.0, 0.0, 0.5])
        assert d == pytest.approx(0.5)


def test_allowed_point_in_the_plane_is_rejected():
    with pytest.raises(ValueError, match=r"wall 'C1': allowed_point .* lies in the plane"):
        RectangleWall.from_corners(C1_CORNERS, "C1", allowed_point=(0.5, 3.0, 0.0))
    with pytest.raises(ValueError, match=r"wall 'C1': allowed_point must be 3 finite"):
        RectangleWall.from_corners(C1_CORNERS, "C1", allowed_point=(0.0, np.nan, 0.0))


SQUARE = [(0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0)]


@pytest.mark.parametrize(
    "corners, message",
    [
        (SQUARE[:3], r"must be 4 points .* got shape \(3, 3\)"),
        (SQUARE + [(0, 0.5, 0)], r"must be 4 points .* got shape \(5, 3\)"),
        ([(0, 0), (1, 0), (1, 1), (0, 1)], r"must be 4 points .* got shape \(4, 2\)"),
        ("abcd", r"must be 4 points"),
        ([(0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0.03)], r"not a planar rectangle: corner 4 is 0\.03 m off the plane"),
        ([(0, 0, 0), (1, 0, 0), (1.5, 1, 0), (0.5, 1, 0)], r"not a rectangle: the angle at corner 1 is 63.43 deg"),  # parallelogram
        ([(0, 0, 0), (2, 0, 0), (1.5, 1, 0), (0.5, 1, 0)], r"not a rectangle: opposite sides 1-2 and 3-4"),
        ([(0, 0, 0), (1, 1, 0), (1, 0, 0), (0, 1, 0)], r"not a rectangle: the angle at corner 1 is 45 deg"),  # bow-tie order
        ([(0, 0, 0), (0, 0, 0), (1, 1, 0), (0, 1, 0)], r"corners 1 and 2 coincide, so the rectangle has zero area"),
        ([(0, 0, 0), (1, 0, 0), (2, 0, 0), (1, 0, 0)], r"corners 1-3 lie on one line, so the rectangle has zero area"),
        ([(0, 0, 0), (1, 0, 0), (1, np.nan, 0), (0, 1, 0)], r"corner 3 is not finite"),
        ([(0, 0, 0), (1, 0, 0), (1, 1, 0), (0, np.inf, 0)], r"corner 4 is not finite"),
    ],
)
def test_bad_corner_sets_raise_naming_the_wall(corners, message):
    with pytest.raises(ValueError, match=r"^wall 'bad': .*" + message):
        RectangleWall.from_corners(corners, "bad")


def test_near_rectangles_within_tolerance_are_accepted():
    jitter = np.array(SQUARE, float) + 1e-5 * np.array([[1, 0, 0], [0, -1, 1], [0, 0, -1], [-1, 1, 0]])
    wall = RectangleWall.from_corners(jitter, "ok")
    np.testing.assert_allclose(wall.normal, [0, 0, 1], atol=1e-4)
    np.testing.assert_allclose(wall.half_extents, [0.5, 0.5], atol=1e-4)
    with pytest.raises(ValueError, match="corner 4 is"):
        RectangleWall.from_corners(jitter, "strict", tol=1e-6)


def test_bad_names_and_frames_raise():
    with pytest.raises(ValueError, match="non-empty name"):
        RectangleWall.from_corners(SQUARE, "")
    with pytest.raises(ValueError, match="rotation matrix"):
        RectangleWall(np.zeros(3), np.diag([1.0, 1.0, -1.0]), (1, 1), "mirror")
    with pytest.raises(ValueError, match="half_extents"):
        RectangleWall(np.zeros(3), np.eye(3), (1, 0), "flat")
    with pytest.raises(ValueError, match=r"wall 'P': the plane's normal must be nonzero"):
        PlaneWall((0, 0, 0), (0, 0, 0), "P")
    with pytest.raises(ValueError, match=r"wall 'P': the plane's point must be 3 finite"):
        PlaneWall((0, np.nan, 0), (0, 0, 1), "P")


# ---------------------------------------------------------------- distance


def test_distance_matches_brute_force_nearest_point_of_dense_samples():
    rng = np.random.default_rng(0)
    for trial in range(3):
        wall = random_rectangle(rng)
        h1, h2 = wall.half_extents
        n1, n2 = 401, 401
        s, t = np.meshgrid(np.linspace(-h1, h1, n1), np.linspace(-h2, h2, n2), indexing="ij")
        samples = wall.p_WC + s.reshape(-1, 1) * wall.R_WC[:, 0] + t.reshape(-1, 1) * wall.R_WC[:, 1]
        spacing = max(2 * h1 / (n1 - 1), 2 * h2 / (n2 - 1))
        points = sample_points(rng, wall, 120)
        d, u = wall.distance_and_direction(points)
        brute = np.array([np.min(np.linalg.norm(samples - p, axis=1)) for p in points])
        # The grid's nearest sample is never nearer than the true nearest point and
        # at most half a cell diagonal farther.
        assert np.all(brute >= np.abs(d) - 1e-12)
        assert np.all(brute <= np.abs(d) + spacing)
        # Negative exactly when behind the plane within the extent.
        s_, t_, z_ = local(wall, points).T
        within = (np.abs(s_) <= h1) & (np.abs(t_) <= h2)
        np.testing.assert_array_equal(d < 0, within & (z_ < 0))
        np.testing.assert_allclose(np.linalg.norm(u, axis=1), 1.0, atol=1e-12)


def test_nearest_point_is_on_the_rectangle_at_distance_abs_d():
    rng = np.random.default_rng(1)
    wall = random_rectangle(rng)
    points = sample_points(rng, wall, 300)
    d, u = wall.distance_and_direction(points)
    c = wall.nearest_point(points)
    s, t, z = local(wall, c).T
    h1, h2 = wall.half_extents
    assert np.all(np.abs(s) <= h1 + 1e-12) and np.all(np.abs(t) <= h2 + 1e-12)
    np.testing.assert_allclose(z, 0.0, atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(points - c, axis=1), np.abs(d), atol=1e-12)
    # The point sits at c + d u: the direction runs from the nearest point to the point
    # (the normal behind the wall, where d < 0).
    np.testing.assert_allclose(c + d[:, None] * u, points, atol=1e-12)


def test_direction_is_the_gradient_of_the_distance():
    rng = np.random.default_rng(2)
    wall = random_rectangle(rng)
    h1, h2 = wall.half_extents
    points = sample_points(rng, wall, 300)
    s, t, z = local(wall, points).T
    # d jumps where a point behind the wall crosses the edge of the extent; keep away from it.
    near_edge_behind = (z < 0) & ((np.abs(np.abs(s) - h1) < 1e-3) | (np.abs(np.abs(t) - h2) < 1e-3))
    off_plane = np.abs(z) > 1e-3
    points = points[~near_edge_behind & off_plane]
    assert len(points) > 200
    _, u = wall.distance_and_direction(points)
    h = 1e-6
    grad = np.empty_like(points)
    for k in range(3):
        e = np.zeros(3)
        e[k] = h
        d_plus, _ = wall.distance_and_direction(points + e)
        d_minus, _ = wall.distance_and_direction(points - e)
        grad[:, k] = (d_plus - d_minus) / (2 * h)
    np.testing.assert_allclose(u, grad, atol=1e-6)


def test_direction_is_the_normal_in_front_and_behind_and_points_away_beyond_edges():
    C1 = RectangleWall.from_corners(C1_CORNERS, "C1")
    points = np.array(
        [
            [0.3, 0.2, 0.4],  # in front
            [0.7, -0.5, 0.1],  # behind
            [0.5, 0.0, 0.5],  # on the wall
            [0.4, 0.0, 1.0],  # above the top edge, in front
            [0.6, 0.0, 1.0],  # above the top edge, behind
            [0.5, 1.5, 0.5],  # beside the edge y = 1, in the plane
        ]
    )
    d, u = C1.distance_and_direction(points)
    np.testing.assert_allclose(d, [0.2, -0.2, 0.0, np.hypot(0.1, 0.1), np.hypot(0.1, 0.1), 0.5])
    expected = np.array(
        [[-1, 0, 0], [-1, 0, 0], [-1, 0, 0], [-np.sqrt(0.5), 0, np.sqrt(0.5)], [np.sqrt(0.5), 0, np.sqrt(0.5)], [0, 1, 0]]
    )
    np.testing.assert_allclose(u, expected, atol=1e-12)


def test_single_point_and_bad_shapes():
    C1 = RectangleWall.from_corners(C1_CORNERS, "C1")
    d, u = C1.distance_and_direction([0.3, 0.0, 0.4])
    assert d.shape == () and u.shape == (3,)
    assert float(d) == pytest.approx(0.2)
    assert C1.nearest_point([0.3, 0.0, 0.4]).shape == (3,)
    with pytest.raises(ValueError, match=r"shape \(\.\.\., 3\)"):
        C1.distance_and_direction(np.zeros((5, 2)))


def test_plane_wall_is_the_unbounded_rectangle():
    rng = np.random.default_rng(3)
    for _ in range(5):
        point = rng.normal(size=3)
        normal = rng.normal(size=3) * 3.0
        n = normal / np.linalg.norm(normal)
        plane = PlaneWall(point, normal, "P")
        R = plane.R_WC
        np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-12)
        assert np.linalg.det(R) == pytest.approx(1.0)
        np.testing.assert_allclose(plane.normal, n)
        p = rng.normal(size=(50, 3)) * 10
        d, u = plane.distance_and_direction(p)
        np.testing.assert_allclose(d, (p - point) @ n, atol=1e-12)
        np.testing.assert_allclose(u, np.broadcast_to(n, u.shape), atol=1e-15)
        np.testing.assert_allclose(plane.nearest_point(p), p - d[:, None] * n, atol=1e-12)
        with pytest.raises(ValueError, match="unbounded"):
            plane.corners()
        # Near its centre a big rectangle is the same plane.
        big = RectangleWall(point, R, (1e3, 1e3), "big")
        d_big, u_big = big.distance_and_direction(p)
        np.testing.assert_allclose(d_big, d, atol=1e-12)
        np.testing.assert_allclose(u_big, u, atol=1e-12)


# ---------------------------------------------------------------- WallSet


def test_wall_set_equals_per_wall_results():
    rng = np.random.default_rng(4)
    walls = [random_rectangle(rng, f"R{k}") for k in range(5)]
    walls.insert(2, PlaneWall((0, 0, 0.2), (0, 0, 1), "C3"))
    walls.append(RectangleWall.from_corners(C1_CORNERS, "C1"))
    ws = WallSet(walls)
    assert len(ws) == 7 and ws.names[2] == "C3" and ws.index("C1") == 6
    points = np.concatenate([sample_points(rng, w, 20) for w in walls if np.all(np.isfinite(w.half_extents))])
    d, u = ws.distances_and_directions(points)
    c = ws.nearest_points(points)
    N = len(points)
    assert d.shape == (N, 7) and u.shape == (N, 7, 3) and c.shape == (N, 7, 3)
    for j, wall in enumerate(walls):
        dj, uj = wall.distance_and_direction(points)
        np.testing.assert_allclose(d[:, j], dj, rtol=0, atol=1e-13)
        np.testing.assert_allclose(u[:, j], uj, rtol=0, atol=1e-13)
        np.testing.assert_allclose(c[:, j], wall.nearest_point(points), rtol=0, atol=1e-13)
        np.testing.assert_allclose(ws.R_WC[j], wall.R_WC)
        np.testing.assert_allclose(ws.normals[j], wall.normal)


def test_wall_set_edge_cases():
    empty = WallSet([])
    d, u = empty.distances_and_directions(np.zeros((7, 3)))
    assert d.shape == (7, 0) and u.shape == (7, 0, 3)
    C1 = RectangleWall.from_corners(C1_CORNERS, "C1")
    with pytest.raises(ValueError, match=r"distinct.*'C1'"):
        WallSet([C1, RectangleWall.from_corners(C2_CORNERS, "C1")])
    with pytest.raises(TypeError, match="constraints walls"):
        WallSet([C1, "C2"])


# ---------------------------------------------------------------- Table I corner


def test_c1_and_c2_fence_their_corner_together():
    ws = WallSet(
        [RectangleWall.from_corners(C1_CORNERS, "C1"), RectangleWall.from_corners(C2_CORNERS, "C2")]
    )
    field = WallFieldParameters()
    # Points on the allowed side near the edge x = 0.5, z = 0.9.
    gx, gy, gz = np.meshgrid(
        np.linspace(0.5 - 0.04, 0.5 - 1e-4, 9), np.linspace(-0.9, 0.9, 5), np.linspace(0.9 - 0.04, 0.9 - 1e-4, 9)
    )
    points = np.column_stack([gx.ravel(), gy.ravel(), gz.ravel()])
    d, u = ws.distances_and_directions(points)
    assert np.all(d > 0)
    np.testing.assert_allclose(d[:, 0], 0.5 - points[:, 0], atol=1e-12)
    np.testing.assert_allclose(d[:, 1], 0.9 - points[:, 2], atol=1e-12)
    np.testing.assert_allclose(u[:, 0], np.broadcast_to([-1, 0, 0], (len(points), 3)), atol=1e-15)
    np.testing.assert_allclose(u[:, 1], np.broadcast_to([0, 0, -1], (len(points), 3)), atol=1e-15)
    # Both walls act, and the total pushes back into the L-shaped region along x and z.
    f = field.force(d, u)  # (N, 2, 3)
    assert np.all(np.linalg.norm(f, axis=-1) > 0)
    total = f.sum(axis=1)
    assert np.all(total[:, 0] < 0) and np.all(total[:, 2] < 0)
    np.testing.assert_allclose(total[:, 1], 0.0, atol=1e-12)
    # The forbidden sides are negative.
    d_bad, _ = ws.distances_and_directions(np.array([[0.52, 0.0, 0.5], [0.0, 0.0, 0.92]]))
    assert d_bad[0, 0] < 0 and d_bad[1, 1] < 0
