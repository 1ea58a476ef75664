"""The one thing every wall shape must answer: how far, and which way is out.

Conventions shared by all shapes (``rectangle.py`` says how a finite wall tracks its side):

- ``d`` is the signed distance, m, from a point to the wall: the Euclidean
  distance to the nearest point of the wall, negative when the point is on the
  forbidden side (behind the wall, within its extent).
- ``u`` is the unit vector, expressed in W, along which the repelling force
  acts: the gradient of ``d`` with respect to the point.  It points away from
  the nearest wall point when the point is beyond the wall's extent, and is the
  wall normal (towards the allowed side) in front of and behind the wall.

For a link's body (``wall_field: {contact: body}``) every shape also answers for
capsules (``capsule_distance``): the signed Euclidean distance between each
capsule and the wall, the capsule's point nearest the wall (the witness point the
field acts at) and the repelling direction, the gradient of that distance with
respect to a rigid translation of the capsule.
"""

from __future__ import annotations

from abc import ABC, abstractmethod

import numpy as np


def as_points(p_W) -> np.ndarray:
    """Points as a float array of shape (..., 3); ValueError for any other shape."""
    p = np.asarray(p_W, dtype=float)
    if p.ndim == 0 or p.shape[-1] != 3:
        raise ValueError(f"points must have shape (..., 3), got shape {p.shape}")
    return p


class Wall(ABC):
    """A virtual wall (a Cartesian constraint C_j of the paper).

    Subclasses precompute everything in their constructor and evaluate whole
    arrays of points at once; nothing is allocated per point.
    """

    def __init__(self, name: str):
        if not isinstance(name, str) or not name:
            raise ValueError(f"a wall needs a non-empty name, got {name!r}")
        self._name = name

    @property
    def name(self) -> str:
        """The wall's name, used in error messages and logs."""
        return self._name

    @abstractmethod
    def distance_and_direction(self, p_W: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Signed distance and repelling direction of points.

        Args:
            p_W: points in W, shape (..., 3), usually (N, 3), m.

        Returns:
            ``(d, u)``: ``d`` of shape (...) in m and ``u`` of shape (..., 3), unit
            vectors in W.
        """

    @abstractmethod
    def nearest_point(self, p_W: np.ndarray) -> np.ndarray:
        """The point of the wall nearest to each point, shape (..., 3), in W, m."""

    @abstractmethod
    def capsule_distance(self, a_W, b_W, radius):
        """Signed distance between K capsules and this wall.

        Args:
            a_W, b_W: (K, 3) end points of each capsule's axis segment, in W, m.
            radius: (K,) capsule radii, m.

        Returns:
            ``(d, p_W, u)``: ``d`` (K,) the signed distance, m: the Euclidean
            distance between the capsule and the wall's solid or plate, negative
            when the capsule penetrates (or is on the forbidden side of a plane);
            ``p_W`` (K, 3) the witness point on the capsule's surface, its point
            nearest the wall (its deepest point when penetrating), in W; ``u``
            (K, 3) the unit repelling direction in W, the gradient of ``d`` with
            respect to a rigid translation of the capsule (from the wall's
            nearest point towards ``p_W``).  ``d`` is continuous and 1-Lipschitz
            in the end points; ``u`` is continuous wherever ``d > 0``.  A thin
            wall with two faces (``RectangleWall``) takes the side state too.
        """

    def __repr__(self) -> str:
        return f"{type(self).__name__}({self._name!r})"
