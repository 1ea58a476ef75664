"""A solid box the robot must stay out of: ``shape: !Box {center, size, rpy}``.

In the box's frame C (origin at its ``center``, axes rotated by ``rpy``, rad),
with half-sizes ``h = size / 2``, a point at local coordinates x has::

    q = |x| - h                        (componentwise)
    d = |max(q, 0)|    outside          the Euclidean distance to the box
    d = max_i q_i      inside           minus the depth below the nearest face

and ``u`` the gradient of ``d``: the direction from the nearest point of the
box (outside), the nearest face's outward normal (inside).  ``d`` is
continuous and 1-Lipschitz everywhere; outside the box (where the field acts)
``u`` is continuous too, around every edge and corner, because the distance
to a convex solid is continuously differentiable outside it.  So the
saturated field of eqs. 17-20 on ``d`` has no jump anywhere a point can reach
without penetrating.  Capsules (body contact) are measured by
``solid.SolidWall.capsule_distance`` on the closed-form candidates of
``solid.box_segment_candidates``: exact, with no iteration.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from drake_energy_ctrl.constraints.solid import (
    SolidWall,
    box_sdf,
    box_sdf_value,
    box_segment_candidates,
    finite_point,
    finite_sizes,
    rotation_from_rpy,
)
from drake_energy_ctrl.common.validation import ConfigError


class BoxWall(SolidWall):
    """A keep-out box of edge lengths ``size`` (3, m) centred at ``center`` (3, m, in W), rotated by ``R_WC``."""

    def __init__(self, center, size, R_WC, name: str):
        w = f"wall {name!r}"
        c = finite_point(center, f"{w}: the centre")
        self._size = finite_sizes(size, w)
        self._h = 0.5 * self._size
        super().__init__(name, c, R_WC)

    @property
    def size(self) -> np.ndarray:
        """Edge lengths along the box's axes, m."""
        return self._size

    @property
    def half_extents(self) -> np.ndarray:
        """Half the edge lengths, (3,), m (as Drake's and Meshcat's ``Box`` take them doubled)."""
        return 0.5 * self._size

    _SMOOTH_PIECES_SOLVED = True

    def _sdf(self, x):
        return box_sdf(x, self._h)

    def _sdf_value(self, x):
        return box_sdf_value(x, self._h)

    def _segment_candidates(self, a, v):
        return box_segment_candidates(a, v, self._h)


@dataclass
class Box:
    """A keep-out box: a scenario's ``shape: !Box {center, size, rpy}``.

    ``center``: its centre in W, m; ``size``: edge lengths along its axes, m;
    ``rpy``: roll, pitch, yaw of its axes in W, rad (default: aligned with W).
    """

    center: list[float] = field(default_factory=list)
    size: list[float] = field(default_factory=list)
    rpy: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])

    def validate(self, name: str = "wall") -> None:
        """Raise ``ConfigError`` naming ``center``, ``size`` or ``rpy``."""
        try:
            self.build(name)
        except ValueError as e:
            raise ConfigError(f"{_field_of(str(e))}: {e}") from None

    def build(self, name: str) -> BoxWall:
        """The wall (``BoxWall``); ``ValueError`` naming the wall if a field is wrong."""
        R = rotation_from_rpy(self.rpy, f"wall {name!r}")
        return BoxWall(self.center, self.size, R, name)


def _field_of(message: str) -> str:
    for name in ("rpy", "size"):
        if name in message:
            return name
    return "center"
