"""The one thing every wall shape must answer: how far, and which way is out.

Conventions shared by all shapes (``rectangle.py`` says how a finite wall tracks its side):

- ``d`` is the signed distance, m, from a point to the wall: the Euclidean
  distance to the nearest point of the wall, negative when the point is on the
  forbidden side (behind the wall, within its extent).
- ``u`` is the unit vector, expressed in W, along which the repelling force
  acts: the gradient of ``d`` with respect to the point.  It points away from
  the nearest wall point when the point is beyond the wall's extent, and is the
  wall normal (towards the allowed side) in front of and behind the wall.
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

    def __repr__(self) -> str:
        return f"{type(self).__name__}({self._name!r})"
