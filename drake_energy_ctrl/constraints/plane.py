"""An unbounded plane wall: the degenerate rectangle with infinite half-extents.

Every point is within its extent, so ``d = n . (p - point)`` (negative behind
the plane) and ``u = n`` everywhere.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from drake_energy_ctrl.constraints.rectangle import RectangleWall
from drake_energy_ctrl.common.validation import ConfigError


class PlaneWall(RectangleWall):
    """A plane through ``point`` whose unit normal points into the allowed half-space.

    Args:
        point: a point of the plane in W, shape (3,), m.
        normal: normal in W towards the allowed side, shape (3,); any nonzero
            length (it is normalised).
        name: the wall's name.
    """

    def __init__(self, point, normal, name: str):
        w = f"wall {name!r}"
        p = np.asarray(point, dtype=float)
        n = np.asarray(normal, dtype=float)
        if p.shape != (3,) or not np.all(np.isfinite(p)):
            raise ValueError(f"{w}: the plane's point must be 3 finite numbers, got {point!r}")
        if n.shape != (3,) or not np.all(np.isfinite(n)):
            raise ValueError(f"{w}: the plane's normal must be 3 finite numbers, got {normal!r}")
        length = float(np.linalg.norm(n))
        if length < 1e-12:
            raise ValueError(f"{w}: the plane's normal must be nonzero, got {n.tolist()}")
        n = n / length
        # Complete (a1, a2, n) to a right-handed frame, starting from the world
        # axis least aligned with n.
        helper = np.eye(3)[int(np.argmin(np.abs(n)))]
        a1 = np.cross(helper, n)
        a1 /= np.linalg.norm(a1)
        a2 = np.cross(n, a1)
        super().__init__(p, np.column_stack([a1, a2, n]), (np.inf, np.inf), name)


@dataclass
class Plane:
    """An unbounded plane wall: a scenario's ``shape: !Plane {point, normal}``.

    ``point``: a point of the plane in W, m; ``normal``: towards the allowed
    side, any nonzero length.
    """

    point: list[float] = field(default_factory=list)
    normal: list[float] = field(default_factory=list)

    def validate(self, name: str = "wall") -> None:
        """Raise ``ConfigError`` naming ``point`` or ``normal``; ``name`` names the wall in the message."""
        try:
            self.build(name)
        except ValueError as e:
            raise ConfigError(f"{'normal' if 'normal' in str(e) else 'point'}: {e}") from None

    def build(self, name: str) -> PlaneWall:
        """The wall (``PlaneWall``); ``ValueError`` naming the wall if the point or normal is wrong."""
        return PlaneWall(self.point, self.normal, name)
