"""The geometry of body contact for ``WallFields``: distances, directions and witness points per (row, wall).

``WallFields`` (``terms/wall_fields.py``) acts on rows: with body contact the
link capsules (``body_geometry.LinkCapsules``), then the extra points.  For a
wall in ``body`` mode a capsule row's pair is the capsule against the wall
(``WallSet.capsule_distances``: signed distance, witness point on the capsule,
repelling direction); for a wall in ``origins`` mode it is the origin of the
capsule's link (the paper's point; only on the link's first capsule, so a
second capsule on a link does not count its origin twice).  Extra points are
points against every wall.  ``BodyContact.evaluate`` returns all pairs on one
(W, R) layout, walls first, with the point where each pair's force acts, so the
field, zone damping and the torque mapping treat every pair alike.  Within a
wall's reach (``reach``, its activation distance) a capsule's force on a
rectangle or plane acts at the witness point spread along an axis that lies
(nearly) flat (``kernels.walls._spread_lambda``): a capsule turning through
parallel to a wall would otherwise move its force from one end to the other
in one tick, a torque step of the force times the capsule's length.

Everything is built once here; per tick only numpy arrays are made.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from drake_energy_ctrl.constraints import WallSet


@dataclass(frozen=True)
class Row:
    """A row of the wall field: a capsule (``capsule`` its index) or a point (``p_LP`` on link ``link_index``)."""

    name: str
    link_index: int
    capsule: int | None = None
    p_LP: tuple[float, float, float] = (0.0, 0.0, 0.0)


def body_rows(points, capsules) -> list[Row]:
    """The rows with body contact: every capsule, then every point that is not a link origin."""
    rows = [Row(c.name, c.link_index, k) for k, c in enumerate(capsules.capsules)]
    rows += [Row(p.name, p.link_index, None, tuple(p.p_LP)) for p in points if any(p.p_LP)]
    return rows


class BodyContact:
    """Pairs of rows (capsules, extra points) and walls, each wall in ``body`` or ``origins`` mode.

    Args:
        walls: all walls of the field (``WallSet``).
        points: the field's constrained points (link origins, then extra points).
        capsules: the link capsules (``body_geometry.LinkCapsules``).
        body: (W,) bool, True for the walls in body mode.
        reach: (W,) m, each wall's activation distance (where its field acts), or None (the
            force at the witness point everywhere).
    """

    def __init__(self, walls: WallSet, points, capsules, body, reach=None):
        body = np.asarray(body, dtype=bool).reshape(len(walls))
        self.capsules = capsules
        self._radius = np.array(capsules.radius, dtype=float)  # writable: the kernels take it without a copy per tick
        self.rows = tuple(body_rows(points, capsules))
        R, K = len(self.rows), len(capsules)
        self.K = K
        self.body = body
        self.body_cols = np.flatnonzero(body)
        self.body_walls = WallSet([walls.walls[i] for i in self.body_cols])
        self.reach = (
            None if reach is None else np.array(np.broadcast_to(reach, (len(walls),)), dtype=float)[self.body_cols]
        )
        self.walls = walls
        first = np.zeros(R, bool)
        seen = set()
        for i, row in enumerate(self.rows):
            if row.capsule is None or row.link_index not in seen:
                first[i] = True
                seen.add(row.link_index)
        # Which pairs exist: body walls on capsule rows, origins walls on first capsules, every wall on points.
        is_capsule = np.array([r.capsule is not None for r in self.rows], dtype=bool)
        self.valid = body[:, None] | first[None, :]  # (W, R)
        self.link_index = np.array([r.link_index for r in self.rows], dtype=int)
        self.p_LP = np.array([r.p_LP for r in self.rows], dtype=float).reshape(R, 3)
        # The points evaluated on the point path: all rows when a wall is in origins mode, else the extra points.
        self.point_rows = np.arange(R) if not np.all(body) else np.flatnonzero(~is_capsule)
        self.has_edges = self.body_walls.has_edges
        self.capsules_only = bool(np.all(body)) and R == K

    def evaluate(self, kin, point_side=None, body_side=None):
        """All pairs at one kinematic state.

        Args:
            kin: ``KinematicsData``.
            point_side: (W, R) side state of the point pairs, or None.
            body_side: (Wb, K) side state of the capsule pairs of the body walls, or None.

        Returns:
            ``d`` (W, R) m, ``u`` (W, R, 3) unit directions in W, ``p`` (W, R, 3) where each
            pair's force acts (m, in W), the row positions (R, 3) (the link origin of a capsule
            row), the new point side (W, R) and the new body side (Wb, K).
        """
        W, R, K = len(self.walls), len(self.rows), self.K
        if self.capsules_only:  # every wall in body mode, no extra points: the capsule pairs are all
            a, b = self.capsules.in_world(kin.p_WL, kin.R_WL)
            d, p, u, new_body_side = self._capsules(a, b, body_side)
            return d, u, p, kin.p_WL[self.link_index], point_side, new_body_side
        p_rows = kin.p_WL[self.link_index] + np.matmul(kin.R_WL[self.link_index], self.p_LP[:, :, None])[:, :, 0]
        d = np.zeros((W, R))
        u = np.zeros((W, R, 3))
        p = np.broadcast_to(p_rows, (W, R, 3)).copy()
        new_point_side = np.ones((W, R)) if point_side is None else np.array(point_side, dtype=float)
        if self.point_rows.size:
            s = None if point_side is None else point_side[:, self.point_rows]
            d[:, self.point_rows], u[:, self.point_rows], new_point_side[:, self.point_rows] = (
                self.walls.point_distances_in_world(p_rows[self.point_rows], s)
            )
        new_body_side = body_side
        if self.body_cols.size:
            a, b = self.capsules.in_world(kin.p_WL, kin.R_WL)
            d_b, p_b, u_b, new_body_side = self._capsules(a, b, body_side)
            cols = self.body_cols
            d[cols, :K] = d_b
            p[cols, :K] = p_b
            u[cols, :K] = u_b
        return d, u, p, p_rows, new_point_side, new_body_side

    def _capsules(self, a, b, body_side):
        """Capsule pairs of the body walls: ``d``, where each force acts, ``u``, the new side."""
        if self.reach is None:
            return self.body_walls.capsule_distances(a, b, self._radius, body_side)
        d, _, u, side, p_app = self.body_walls.capsule_distances(a, b, self._radius, body_side, self.reach)
        return d, p_app, u, side
