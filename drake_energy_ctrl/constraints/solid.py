"""What the solid wall shapes share: a frame, a signed distance function, and capsules by convex minimisation.

A solid shape (``box.BoxWall``, ``cylinder.CylinderWall``, and, turned inside
out, ``keep_in_box.KeepInBoxWall``) is described by its signed distance
function in its own frame C (origin ``p_WC``, orientation ``R_WC``)::

    sdf(x) -> (d, g)     d: signed distance of local points x to the surface, m
                         (negative inside), g: a unit (sub)gradient of d

For a convex solid, ``sdf`` is a convex, 1-Lipschitz function, continuously
differentiable outside the solid: the repelling direction ``u = g`` of a point
in front of it is continuous, also around its edges and corners, so the
saturated field of eqs. 17-20 on ``d`` is continuous there.

A capsule (a link's body: segment ``a``-``b`` swept by a ball of radius
``r``) is at the signed distance ``min_s sdf(a + s (b - a)) - r``, s in
[0, 1].  Along a segment ``sdf`` is a convex, piecewise smooth function of
``s``, so its minimum lies at an end, at a kink, or at a stationary point of
one smooth piece.  A shape lists those it knows in closed form
(``_segment_candidates``: every kink, and the stationary points it can solve);
the smallest ``sdf`` among them is the minimum when every piece is solved
(the box), and otherwise brackets it to the one piece between the two
candidates round the best, searched by ``_search_piece`` (the cylinder: Newton
beyond a rim).  A shape that lists none is bisected on the sign of the slope
``g . (b - a)`` (a subgradient, also at kinks), ``BISECTION_STEPS`` times.  As
the minimum over ``s`` of a function that is 1-Lipschitz in the point, the
capsule's ``d`` is continuous and 1-Lipschitz in ``(a, b)``, and ``u = g`` at
the minimiser is its gradient with respect to a
rigid translation of the capsule (Danskin's theorem).
"""

from __future__ import annotations

import numpy as np

from drake_energy_ctrl.constraints.base import Wall, as_points

#: Bisection steps on the segment parameter: 2**-48 < 4e-15 of the segment's length.
BISECTION_STEPS = 48


def rotation_from_rpy(rpy, what: str) -> np.ndarray:
    """The rotation matrix of roll-pitch-yaw angles (rad, Drake's ``RollPitchYaw`` convention)."""
    from pydrake.math import RollPitchYaw

    angles = np.asarray(rpy, dtype=float)
    if angles.shape != (3,) or not np.all(np.isfinite(angles)):
        raise ValueError(f"{what}: rpy must be 3 finite angles (rad), got {rpy!r}")
    return RollPitchYaw(angles).ToRotationMatrix().matrix()


def frame_with_z(axis, what: str) -> np.ndarray:
    """A right-handed rotation whose third column is the unit ``axis`` (any nonzero length)."""
    z = np.asarray(axis, dtype=float)
    if z.shape != (3,) or not np.all(np.isfinite(z)) or np.linalg.norm(z) < 1e-12:
        raise ValueError(f"{what}: the axis must be 3 finite numbers, not all zero, got {axis!r}")
    z = z / np.linalg.norm(z)
    helper = np.eye(3)[int(np.argmin(np.abs(z)))]
    x = np.cross(helper, z)
    x /= np.linalg.norm(x)
    return np.column_stack([x, np.cross(z, x), z])


def finite_point(value, what: str) -> np.ndarray:
    """3 finite numbers as a read-only array; ValueError naming ``what`` otherwise."""
    p = np.asarray(value, dtype=float)
    if p.shape != (3,) or not np.all(np.isfinite(p)):
        raise ValueError(f"{what} must be 3 finite numbers, got {value!r}")
    p.setflags(write=False)
    return p


def finite_sizes(value, what: str) -> np.ndarray:
    """3 finite edge lengths > 0 as a read-only array; ValueError naming ``what`` otherwise."""
    s = np.asarray(value, dtype=float)
    if s.shape != (3,) or not np.all(np.isfinite(s)) or np.any(s <= 0.0):
        raise ValueError(f"{what}: the size must be 3 finite lengths > 0 m, got {value!r}")
    s.setflags(write=False)
    return s


def box_sdf(x: np.ndarray, h: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Signed distance of local points ``x`` (..., 3) to the box ``|x_i| <= h_i`` and its unit gradient.

    Outside: the Euclidean distance to the box and the direction from its
    nearest point.  Inside: minus the distance to the nearest face and that
    face's outward normal (the first such face on a tie).
    """
    sign = np.where(x >= 0.0, 1.0, -1.0)
    q = np.abs(x) - h
    out = np.maximum(q, 0.0)
    out_norm = np.sqrt(np.sum(out * out, axis=-1))
    k = np.argmax(q, axis=-1)
    q_max = np.take_along_axis(q, k[..., None], axis=-1)[..., 0]
    outside = out_norm > 0.0
    d = np.where(outside, out_norm, q_max)
    face = np.zeros_like(x)
    np.put_along_axis(face, k[..., None], 1.0, axis=-1)
    g = sign * np.where(outside[..., None], out / np.where(outside, out_norm, 1.0)[..., None], face)
    return d, g


def _box_subsets() -> tuple[np.ndarray, np.ndarray]:
    """Masks (26, 3) and signs (26, 3) of every non-empty set of box axes with a sign each."""
    masks, signs = [], []
    for m in range(1, 8):
        mask = np.array([(m >> i) & 1 for i in range(3)], dtype=float)
        for sg in range(8):
            sign = np.array([1.0 if (sg >> i) & 1 else -1.0 for i in range(3)])
            if np.any((sign < 0) & (mask == 0)):
                continue  # one sign per unused axis only
            masks.append(mask)
            signs.append(sign)
    return np.array(masks), np.array(signs)


_MASKS, _SIGNS = _box_subsets()
_PAIRS = np.array([(0, 1), (0, 2), (1, 2)])
_PAIR_SIGNS = np.array([(1, 1), (1, -1), (-1, 1), (-1, -1)], dtype=float)


def box_sdf_value(x: np.ndarray, h: np.ndarray) -> np.ndarray:
    """``box_sdf``'s distance alone."""
    q = np.abs(x) - h
    out = np.maximum(q, 0.0)
    out_norm = np.sqrt(np.sum(out * out, axis=-1))
    return np.where(out_norm > 0.0, out_norm, np.max(q, axis=-1))


def box_segment_candidates(a: np.ndarray, v: np.ndarray, h: np.ndarray) -> np.ndarray:
    """Every parameter s (K, 49) at which ``box_sdf(a + s v)`` can have its minimum over a line.

    Along a line the box's signed distance is convex and piecewise smooth: outside,
    piecewise ``sqrt`` of a quadratic (the axes beyond the box, each with its sign);
    inside, piecewise linear (the nearest face).  Its minimum lies at a kink (a
    coordinate crossing ``+-h_i`` or 0, or two faces equally near inside) or at the
    stationary point of one outside piece: all of them in closed form here.
    """
    faces = (np.concatenate([h, -h])[None, :] - np.concatenate([a, a], axis=1)) / np.concatenate([v, v], axis=1)
    zeros = -a / v
    i, j = _PAIRS[:, 0], _PAIRS[:, 1]
    si, sj = _PAIR_SIGNS[:, 0][None, None, :], _PAIR_SIGNS[:, 1][None, None, :]
    num = (h[i] - h[j])[None, :, None] - (si * a[:, i, None] - sj * a[:, j, None])
    ties = (num / (si * v[:, i, None] - sj * v[:, j, None])).reshape(len(a), 12)
    vm = v[:, None, :] * _MASKS[None]
    stationary = -np.sum(vm * (a[:, None, :] - _SIGNS[None] * h), axis=-1) / np.sum(vm * v[:, None, :], axis=-1)
    return np.concatenate([faces, zeros, ties, stationary], axis=1)


class SolidWall(Wall):
    """A wall given by a signed distance function in its own frame; subclasses define ``_sdf``.

    ``distance_and_direction``, ``nearest_point`` and ``capsule_distance``
    (module docstring) follow from ``_sdf``.  A solid has one side, so it needs
    none of the side state of a thin rectangle.
    """

    def __init__(self, name: str, p_WC: np.ndarray, R_WC: np.ndarray):
        super().__init__(name)
        self._p_WC = np.array(p_WC, dtype=float)
        self._R_WC = np.array(R_WC, dtype=float)
        self._p_WC.setflags(write=False)
        self._R_WC.setflags(write=False)

    @property
    def p_WC(self) -> np.ndarray:
        """Origin of the shape's frame in W (its centre), m."""
        return self._p_WC

    @property
    def R_WC(self) -> np.ndarray:
        """Orientation of the shape's frame in W (columns: its axes)."""
        return self._R_WC

    def _sdf(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        raise NotImplementedError

    def _sdf_value(self, x: np.ndarray) -> np.ndarray:
        """``_sdf`` without the gradient (a shape may give a leaner one for the candidates)."""
        return self._sdf(x)[0]

    def _local(self, p_W: np.ndarray) -> np.ndarray:
        return (p_W - self._p_WC) @ self._R_WC

    def distance_and_direction(self, p_W, side=None):
        """Signed distance ``d`` (...) in m and repelling direction ``u`` (..., 3) in W; ``side`` is unused."""
        d, g = self._sdf(self._local(as_points(p_W)))
        return d, g @ self._R_WC.T

    def nearest_point(self, p_W) -> np.ndarray:
        """The point of the shape's surface nearest to each point, (..., 3), m."""
        p = as_points(p_W)
        d, u = self.distance_and_direction(p)
        return p - d[..., None] * u

    def plane_distance(self, p_W) -> np.ndarray:
        """For a solid: the signed distance to its surface (it has no plane), m."""
        return self.distance_and_direction(p_W)[0]

    def segments_cross(self, pa_W, pb_W, tol: float = 0.0) -> np.ndarray:
        """Per segment: does the straight segment from ``pa_W`` (outside) to ``pb_W`` come within ``tol`` of entering?"""
        pa, pb = as_points(pa_W), as_points(pb_W)
        shape = np.broadcast_shapes(pa.shape, pb.shape)
        pa, pb = np.broadcast_to(pa, shape).reshape(-1, 3), np.broadcast_to(pb, shape).reshape(-1, 3)
        d_min = self.capsule_distance(pa, pb, np.zeros(len(pa)))[0]
        outside = self.distance_and_direction(pa)[0] >= 0.0
        return (outside & (d_min < tol)).reshape(shape[:-1])

    def _segment_candidates(self, a: np.ndarray, v: np.ndarray) -> np.ndarray:
        """Parameters s (K, M) along local segments ``a + s v`` among which the minimiser of ``sdf`` lies.

        The default is none: ``capsule_distance`` then bisects.  A shape that knows
        every kink of ``sdf`` along a line and the stationary points of its smooth
        pieces in closed form returns them (with ``_SMOOTH_PIECES_SOLVED``); one that
        knows the kinks only returns them, and the piece between the two
        candidates around the best one is searched.
        """
        return np.zeros((len(a), 0))

    #: Whether ``_segment_candidates`` includes the stationary points of every smooth piece.
    _SMOOTH_PIECES_SOLVED = False

    def _slope(self, a, v, s):
        return np.sum(self._sdf(a + s[..., None] * v)[1] * v, axis=-1)

    def _bisect(self, a, v):
        lo, hi = np.zeros(len(a)), np.ones(len(a))
        for _ in range(BISECTION_STEPS):
            m = 0.5 * (lo + hi)
            rising = self._slope(a, v, m) > 0.0
            hi = np.where(rising, m, hi)
            lo = np.where(rising, lo, m)
        return 0.5 * (lo + hi)[:, None]

    def _search_piece(self, a, v, s, best):
        """The minimiser on the smooth piece next to the best candidate s (K, M): by default bisection on the slope.

        A shape overrides this with a faster search of its own pieces
        (``cylinder.CylinderWall``: Newton's steps beyond a rim).
        """
        K = len(a)
        s_best = s[np.arange(K), best]
        below = np.maximum(np.where(s < s_best[:, None], s, -np.inf).max(axis=1), 0.0)
        above = np.minimum(np.where(s > s_best[:, None], s, np.inf).min(axis=1), 1.0)
        left = self._slope(a, v, s_best) > 0.0
        lo, hi = np.where(left, below, s_best), np.where(left, s_best, above)
        for _ in range(BISECTION_STEPS):
            m = 0.5 * (lo + hi)
            rising = self._slope(a, v, m) > 0.0
            hi = np.where(rising, m, hi)
            lo = np.where(rising, lo, m)
        return 0.5 * (lo + hi)[:, None]

    def capsule_distance(self, a_W, b_W, radius):
        """Signed distance between K capsules and this solid (``Wall`` interface for body contact).

        Args:
            a_W, b_W: (K, 3) end points of each capsule's axis segment, in W, m.
            radius: (K,) capsule radii, m.

        Returns:
            ``(d, p_W, u)``: ``d`` (K,) signed distance, m (negative when the
            capsule penetrates); ``p_W`` (K, 3) the capsule's surface point
            nearest the solid (deepest when penetrating); ``u`` (K, 3) the unit
            repelling direction, the gradient of ``d`` under a translation.
        """
        a, b = self._local(as_points(a_W)), self._local(as_points(b_W))
        r = np.asarray(radius, dtype=float)
        v = b - a
        K = len(a)
        with np.errstate(divide="ignore", invalid="ignore"):
            s = self._segment_candidates(a, v)
        # fmin/fmax drop NaN (no such kink): it becomes an end of the segment.
        s = np.concatenate([np.zeros((K, 1)), np.ones((K, 1)), np.fmax(np.fmin(s, 1.0), 0.0)], axis=1)
        if s.shape[1] == 2:
            s = np.concatenate([s, self._bisect(a, v)], axis=1)
        elif not self._SMOOTH_PIECES_SOLVED:
            d_c = self._sdf_value(a[:, None, :] + s[..., None] * v[:, None, :])
            with np.errstate(divide="ignore", invalid="ignore"):  # a degenerate step falls back to bisection
                s = np.concatenate([s, self._search_piece(a, v, s, np.argmin(d_c, axis=1))], axis=1)
        rows = np.arange(K)
        s_best = s[rows, np.argmin(self._sdf_value(a[:, None, :] + s[..., None] * v[:, None, :]), axis=1)]
        x_best = a + s_best[:, None] * v
        d, u_local = self._sdf(x_best)
        u = u_local @ self._R_WC.T
        axis_point = x_best @ self._R_WC.T + self._p_WC
        return d - r, axis_point - r[:, None] * u, u
