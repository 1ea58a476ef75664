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
[0, 1].  Along a segment ``sdf`` is a convex function of ``s``, so the
minimiser is found by bisection on the sign of its slope ``g . (b - a)`` (a
subgradient, also at kinks), ``BISECTION_STEPS`` times: the bracket is then
below 1e-14 of the segment, and ``d`` is the smaller of the values at the
bracket and at the two ends.  As the minimum over ``s`` of a function that is
1-Lipschitz in the point, the capsule's ``d`` is continuous and 1-Lipschitz in
``(a, b)``, and ``u = g`` at the minimiser is its gradient with respect to a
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
        lo, hi = np.zeros(len(a)), np.ones(len(a))
        for _ in range(BISECTION_STEPS):
            m = 0.5 * (lo + hi)
            _, g = self._sdf(a + m[:, None] * v)
            rising = np.sum(g * v, axis=-1) > 0.0
            hi = np.where(rising, m, hi)
            lo = np.where(rising, lo, m)
        s = np.stack([np.zeros(len(a)), 0.5 * (lo + hi), np.ones(len(a))], axis=1)  # (K, 3 candidates)
        x = a[:, None, :] + s[..., None] * v[:, None, :]
        d_all, g_all = self._sdf(x)
        best = np.argmin(d_all, axis=1)[:, None]
        d = np.take_along_axis(d_all, best, axis=1)[:, 0]
        x_best = np.take_along_axis(x, best[..., None], axis=1)[:, 0]
        u_local = np.take_along_axis(g_all, best[..., None], axis=1)[:, 0]
        u = u_local @ self._R_WC.T
        axis_point = x_best @ self._R_WC.T + self._p_WC
        return d - r, axis_point - r[:, None] * u, u
