"""Rectangular walls, one at a time or many stacked into one vectorised set.

A rectangle wall C has a frame: origin ``p_WC`` at its centre, orientation
``R_WC`` whose columns are the in-plane axes ``a1``, ``a2`` and the normal ``n``
(pointing into the allowed half-space), and half-extents ``(h1, h2)`` along
``a1`` and ``a2``.  In that frame a point has coordinates ``(s, t, z)``; its
nearest wall point is ``(clip(s, -h1, h1), clip(t, -h2, h2), 0)`` and the offset
to it is ``(ds, dt, z)``.

Distance and side (the paper's d: the shortest Euclidean distance between the
point and the constraint).  A finite wall has two faces, and which one a point
is on is *state* of each (point, wall) pair, ``side`` = +1 (the allowed face,
where every point starts) or -1 (the back face):

- beyond an edge or corner (``(ds, dt) != 0``): ``d = |(ds, dt, z)| > 0``, ``u``
  is that offset normalised (it points away from the nearest edge point), and
  the side becomes ``sign(z)``: a point that goes around the edge to the back
  is on the back face from then on;
- over the rectangle (``ds = dt = 0``): ``d = side * z`` and ``u = side * n``.
  The side does not change here, so a point that crosses the plane within the
  extent has penetrated (``d < 0``) and ``u`` still points back to its own face.

So ``d`` and ``u`` are continuous everywhere a point can go without passing
through the plate: around edges and corners, and into the extent from behind,
where the back face repels the point away from the wall, never through it.
(Taking the side from the plane alone made ``d`` jump from +x to -x when a
point behind the plane slid into the extent, and the field threw the arm.)
Without a side (``side=None``) every point is taken to be on the allowed face,
which is right for any point that has never been around an edge, e.g. a start
pose.  ``u`` is the gradient of ``d`` wherever ``d`` is differentiable.

A plane is the same rectangle with infinite half-extents (``ds = dt = 0``
everywhere, so its side is always +1), so planes and rectangles share this
one code path (``PlaneWall`` in ``plane.py``).

``_StackedRectangles`` stacks the frames of R rectangles into arrays once, so
that N points against them cost one (N, 3) x (3, 3R) product and a few
elementwise operations on (N, R) arrays; ``WallSet`` (``wall_set.py``) holds
walls of every shape on top of it, and ``sides_after`` is the state update.  Capsules
(link bodies) against rectangles and planes: ``capsule_plate.py``, with the
same side state generalised from points to segments.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Optional

import numpy as np

from drake_energy_ctrl.constraints.base import Wall, as_points
from drake_energy_ctrl.kernels.walls import capsules_rectangles, kernel_array
from drake_energy_ctrl.common.validation import ConfigError

#: Default tolerance, m, for corner sets: planarity, equal opposite sides and
#: right angles (measured as how far a corner sits from where a right angle puts
#: it).  A virtual wall accurate to a millimetre is what a scenario means.
CORNER_TOLERANCE = 1e-3


class _StackedRectangles:
    """Frames of W rectangles as arrays, and the distance kernel on them."""

    __slots__ = (
        "W",
        "A",
        "offset",
        "axes",
        "h1",
        "h2",
        "A3",
        "A3_flat",
        "offset3",
        "h3",
        "neg_h3",
        "bounded",
        "offset_rows",
        "half",
        "_no_spread",
    )

    def __init__(self, p_WC: np.ndarray, R_WC: np.ndarray, half_extents: np.ndarray):
        W = p_WC.shape[0]
        self.W = W
        # axes[w] has rows a1, a2, n of wall w (i.e. R_WC[w].T).
        self.axes = np.ascontiguousarray(np.transpose(R_WC, (0, 2, 1)))
        # Local coordinates of a point p: A @ p - offset, all walls at once.
        self.A = np.ascontiguousarray(self.axes.reshape(3 * W, 3))
        # The same, component-major: A3[c, w] is row c (a1, a2 or n) of wall w.
        self.A3 = np.ascontiguousarray(self.axes.transpose(1, 0, 2))  # (3, W, 3)
        self.A3_flat = self.A3.reshape(3 * W, 3)
        self.offset = np.einsum("wjk,wk->wj", self.axes, p_WC).reshape(3 * W)
        self.h1 = np.ascontiguousarray(half_extents[:, 0])
        self.h2 = np.ascontiguousarray(half_extents[:, 1])
        self.offset3 = np.ascontiguousarray(self.offset.reshape(W, 3).T[:, :, None])  # (3, W, 1)
        self.h3 = np.ascontiguousarray(np.asarray(half_extents, dtype=float).T[:, :, None])  # (2, W, 1)
        self.neg_h3 = -self.h3
        # The same frames for the compiled capsule kernel: (W, 3) offsets and (W, 2) half-extents.
        self.offset_rows = np.ascontiguousarray(self.offset.reshape(W, 3))
        self.half = np.array(half_extents, dtype=float).reshape(W, 2)  # a writable copy (one kernel specialisation)
        self._no_spread = np.full(W, -np.inf)
        # Whether any wall has an edge (a side that can change); planes have none.
        self.bounded = bool(np.any(np.isfinite(half_extents)))

    def offsets(self, p_W: np.ndarray):
        """Offset (ds, dt, z) from the nearest wall point, in wall coordinates."""
        local = p_W @ self.A.T
        local -= self.offset
        local = local.reshape(p_W.shape[:-1] + (self.W, 3))
        s, t, z = local[..., 0], local[..., 1], local[..., 2]
        # s - clip(s, -h1, h1), written without np.clip (slow on small arrays).
        ds = np.maximum(s - self.h1, 0.0)
        ds += np.minimum(s + self.h1, 0.0)
        dt = np.maximum(t - self.h2, 0.0)
        dt += np.minimum(t + self.h2, 0.0)
        return ds, dt, z

    def to_world(self, ds, dt, z) -> np.ndarray:
        """Vectors with wall coordinates (ds, dt, z), expressed in W, shape (..., W, 3)."""
        shape = ds.shape + (3,)
        if self.W == 0:
            return np.zeros(shape)
        v = np.empty(shape)
        v[..., 0] = ds
        v[..., 1] = dt
        v[..., 2] = z
        # One (M, 3) x (3, 3) product per wall: far cheaper than broadcasting.
        v = v.reshape(-1, self.W, 3).transpose(1, 0, 2)
        return np.matmul(v, self.axes).transpose(1, 0, 2).reshape(shape)

    def distances_and_directions(self, p_W: np.ndarray, side=None):
        """(N..., W) distances and (N..., W, 3) directions in W; ``side`` broadcasts to (N..., W)."""
        ds, dt, z = self.offsets(p_W)
        dist = np.sqrt(ds * ds + dt * dt + z * z)
        # Over the rectangle; dist == 0 can only be an underflow at an edge.
        on_patch = ((ds == 0.0) & (dt == 0.0)) | (dist == 0.0)
        s = 1.0 if side is None else side
        d = np.where(on_patch, s * z, dist)
        # On the patch ds = dt = 0 (or underflow-small), so u is side * n there.
        inv = 1.0 / np.where(on_patch, 1.0, dist)
        u_W = self.to_world(ds * inv, dt * inv, np.where(on_patch, s, z * inv))
        return d, u_W

    def sides_after(self, p_W: np.ndarray, side) -> np.ndarray:
        """The side state after a step to ``p_W``: ``sign(z)`` beyond an edge, else unchanged; (N..., W)."""
        ds, dt, z = self.offsets(p_W)
        beyond = ((ds != 0.0) | (dt != 0.0)) & (z != 0.0)
        return np.where(beyond, np.sign(z), side)

    def planar_distances_and_directions(self, p_W: np.ndarray, side=None):
        """``distances_and_directions`` in wall-major planes, ``u`` left in each wall's frame.

        ``side`` broadcasts to (W, N).  Returns ``d`` (W, N), ``u_C`` (3, W, N): the
        components of ``u`` along a1, a2 and n of each wall, one contiguous (W, N)
        plane per component, and the side state after this step (W, N), which is
        ``side`` itself for walls without edges.  The same numbers (to round-off)
        as ``distances_and_directions`` in about half the numpy calls, and on
        contiguous planes (three times faster for 100 walls x 100 points).
        """
        e = self.A3 @ p_W.T  # (3, W, N): (s, t, z) of every point in every wall frame
        e -= self.offset3
        st = e[:2]
        st -= np.minimum(np.maximum(st, self.neg_h3), self.h3)  # (ds, dt, z): offset from the nearest point
        dist = np.sqrt(np.vecdot(e, e, axis=0))
        beyond = np.logical_or(st[0], st[1])
        z = e[2]
        s = 1.0 if side is None else side
        if self.bounded:
            s = np.where(beyond & (z != 0.0), np.sign(z), s)
        on_patch = ~beyond | (dist == 0.0)
        d = np.where(on_patch, s * z, dist)
        e *= 1.0 / np.where(on_patch, 1.0, dist)
        np.copyto(e[2], s, where=on_patch)
        return d, e, s

    def nearest_points(self, p_W: np.ndarray) -> np.ndarray:
        ds, dt, z = self.offsets(p_W)
        return p_W[..., None, :] - self.to_world(ds, dt, z)

    def capsule_distances(self, a_W: np.ndarray, b_W: np.ndarray, radius: np.ndarray, side=None, spread_below=None):
        """K capsules (end points (K, 3), radii (K,)) against all W walls.

        The rule of ``capsule_plate.segment_plate``, compiled (``kernels.walls.capsules_rectangles``).

        Returns ``d`` (W, K), the witness points ``p_W`` (W, K, 3), the directions ``u_W``
        (W, K, 3) in W and the side after this step (W, K); with ``spread_below`` ((W,) m, a
        field's reach per wall) also where each pair's force acts (W, K, 3): the witness point
        spread along an axis that lies (nearly) flat (``kernels.walls._spread_lambda``).
        """
        W, K = self.W, a_W.shape[0]
        d, q, u_W, s = np.empty((W, K)), np.empty((W, K, 3)), np.empty((W, K, 3)), np.empty((W, K))
        p_app = np.empty((W, K, 3))
        use_side = side is not None
        side = self._ones(K) if side is None else np.ascontiguousarray(side, dtype=float)
        below = self._no_spread if spread_below is None else kernel_array(spread_below)
        capsules_rectangles(
            np.ascontiguousarray(a_W, dtype=float),
            np.ascontiguousarray(b_W, dtype=float),
            kernel_array(radius),
            self.axes,
            self.offset_rows,
            self.half,
            side,
            use_side,
            d,
            q,
            u_W,
            s,
            p_app,
            below,
        )
        if spread_below is None:
            return d, q, u_W, s
        return d, q, u_W, s, p_app

    def _ones(self, K: int) -> np.ndarray:
        return np.ones((self.W, K))


def _check_frame(name: str, p_WC, R_WC, half_extents):
    p_WC = np.asarray(p_WC, dtype=float)
    R_WC = np.asarray(R_WC, dtype=float)
    half_extents = np.asarray(half_extents, dtype=float)
    if p_WC.shape != (3,) or not np.all(np.isfinite(p_WC)):
        raise ValueError(f"wall {name!r}: the centre p_WC must be 3 finite numbers, got {p_WC!r}")
    if R_WC.shape != (3, 3) or not np.all(np.isfinite(R_WC)):
        raise ValueError(f"wall {name!r}: R_WC must be a finite 3x3 rotation matrix, got {R_WC!r}")
    if not np.allclose(R_WC.T @ R_WC, np.eye(3), atol=1e-9) or np.linalg.det(R_WC) < 0:
        raise ValueError(f"wall {name!r}: R_WC must be a rotation matrix (orthonormal, right-handed), got {R_WC!r}")
    if half_extents.shape != (2,) or np.any(np.isnan(half_extents)) or not np.all(half_extents > 0):
        raise ValueError(
            f"wall {name!r}: half_extents must be two numbers > 0 m (inf for unbounded), got {half_extents!r}"
        )
    return p_WC, R_WC, half_extents


class RectangleWall(Wall):
    """A planar rectangle that repels points on its allowed side.

    Args:
        p_WC: centre of the rectangle in W, shape (3,), m.
        R_WC: orientation, shape (3, 3); columns ``a1``, ``a2``, ``n`` with ``n``
            pointing into the allowed half-space.
        half_extents: ``(h1, h2)`` along ``a1`` and ``a2``, m; > 0, may be inf.
        name: the wall's name (e.g. ``"C1"``).

    Most scenarios build one with ``RectangleWall.from_corners``.
    """

    def __init__(self, p_WC, R_WC, half_extents, name: str):
        super().__init__(name)
        p_WC, R_WC, half_extents = _check_frame(name, p_WC, R_WC, half_extents)
        self._p_WC = p_WC
        self._R_WC = R_WC
        self._half_extents = half_extents
        for a in (p_WC, R_WC, half_extents):
            a.setflags(write=False)
        self._stack = _StackedRectangles(p_WC[None], R_WC[None], half_extents[None])

    @classmethod
    def from_corners(
        cls,
        corners,
        name: str,
        allowed_point=None,
        tol: float = CORNER_TOLERANCE,
    ) -> "RectangleWall":
        """A rectangle from its four corners in W.

        Args:
            corners: shape (4, 3), m, in order around the rectangle and listed
                counter-clockwise when seen from the allowed side, so that the
                normal (right-hand rule) points into the allowed half-space.
            name: the wall's name, used in error messages.
            allowed_point: optional point in W on the allowed side; if given,
                the normal is oriented towards it and the corners may be listed
                either way round.
            tol: tolerance, m, on planarity, equal opposite sides and right
                angles.

        Raises:
            ValueError: with one sentence naming the wall and what is wrong.
        """
        if not isinstance(name, str) or not name:
            raise ValueError(f"a wall needs a non-empty name, got {name!r}")
        w = f"wall {name!r}"
        try:
            c = np.asarray(corners, dtype=float)
        except (TypeError, ValueError):
            raise ValueError(f"{w}: corners must be 4 points of 3 numbers each, got {corners!r}") from None
        if c.shape != (4, 3):
            raise ValueError(f"{w}: corners must be 4 points of 3 coordinates each (shape (4, 3)), got shape {c.shape}")
        for k in range(4):
            if not np.all(np.isfinite(c[k])):
                raise ValueError(f"{w}: corner {k + 1} is not finite: {c[k].tolist()}")
        e = np.roll(c, -1, axis=0) - c  # e[k] runs from corner k+1 to corner k+2 (1-based)
        lengths = np.linalg.norm(e, axis=1)
        for k in range(4):
            if lengths[k] <= tol:
                raise ValueError(f"{w}: corners {k + 1} and {(k + 1) % 4 + 1} coincide, so the rectangle has zero area")
        n_raw = np.cross(e[0], e[1])
        if np.linalg.norm(n_raw) / lengths[1] <= tol:
            raise ValueError(f"{w}: corners 1-3 lie on one line, so the rectangle has zero area")
        n = n_raw / np.linalg.norm(n_raw)
        off = float(np.dot(c[3] - c[0], n))
        if abs(off) > tol:
            raise ValueError(
                f"{w}: corners are not a planar rectangle: corner 4 is {abs(off):.3g} m off the plane of corners 1-3"
            )
        for i, j in ((0, 2), (1, 3)):
            if abs(lengths[i] - lengths[j]) > tol:
                raise ValueError(
                    f"{w}: corners are not a rectangle: opposite sides {i + 1}-{i + 2} and {j + 1}-{(j + 1) % 4 + 1} "
                    f"are {lengths[i]:.4g} m and {lengths[j]:.4g} m long"
                )
        for k in range(4):
            incoming, outgoing = e[k - 1], e[k]
            cos = float(np.dot(incoming, outgoing)) / (lengths[k - 1] * lengths[k])
            if abs(cos) * max(lengths[k - 1], lengths[k]) > tol:
                angle = np.degrees(np.arccos(np.clip(-cos, -1.0, 1.0)))
                raise ValueError(
                    f"{w}: corners are not a rectangle: the angle at corner {k + 1} is {angle:.4g} deg, not 90"
                )
        # Best-fit frame: average opposite sides.
        side1 = 0.5 * (e[0] - e[2])
        side2 = 0.5 * (e[1] - e[3])
        a1 = side1 / np.linalg.norm(side1)
        side2 = side2 - np.dot(side2, a1) * a1
        a2 = side2 / np.linalg.norm(side2)
        n = np.cross(a1, a2)
        center = c.mean(axis=0)
        if allowed_point is not None:
            ap = np.asarray(allowed_point, dtype=float)
            if ap.shape != (3,) or not np.all(np.isfinite(ap)):
                raise ValueError(f"{w}: allowed_point must be 3 finite numbers, got {allowed_point!r}")
            side = float(np.dot(ap - center, n))
            if abs(side) <= tol:
                raise ValueError(f"{w}: allowed_point {ap.tolist()} lies in the plane of the wall, so it names no side")
            if side < 0:
                a2, n = -a2, -n
        half_extents = 0.5 * np.array([np.linalg.norm(side1), np.linalg.norm(0.5 * (e[1] - e[3]))])
        return cls(center, np.column_stack([a1, a2, n]), half_extents, name)

    @property
    def p_WC(self) -> np.ndarray:
        """Centre of the wall in W, shape (3,), m."""
        return self._p_WC

    @property
    def R_WC(self) -> np.ndarray:
        """Orientation of the wall frame, shape (3, 3); columns a1, a2, n."""
        return self._R_WC

    @property
    def normal(self) -> np.ndarray:
        """Unit normal n in W, pointing into the allowed half-space, shape (3,)."""
        return self._R_WC[:, 2]

    @property
    def half_extents(self) -> np.ndarray:
        """Half-extents (h1, h2) along a1 and a2, m (inf for a plane)."""
        return self._half_extents

    def corners(self) -> np.ndarray:
        """The four corners, shape (4, 3), counter-clockwise seen from the allowed side."""
        h1, h2 = self._half_extents
        if not np.all(np.isfinite(self._half_extents)):
            raise ValueError(f"wall {self.name!r} is unbounded and has no corners")
        a1, a2 = self._R_WC[:, 0], self._R_WC[:, 1]
        signs = np.array([[-1, -1], [1, -1], [1, 1], [-1, 1]], dtype=float)
        return self._p_WC + signs[:, :1] * h1 * a1 + signs[:, 1:] * h2 * a2

    def plane_distance(self, p_W) -> np.ndarray:
        """Signed distance (...) of points to the wall's plane, ignoring its extent, m (negative behind)."""
        return (as_points(p_W) - self._p_WC) @ self.normal

    def segments_cross(self, pa_W, pb_W, tol: float = 1e-9) -> np.ndarray:
        """Per segment (...): does the straight segment from ``pa_W`` to ``pb_W`` pass through the wall, front to back?

        True when ``pa_W`` is on or in front of the plane, ``pb_W`` behind it, and the
        point where the segment meets the plane lies on the rectangle (within ``tol``, m).
        """
        pa, pb = as_points(pa_W), as_points(pb_W)
        sa, sb = self.plane_distance(pa), self.plane_distance(pb)
        through = (sa >= 0) & (sb < 0)
        f = np.where(through, sa / np.where(through, sa - sb, 1.0), 0.0)
        hit = (pa + f[..., None] * (pb - pa) - self._p_WC) @ self._R_WC[:, :2]
        return through & np.all(np.abs(hit) <= self._half_extents + tol, axis=-1)

    def distance_and_direction(self, p_W):
        """Signed distance ``d`` (...) in m and direction ``u`` (..., 3) in W; see the module docstring."""
        d, u = self._stack.distances_and_directions(as_points(p_W))
        return d[..., 0], u[..., 0, :]

    def nearest_point(self, p_W):
        """Nearest point of the rectangle to each point, shape (..., 3), in W."""
        return self._stack.nearest_points(as_points(p_W))[..., 0, :]

    def capsule_distance(self, a_W, b_W, radius, side=None):
        """``Wall.capsule_distance`` of K capsules, with the side state (K,) (None: the allowed face).

        Returns ``(d, p_W, u, side)``: (K,), (K, 3), (K, 3) in W and the side after this step (K,).
        """
        a, b = as_points(a_W).reshape(-1, 3), as_points(b_W).reshape(-1, 3)
        r = np.broadcast_to(np.asarray(radius, dtype=float), a.shape[:1])
        s = None if side is None else np.asarray(side, dtype=float).reshape(1, -1)
        d, p, u, s = self._stack.capsule_distances(a, b, r, s)
        return d[0], p[0], u[0], s[0]


@dataclass
class Rectangle:
    """A finite rectangular wall: a scenario's ``shape: !Rectangle {corners, allowed_point}``.

    ``corners``: four points in W, m, in order around the rectangle and
    counter-clockwise seen from the allowed side (the normal, by the
    right-hand rule, points into it).  ``allowed_point``: optional, a point in
    W on the allowed side; the normal is oriented towards it, and the corners
    may then be listed either way round.
    """

    corners: list[list[float]] = field(default_factory=list)
    allowed_point: Optional[list[float]] = None

    def validate(self, name: str = "wall") -> None:
        """Raise ``ConfigError`` naming ``corners`` or ``allowed_point``; ``name`` names the wall in the message."""
        try:
            self.build(name)
        except ValueError as e:
            raise ConfigError(f"{'allowed_point' if 'allowed_point' in str(e) else 'corners'}: {e}") from None

    def build(self, name: str) -> RectangleWall:
        """The wall (``RectangleWall.from_corners``); ``ValueError`` naming the wall if the corners are wrong."""
        return RectangleWall.from_corners(self.corners, name, allowed_point=self.allowed_point)
