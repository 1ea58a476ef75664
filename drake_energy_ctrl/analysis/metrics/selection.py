"""Where a run's constraints are: (point, wall) pairs, joint-limit zones, the desired point against the walls.

Everything here reads the run's ``RunModel`` (names, which wall acts on which
point, activation distances, the walls' shapes, the joint limits) and the log's
signals; nothing re-parses a scenario.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Mapping, Sequence

import numpy as np

from drake_energy_ctrl.constraints import WallSet
from drake_energy_ctrl.analysis.metrics.core import LogProblem, _check_finite, _signal

if TYPE_CHECKING:  # annotations only: read a run model, never build one here
    from drake_energy_ctrl.wiring.run_model import RunModel


def select_pairs(
    model: RunModel,
    links: Sequence[str] | None = None,
    walls: Sequence[str] | None = None,
) -> list[tuple[int, int]]:
    """Indices (point, wall) into ``wall_distance`` for the named points and walls.

    ``None`` selects all.  Pairs whose wall does not act on the point are left
    out: they are not constrained.
    """
    link_names, wall_names = list(model.point_names), list(model.wall_names)
    for given, known, what in ((links, link_names, "link"), (walls, wall_names, "wall")):
        for n in given or []:
            if n not in known:
                raise LogProblem(f"unknown {what} {n!r}; the run has {what}s {known}")
    li = [link_names.index(n) for n in links] if links is not None else range(len(link_names))
    wi = [wall_names.index(n) for n in walls] if walls is not None else range(len(wall_names))
    pairs = [(l, w) for w in wi for l in li if model.acts_on[l, w]]
    if not pairs:
        raise LogProblem(f"no constrained (link, wall) pair among links {links or 'all'} and walls {walls or 'all'}")
    return pairs


def _pair_label(model: RunModel, pair: tuple[int, int]) -> str:
    return f"{model.point_names[pair[0]]}/{model.wall_names[pair[1]]}"


def _pair_signal(log: Mapping, model: RunModel, key: str, pairs: Sequence[tuple[int, int]]) -> np.ndarray:
    """The (N, P, W) signal ``key`` with NaN or inf checked on the selected pairs only."""
    d = _signal(log, key, 3, finite=False)
    P, W = len(model.point_names), len(model.walls)
    if d.shape[1:] != (P, W):
        raise LogProblem(f"{key} has shape {d.shape}, expected (N, {P}, {W}) for the run's points and walls")
    _check_finite(log, key, np.stack([d[:, l, w] for l, w in pairs], axis=1))
    return d


def joint_zones(log: Mapping, model: RunModel) -> tuple[np.ndarray, np.ndarray]:
    """Distance to the nearer controller limit (N, 7, rad) and whether each joint is in its zone.

    A joint is in its zone when it is closer than its lower activation distance
    to its lower limit or closer than its upper one to its upper limit (from
    ``q``; without ``q``, ``joint_limit_distance`` below the smaller of the two).
    """
    limits = model.joint_limits
    if "joint_limit_distance" in log:
        dist = _signal(log, "joint_limit_distance", 2)
    else:
        q = _signal(log, "q", 2)
        dist = np.minimum(q - limits.q_lower, limits.q_upper - q)
    if dist.shape[1] != limits.num_joints:
        raise LogProblem(f"joint_limit_distance has shape {dist.shape}, expected (N, {limits.num_joints})")
    if "q" in log:
        q = _signal(log, "q", 2)
        zone = (q - limits.q_lower < limits.q_activation_lower) | (limits.q_upper - q < limits.q_activation_upper)
        return dist, zone
    return dist, dist < np.minimum(limits.q_activation_lower, limits.q_activation_upper)


def desired_wall_state(log: Mapping, model: RunModel, walls: Sequence[str] | None = None) -> dict:
    """Where the desired end-effector point is relative to the walls, per sample and wall.

    The desired point is *behind* a wall when the straight segment to it from
    the end effector, or from the end effector's start position (on the
    allowed side), passes through that wall, or when it is behind the
    rectangle itself.  This reads the corner of two walls that meet along an
    edge (C1 and C2) right: a desired point beyond both edges is behind neither
    rectangle, yet the robot must cross one of them to reach it.  It is *in the
    zone* of a wall when it is behind it or closer to it than the activation
    distance.  The end effector is *through* a wall when the segment from its
    start position to it passes the wall, or its own signed distance (with its
    side followed around edges, ``WallSet.signed_distance_history``) is <= 0.
    (Walls that a path could go around within a straight line of the start are
    not read right; the paper's walls are 2 m wide.)

    Returns a dict with ``names`` (W), ``behind``, ``in_zone`` and
    ``ee_through`` (N, W bool), ``distance`` and ``ee_distance`` (N, W, signed
    distance of the desired point and of the end effector to each wall, m) and
    ``plane_distance`` (N, W, of the desired point to each wall's plane, m).
    """
    pe = _signal(log, "ee_position", 2)
    pd = _signal(log, "ee_desired_position", 2)
    names = list(walls) if walls is not None else list(model.wall_names)
    if not names:
        raise LogProblem("the run has no walls to measure the desired point against")
    missing = [n for n in names if n not in model.wall_names]
    if missing:
        raise LogProblem(f"the run has no wall(s) {missing}; it has {list(model.wall_names)}")
    shapes = [model.wall(n).shape for n in names]
    dist = np.stack([s.distance_and_direction(pd)[0] for s in shapes], axis=1)
    plane = np.stack([s.plane_distance(pd) for s in shapes], axis=1)
    start = np.broadcast_to(pe[0], pe.shape)
    behind = np.stack([s.segments_cross(pe, pd) | s.segments_cross(start, pd) for s in shapes], axis=1) | (dist < 0)
    ee_dist = WallSet(shapes).signed_distance_history(pe[:, None, :])[:, 0, :]
    ee_through = np.stack([s.segments_cross(start, pe) for s in shapes], axis=1) | (ee_dist <= 0)
    x = model.activation_distances(names)
    return {
        "names": names,
        "ee_distance": ee_dist,
        "ee_through": ee_through,
        "behind": behind,
        "in_zone": behind | (dist < x),
        "distance": dist,
        "plane_distance": plane,
    }
