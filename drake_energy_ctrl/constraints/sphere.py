"""A solid sphere the robot must stay out of: ``shape: !Sphere {center, radius}``.

For a point p, centre c and radius r::

    d = |p - c| - r          (negative inside the sphere: a penetration)
    u = (p - c) / |p - c|    (radially out, inside and outside)

``d`` is the Euclidean distance to the sphere's surface, continuous and
1-Lipschitz everywhere, and ``u`` its gradient, so the repelling field of
eqs. 17-20 on it is continuous and conservative outside the centre.  A sphere
has one side, so it needs none of the side state a thin wall has.  At the
centre itself (where ``u`` is undefined) ``u`` is +z.

The wall frame of a sphere (for ``WallSet``'s wall-frame fast path) is the
world frame at the centre: ``R_WC = I``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from drake_energy_ctrl.constraints.base import Wall, as_points
from drake_energy_ctrl.common.validation import ConfigError


class SphereWall(Wall):
    """A keep-out sphere of radius ``radius`` (m, > 0) centred at ``center`` (3 numbers, m, in W)."""

    def __init__(self, center, radius, name: str):
        super().__init__(name)
        c = np.asarray(center, dtype=float)
        if c.shape != (3,) or not np.all(np.isfinite(c)):
            raise ValueError(f"wall {name!r}: the centre must be 3 finite numbers, got {center!r}")
        r = float(radius)
        if not np.isfinite(r) or r <= 0:
            raise ValueError(f"wall {name!r}: the radius must be a finite number > 0 m, got {radius!r}")
        c.setflags(write=False)
        self._c, self._r = c, r
        self._R_WC = np.eye(3)
        self._R_WC.setflags(write=False)

    @property
    def center(self) -> np.ndarray:
        return self._c

    @property
    def radius(self) -> float:
        return self._r

    @property
    def p_WC(self) -> np.ndarray:
        """Origin of the sphere's frame in W: its centre, m."""
        return self._c

    @property
    def R_WC(self) -> np.ndarray:
        """Orientation of the sphere's frame: the world's (identity)."""
        return self._R_WC

    def distance_and_direction(self, p_W, side=None):
        """Signed distance ``d`` (...) to the surface, m, and the outward direction ``u`` (..., 3); ``side`` is unused."""
        offset = as_points(p_W) - self._c
        dist = np.sqrt(np.sum(offset * offset, axis=-1))
        at_centre = dist == 0.0
        u = offset / np.where(at_centre, 1.0, dist)[..., None]
        u[at_centre] = (0.0, 0.0, 1.0)
        return dist - self._r, u

    def nearest_point(self, p_W) -> np.ndarray:
        """The point of the sphere's surface nearest to each point, (..., 3), m."""
        d, u = self.distance_and_direction(p_W)
        return as_points(p_W) - d[..., None] * u

    def capsule_distance(self, a_W, b_W, radius):
        """Signed distance of K capsules to the sphere (``Wall.capsule_distance``).

        The capsule's nearest axis point to the centre is ``q`` (the projection
        clipped to the segment), so ``d = |q - c| - R - r``, ``u = (q - c) / |q - c|``
        and the witness point is ``q - r u``.  Returns ``(d, p_W, u)``.
        """
        a, b = as_points(a_W).reshape(-1, 3), as_points(b_W).reshape(-1, 3)
        r = np.broadcast_to(np.asarray(radius, dtype=float), a.shape[:1])
        e = b - a
        length2 = np.vecdot(e, e)
        lam = np.vecdot(self._c - a, e) / np.where(length2 > 0.0, length2, 1.0)
        q = a + np.minimum(np.maximum(lam, 0.0), 1.0)[:, None] * e
        d, u = self.distance_and_direction(q)
        return d - r, q - r[:, None] * u, u

    def segments_cross(self, pa_W, pb_W, tol: float = 0.0) -> np.ndarray:
        """Per segment: does the straight segment from ``pa_W`` (outside) to ``pb_W`` enter the sphere?"""
        pa, pb = as_points(pa_W), as_points(pb_W)
        ab = pb - pa
        length2 = np.sum(ab * ab, axis=-1)
        s = np.clip(np.sum((self._c - pa) * ab, axis=-1) / np.where(length2 > 0, length2, 1.0), 0.0, 1.0)
        closest = pa + s[..., None] * ab
        outside = self.distance_and_direction(pa)[0] >= 0
        return outside & (np.linalg.norm(closest - self._c, axis=-1) < self._r + tol)

    def plane_distance(self, p_W) -> np.ndarray:
        """For a sphere: the signed distance to its surface (it has no plane), m."""
        return self.distance_and_direction(p_W)[0]


@dataclass
class Sphere:
    """A keep-out sphere: a scenario's ``shape: !Sphere {center, radius}`` (m, in W)."""

    center: list[float] = field(default_factory=list)
    radius: float = 0.0

    def validate(self, name: str = "wall") -> None:
        """Raise ``ConfigError`` naming ``center`` or ``radius``."""
        try:
            self.build(name)
        except ValueError as e:
            raise ConfigError(f"{'radius' if 'radius' in str(e) else 'center'}: {e}") from None

    def build(self, name: str) -> SphereWall:
        """The wall (``SphereWall``); ``ValueError`` naming the wall if the centre or radius is wrong."""
        return SphereWall(self.center, self.radius, name)
