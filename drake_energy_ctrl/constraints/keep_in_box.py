"""A box the robot must stay inside: ``shape: !KeepInBox {center, size, rpy, edge_radius}``.

``d`` is the distance from inside to the box's boundary (negative outside),
``u`` its gradient, pointing into the box.  The exact distance from inside to
a box's faces has a ridge on the planes that bisect its edges: there the
nearest face changes and ``u`` turns by 90 degrees at once, so near an inner
edge (within the activation distance of two faces) the force of eqs. 17-20
would jump.  The box's inner edges and corners are therefore rounded with the
radius ``edge_radius`` (m, default 0.05, Table I's activation distance):
with B' the box shrunk by ``edge_radius`` on every side,

    d = edge_radius - sdf_B'(p),     u = -grad sdf_B'(p)

which is the distance from inside to the boundary of B' grown by
``edge_radius`` (the box with rounded edges, inside the box itself: the
robot is kept a little further in near the edges, never less).  ``d`` is
continuous and 1-Lipschitz, and outside B' (within ``edge_radius`` of the
boundary) ``u`` is continuous, because the distance to a convex set is
continuously differentiable outside it.  The ridges are left inside B', where
``d >= edge_radius``: with an ``edge_radius`` of at least the wall's
activation distance the field is zero there, and continuous everywhere (the
scenario loader refuses a smaller one: ``KeepInBox.validate_activation``).

A capsule's distance is ``min_s d(a + s (b - a)) - r``; ``sdf_B'`` is convex
along the segment, so the minimum is at one of its two ends.  When the two
ends are equally close to different faces the witness changes ends and ``u``
turns (a link lying across an inner edge touches two faces at once); ``d``
stays continuous.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from drake_energy_ctrl.constraints.base import as_points
from drake_energy_ctrl.constraints.solid import SolidWall, box_sdf, finite_point, finite_sizes, rotation_from_rpy
from drake_energy_ctrl.common.validation import ConfigError


class KeepInBoxWall(SolidWall):
    """The inside of a box of edge lengths ``size`` centred at ``center``, rotated by ``R_WC``, edges rounded."""

    def __init__(self, center, size, R_WC, edge_radius, name: str):
        w = f"wall {name!r}"
        c = finite_point(center, f"{w}: the centre")
        s = finite_sizes(size, w)
        rho = float(edge_radius)
        if not np.isfinite(rho) or rho <= 0.0 or rho >= 0.5 * s.min():
            raise ValueError(
                f"{w}: the edge_radius must be a finite number > 0 m and below half the smallest size "
                f"({0.5 * s.min():g} m), got {edge_radius!r}"
            )
        self._size, self._rho = s, rho
        self._h_inner = 0.5 * s - rho
        super().__init__(name, c, R_WC)

    @property
    def size(self) -> np.ndarray:
        return self._size

    @property
    def half_extents(self) -> np.ndarray:
        """Half the edge lengths, (3,), m (as Drake's and Meshcat's ``Box`` take them doubled)."""
        return 0.5 * self._size

    @property
    def edge_radius(self) -> float:
        return self._rho

    def _sdf(self, x):
        d, g = box_sdf(x, self._h_inner)
        return self._rho - d, -g

    def capsule_distance(self, a_W, b_W, radius):
        """Signed distance of K capsules to the boundary from inside (``Wall`` interface); see the module docstring."""
        a, b = as_points(a_W), as_points(b_W)
        r = np.asarray(radius, dtype=float)
        da, ua = self.distance_and_direction(a)
        db, ub = self.distance_and_direction(b)
        at_a = da <= db
        d = np.where(at_a, da, db)
        u = np.where(at_a[:, None], ua, ub)
        end = np.where(at_a[:, None], a, b)
        return d - r, end - r[:, None] * u, u

    def segments_cross(self, pa_W, pb_W, tol: float = 0.0) -> np.ndarray:
        """Per segment: does the straight segment from ``pa_W`` (inside) to ``pb_W`` come within ``tol`` of leaving?"""
        pa, pb = as_points(pa_W), as_points(pb_W)
        inside = self.distance_and_direction(pa)[0] >= 0.0
        return inside & (self.distance_and_direction(pb)[0] < tol)


@dataclass
class KeepInBox:
    """A box to stay inside: a scenario's ``shape: !KeepInBox {center, size, rpy, edge_radius}``.

    ``center``: its centre in W, m; ``size``: edge lengths along its axes, m;
    ``rpy``: roll, pitch, yaw of its axes in W, rad; ``edge_radius``: the
    rounding of its inner edges and corners, m, at least the wall's activation
    distance for a continuous field (module docstring).
    """

    center: list[float] = field(default_factory=list)
    size: list[float] = field(default_factory=list)
    rpy: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])
    edge_radius: float = 0.05

    def validate(self, name: str = "wall") -> None:
        """Raise ``ConfigError`` naming ``center``, ``size``, ``rpy`` or ``edge_radius``."""
        try:
            self.build(name)
        except ValueError as e:
            raise ConfigError(f"{_field_of(str(e))}: {e}") from None

    def validate_activation(self, activation_distance: float) -> None:
        """Raise ``ConfigError`` (``edge_radius``) unless the rounding covers the wall's activation distance, m."""
        if self.edge_radius < activation_distance:
            raise ConfigError(
                f"edge_radius: {self.edge_radius!r} m is below the wall's activation distance {activation_distance!r} m; "
                f"near an inner edge the force would turn at once where two faces are equally near: make it at least "
                f"{activation_distance!r} m"
            )

    def build(self, name: str) -> KeepInBoxWall:
        """The wall (``KeepInBoxWall``); ``ValueError`` naming the wall if a field is wrong."""
        R = rotation_from_rpy(self.rpy, f"wall {name!r}")
        return KeepInBoxWall(self.center, self.size, R, self.edge_radius, name)


def _field_of(message: str) -> str:
    for name in ("edge_radius", "rpy", "size"):
        if name in message:
            return name
    return "center"
