"""Many walls of any shape on many points at once: ``WallSet``.

The rectangles and planes of a set are stacked into one ``_StackedRectangles``
(``rectangle.py``) and the keep-out spheres into centre and radius arrays, so a
tick evaluates each kind in one compiled call (``kernels.walls``); other shapes
answer for themselves.  The side state of each (point, wall) pair and its update
(``sides_after``) are those of ``rectangle.py``.
"""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np

from drake_energy_ctrl.constraints.base import Wall, as_points
from drake_energy_ctrl.constraints.rectangle import RectangleWall, _StackedRectangles
from drake_energy_ctrl.constraints.sphere import SphereWall
from drake_energy_ctrl.kernels.walls import capsules_spheres, kernel_array, points_rectangles, points_spheres


class WallSet:
    """W walls of any shape evaluated on N points at once.

    Args:
        walls: ``constraints`` walls (``RectangleWall``, ``PlaneWall``, or any
            other ``Wall`` with ``R_WC`` and a vectorised
            ``distance_and_direction``) with distinct names (possibly none).

    The frames of the rectangles and planes are stacked into arrays here, once,
    and evaluated together; other shapes answer for themselves and fill their
    columns.  Evaluation allocates only the numpy result arrays.
    """

    def __init__(self, walls: Iterable[Wall]):
        walls = tuple(walls)
        for wall in walls:
            if not isinstance(wall, Wall):
                raise TypeError(f"WallSet takes constraints walls (e.g. RectangleWall, PlaneWall), got {wall!r}")
        names = [w.name for w in walls]
        duplicates = sorted({n for n in names if names.count(n) > 1})
        if duplicates:
            raise ValueError(f"wall names must be distinct, but {duplicates} appear more than once")
        self._walls = walls
        self._names = tuple(names)
        rect = [i for i, w in enumerate(walls) if isinstance(w, RectangleWall)]
        self._rect = np.array(rect, dtype=int)
        self._others = tuple((i, w) for i, w in enumerate(walls) if not isinstance(w, RectangleWall))
        # Keep-out spheres have compiled kernels too; the remaining shapes answer for themselves.
        self._sph = np.array([i for i, w in self._others if isinstance(w, SphereWall)], dtype=int)
        self._sph_c = np.array([walls[i].center for i in self._sph], dtype=float).reshape(-1, 3)
        self._sph_r = np.array([walls[i].radius for i in self._sph], dtype=float)
        self._rest = tuple((i, w) for i, w in self._others if not isinstance(w, SphereWall))
        rects = [walls[i] for i in rect]
        self._stack = _StackedRectangles(
            np.array([w.p_WC for w in rects], dtype=float).reshape(-1, 3),
            np.array([w.R_WC for w in rects], dtype=float).reshape(-1, 3, 3),
            np.array([w.half_extents for w in rects], dtype=float).reshape(-1, 2),
        )
        R_WC = np.array([w.R_WC for w in walls], dtype=float).reshape(-1, 3, 3)
        self._R_WC = R_WC
        self._R_WC.setflags(write=False)
        # Rows a1, a2, n of every wall, component-major, for the wall-frame products.
        self._A3 = np.ascontiguousarray(np.transpose(R_WC, (2, 0, 1)))  # (3, W, 3): A3[c, w] = R_WC[w][:, c]
        self._A3_flat = self._A3.reshape(3 * len(walls), 3)

    @property
    def walls(self) -> tuple[Wall, ...]:
        return self._walls

    @property
    def names(self) -> tuple[str, ...]:
        return self._names

    @property
    def R_WC(self) -> np.ndarray:
        """Orientations of the wall frames, shape (W, 3, 3); for a rectangle the columns are a1, a2, n."""
        return self._R_WC

    @property
    def normals(self) -> np.ndarray:
        """The third axis of every wall frame, (W, 3): the unit normal into the allowed side of a rectangle or plane."""
        return self._R_WC[:, :, 2]

    def __len__(self) -> int:
        return len(self._walls)

    def __iter__(self):
        return iter(self._walls)

    def index(self, name: str) -> int:
        """Column of the wall called ``name`` in the results."""
        return self._names.index(name)

    @property
    def has_edges(self) -> bool:
        """Whether any wall is a bounded rectangle, so that a point's side can change (planes, spheres: never)."""
        return self._stack.bounded

    def distances_and_directions(self, p_W, side=None) -> tuple[np.ndarray, np.ndarray]:
        """Signed distances and repelling directions of N points to all walls.

        Args:
            p_W: points in W, shape (N, 3) (or any (..., 3)), m.
            side: the side state of each (point, wall) pair, +1 or -1,
                broadcastable to (N, W); None: every point on the allowed face.
                See the module docstring and ``sides_after``.

        Returns:
            ``d`` of shape (N, W), m, and ``u`` of shape (N, W, 3), unit vectors in W.
        """
        p = as_points(p_W)
        if not self._others:
            return self._stack.distances_and_directions(p, side)
        W = len(self._walls)
        d = np.empty(p.shape[:-1] + (W,))
        u = np.empty(p.shape[:-1] + (W, 3))
        if self._rect.size:
            s = None if side is None else np.broadcast_to(side, d.shape)[..., self._rect]
            d[..., self._rect], u[..., self._rect, :] = self._stack.distances_and_directions(p, s)
        for i, wall in self._others:
            d[..., i], u[..., i, :] = wall.distance_and_direction(p)
        return d, u

    def sides_after(self, p_W, side) -> np.ndarray:
        """The side state of N points after a step to ``p_W`` (N, 3): ``sign(z)`` beyond an edge, else ``side``.

        Returns shape (N, W).  Start every pair at +1 (the allowed face) and apply
        this after every step: that makes ``d`` continuous around edges.
        """
        p = as_points(p_W)
        out = np.array(np.broadcast_to(side, p.shape[:-1] + (len(self._walls),)), dtype=float)
        if self._rect.size:
            out[..., self._rect] = self._stack.sides_after(p, out[..., self._rect])
        return out

    def signed_distance_history(self, p_W) -> np.ndarray:
        """Signed distances of T samples of N points, (T, N, 3), to all walls, with the side tracked: (T, N, W).

        Every pair starts on the allowed face; its side is the sign of its last
        sample beyond an edge (the same rule as ``sides_after`` step by step), so
        a log of positions gives the distances the controller saw.
        """
        p = as_points(p_W)
        ds, dt, z = self._stack.offsets(p)  # (T, N, rectangles)
        beyond = ((ds != 0.0) | (dt != 0.0)) & (z != 0.0)
        T = p.shape[0]
        idx = np.where(beyond, np.arange(T).reshape((T,) + (1,) * (beyond.ndim - 1)), -1)
        last = np.maximum.accumulate(idx, axis=0)  # last sample beyond an edge, -1 if none yet
        signs = np.take_along_axis(np.sign(z), np.maximum(last, 0), axis=0)
        side = np.ones(p.shape[:-1] + (len(self._walls),))
        if self._rect.size:
            side[..., self._rect] = np.where(last >= 0, signs, 1.0)
        return self.distances_and_directions(p, side)[0]

    def planar_distances_and_directions(self, p_W: np.ndarray, side=None):
        """``distances_and_directions`` transposed to walls x points, ``u`` in the wall frames: the fast path.

        Args:
            p_W: points in W, a float array of shape (N, 3), m (not checked).
            side: side state, broadcastable to (W, N) (note: walls first), or None.

        Returns:
            ``d`` of shape (W, N), m, ``u_C`` of shape (3, W, N): the components
            of ``u`` along the axes of each wall's frame (``sum_over_walls_in_world``
            and ``in_wall_frames`` convert), and the side state after this
            step, (W, N).
        """
        if not self._others:
            return self._stack.planar_distances_and_directions(p_W, side)
        W, N = len(self._walls), p_W.shape[0]
        d, e = np.empty((W, N)), np.empty((3, W, N))
        s = np.array(np.broadcast_to(1.0 if side is None else side, (W, N)), dtype=float)
        if self._rect.size:
            d[self._rect], e[:, self._rect], s[self._rect] = self._stack.planar_distances_and_directions(
                p_W, s[self._rect]
            )
        for i, wall in self._others:
            d_i, u_i = wall.distance_and_direction(p_W)
            d[i] = d_i
            e[:, i] = (u_i @ self._R_WC[i]).T
        return d, e, s

    def capsule_distances(self, a_W: np.ndarray, b_W: np.ndarray, radius: np.ndarray, side=None, spread_below=None):
        """K capsules against all walls, walls first: the body-contact fast path.

        Args:
            a_W, b_W: (K, 3) float arrays, the capsules' axis end points in W, m (not checked).
            radius: (K,) radii, m.
            side: side state (W, K) of the rectangles' pairs (+1, -1, 0 undecided), or None.
            spread_below: (W,) m, or None: see Returns.

        Returns:
            ``d`` (W, K) m, witness points ``p_W`` (W, K, 3) and unit directions ``u_W``
            (W, K, 3), both in W, and the side after this step (W, K).  With ``spread_below``
            (a field's reach per wall) also where each pair's force acts (W, K, 3): for the
            rectangles and planes the witness point spread along an axis that lies (nearly) flat,
            so that the moment arm never jumps (``kernels.walls._spread_lambda``); for the other
            shapes the witness point.
        """
        if not self._others:
            return self._stack.capsule_distances(a_W, b_W, radius, side, spread_below)
        W, K = len(self._walls), a_W.shape[0]
        d, p, u = np.empty((W, K)), np.empty((W, K, 3)), np.empty((W, K, 3))
        s = np.array(np.broadcast_to(1.0 if side is None else side, (W, K)), dtype=float)
        p_rect = None
        if self._rect.size:
            below = None if spread_below is None else np.asarray(spread_below, dtype=float)[self._rect]
            d[self._rect], p[self._rect], u[self._rect], s[self._rect], *p_rect = self._stack.capsule_distances(
                a_W, b_W, radius, s[self._rect], below
            )
        if self._sph.size:
            S = self._sph.size
            d_s, p_s, u_s = np.empty((S, K)), np.empty((S, K, 3)), np.empty((S, K, 3))
            capsules_spheres(
                np.ascontiguousarray(a_W, dtype=float),
                np.ascontiguousarray(b_W, dtype=float),
                kernel_array(radius),
                self._sph_c,
                self._sph_r,
                d_s,
                p_s,
                u_s,
            )
            d[self._sph], p[self._sph], u[self._sph] = d_s, p_s, u_s
        for i, wall in self._rest:
            d[i], p[i], u[i] = wall.capsule_distance(a_W, b_W, radius)[:3]
        if spread_below is None:
            return d, p, u, s
        p_app = p.copy()  # the other shapes' force acts at their witness point
        if p_rect:
            p_app[self._rect] = p_rect[0]
        return d, p, u, s, p_app

    def point_distances_in_world(self, p_W: np.ndarray, side=None):
        """N points against all walls, walls first, directions in W: the origins-contact path of the wall field.

        Args:
            p_W: (N, 3) float array of points in W, m.
            side: side state (W, N) (+1, -1), or None (+1 everywhere).

        Returns:
            ``d`` (W, N) m, unit directions ``u_W`` (W, N, 3) and the side after this step (W, N);
            rectangles, planes and spheres on the compiled kernels (``kernels.walls``).
        """
        p_W = np.ascontiguousarray(p_W, dtype=float)
        W, N = len(self._walls), p_W.shape[0]
        use_side = side is not None
        s = np.ones((W, N)) if side is None else np.array(np.broadcast_to(side, (W, N)), dtype=float)
        if not self._others:
            d, u, s_new = np.empty((W, N)), np.empty((W, N, 3)), np.empty((W, N))
            st = self._stack
            points_rectangles(p_W, st.axes, st.offset_rows, st.half, s, use_side, d, u, s_new)
            return d, u, s_new
        d, u = np.empty((W, N)), np.empty((W, N, 3))
        if self._rect.size:
            R = self._rect.size
            d_r, u_r, s_r = np.empty((R, N)), np.empty((R, N, 3)), np.empty((R, N))
            st = self._stack
            points_rectangles(
                p_W, st.axes, st.offset_rows, st.half, np.ascontiguousarray(s[self._rect]), use_side, d_r, u_r, s_r
            )
            d[self._rect], u[self._rect], s[self._rect] = d_r, u_r, s_r
        if self._sph.size:
            S = self._sph.size
            d_s, u_s = np.empty((S, N)), np.empty((S, N, 3))
            points_spheres(p_W, self._sph_c, self._sph_r, d_s, u_s)
            d[self._sph], u[self._sph] = d_s, u_s
        for i, wall in self._rest:
            d[i], u[i] = wall.distance_and_direction(p_W)
        return d, u, s

    def sum_over_walls_in_world(self, vectors_C: np.ndarray) -> np.ndarray:
        """``sum_w R_WC[w] @ vectors_C[:, w, k]``: (3, W, N) wall-frame vectors to (N, 3) sums in W (one product)."""
        return vectors_C.reshape(3 * len(self._walls), -1).T @ self._A3_flat

    def in_wall_frames(self, vectors_W: np.ndarray) -> np.ndarray:
        """(N, 3) vectors in W to their (3, W, N) components in every wall frame (one product)."""
        return self._A3 @ vectors_W.T

    def nearest_points(self, p_W) -> np.ndarray:
        """Nearest point of each wall to each point, shape (N, W, 3), in W, m."""
        p = as_points(p_W)
        if not self._others:
            return self._stack.nearest_points(p)
        out = np.empty(p.shape[:-1] + (len(self._walls), 3))
        if self._rect.size:
            out[..., self._rect, :] = self._stack.nearest_points(p)
        for i, wall in self._others:
            out[..., i, :] = wall.nearest_point(p)
        return out
