"""The paper's claims as measured, pass/fail records over a run log.

Every scenario of ``/work/shared/design/experiments.md`` ends with the same
question: did the claims of the paper hold in this run?  Each function here
answers one of them for one run and returns a :class:`Claim` (what the paper
says, the value measured, the bound it is judged against, and why it passed or
failed).  A scenario file lists the claims it checks as data (see
:func:`evaluate_claims`), and :func:`write_metrics_json` stores the verdicts.

The run log
    ``log`` is a mapping of numpy arrays with N samples: ``time`` (N,), ``q``,
    ``v`` and the torque terms (N, 7), ``ee_position`` and
    ``ee_desired_position`` (N, 3), the scalars ``T``, ``U``, ``lambda``,
    ``beta``, ``P_motion``, ``E_total`` (N,), ``wall_distance`` and ``sigma``
    (N, L, W) with ``link_names`` (L) and ``wall_names`` (W), ``link_positions``
    (N, L, 3), ``joint_limit_distance`` (N, 7) and optionally ``hand_force``
    (N, H, 3) with ``hand_names``.  Names may be stored in the log or in
    ``meta``.

    ``meta`` holds ``E_max`` (J), ``activation_distance`` (m; one number, a
    list aligned with ``wall_names`` or a dict by wall name),
    ``joint_activation`` (rad; one number or 7), ``joint_lower`` /
    ``joint_upper`` (the controller's limits, rad), ``hard_lower`` /
    ``hard_upper`` (the model's limits, rad) and ``walls``: a list of dicts with
    ``name`` and either ``corners`` (4 x 3, counter-clockwise seen from the
    allowed side, as in controller.md section 4) or ``point`` and ``normal``
    (an unbounded plane, normal into the allowed side); a wall dict may list
    the ``links`` it acts on.

Conventions
    Joints are numbered 1-7 as in the paper (``joints: [2, 4, 6]``).  Lengths
    are in m, angles in rad, times in s, energies in J.

Claim kinds (for :func:`evaluate_claims`; every parameter is optional, and
``name`` overrides the default name shown first)

    ``min_wall_distance`` (min_wall_distance) links, walls: min signed distance > 0 m.
    ``energy_bound`` (energy_bound) slack=0.01: max E_total / E_max <= 1 + slack.
    ``reversals`` (reversals_walls / reversals_joints) links, walls | joints,
        h (1 mm / 0.01 rad), max_per_approach=2, still_window=0.5 s,
        use_desired_mask=True, require_approach=True.
    ``return_to_desired`` (return_time) tol=0.005 m, bound=5 s, release_time,
        walls, min_hold=0.5 s.
    ``tracking_offset`` (tracking_offset) walls, max_tangential (m, None = reported).
    ``sigma_rises`` (sigma_rises) links, walls, rel_tol=1e-6, require_entry=True.
    ``joint_limits`` (joint_limits) joints, touch_tol=1e-3 rad: margin >= 0, no hard stop.
    ``simultaneous_activity`` (simultaneous_walls / simultaneous_joints) links,
        walls | joints, min_duration=4 s.
    ``freely_movable`` (freely_movable) hands, max_force=20 N, settle=0.3 s,
        min_duration=1 s, spring_tol=1e-6: manual guidance, the hand force
        needed to move the robot where no constraint acts.

Failures, not exceptions
    A run that took minutes must still get its ``metrics.json``.  A problem with
    the *log* (a missing key, NaN or inf in a signal, an unknown link or wall
    name, no samples) gives a failed claim whose ``detail`` says what is wrong.
    A problem with the *specification* (an unknown ``kind``, an unknown
    parameter, a bound out of range) raises ``ValueError`` at once; call
    :func:`validate_claim_specs` when the scenario file is loaded to find those
    before the simulation runs.
"""

from __future__ import annotations

import dataclasses
import inspect
import json
import math
from pathlib import Path
from typing import Any, Callable, Iterable, Mapping, Sequence

import numpy as np

#: Hysteresis of the reversal count for walls (m) and joint limits (rad).
WALL_HYSTERESIS = 1e-3
JOINT_HYSTERESIS = 1e-2

#: The number of the first joint in specifications (the paper counts from 1).
FIRST_JOINT = 1


class LogProblem(Exception):
    """The log cannot support a claim (missing key, NaN, unknown name...).

    Metric functions turn it into a failed :class:`Claim`; it never escapes them.
    """


@dataclasses.dataclass
class Claim:
    """One claim of the paper, measured on one run.

    Attributes:
        name: short identifier, unique within a scenario (``"min_wall_distance"``).
        statement: the paper's claim in words, with the pass condition.
        value: the measured number (NaN when it could not be measured).
        bound: the number ``value`` is compared with.
        unit: unit of ``value`` and ``bound`` (``"m"``, ``"J/J"``, ``"s"``...).
        passed: whether the claim held.
        detail: one or two sentences: where, when, why it failed.
        relation: how ``value`` is compared with ``bound`` (``">"``, ``">="``,
            ``"<="``); for summaries, not written to ``metrics.json``.
        data: machine-readable extras (intervals, per-approach counts) for plots
            and tests; not written to ``metrics.json``.
    """

    name: str
    statement: str
    value: float
    bound: float
    unit: str
    passed: bool
    detail: str
    relation: str = "<="
    data: dict = dataclasses.field(default_factory=dict, repr=False)

    def to_dict(self) -> dict:
        """The claim as ``metrics.json`` stores it (non-finite numbers become null)."""
        return {
            "name": self.name,
            "statement": self.statement,
            "value": _json_number(self.value),
            "bound": _json_number(self.bound),
            "unit": self.unit,
            "passed": bool(self.passed),
            "detail": self.detail,
        }


def _json_number(x: float) -> float | None:
    x = float(x)
    return x if math.isfinite(x) else None


# ----------------------------------------------------------------------------
# Reading the log


def _signal(log: Mapping, key: str, ndim: int | None = None, *, finite: bool = True) -> np.ndarray:
    """``log[key]`` as a float array, or LogProblem saying what is wrong with it."""
    if key not in log:
        raise LogProblem(f"the log has no signal {key!r}")
    try:
        x = np.asarray(log[key], dtype=float)
    except (TypeError, ValueError) as exc:
        raise LogProblem(f"signal {key!r} is not numeric ({exc})") from None
    if ndim is not None and x.ndim != ndim:
        raise LogProblem(f"signal {key!r} has shape {x.shape}, expected {ndim} dimensions")
    if x.shape[0] == 0:
        raise LogProblem(f"signal {key!r} has no samples")
    if "time" in log and key != "time" and len(log["time"]) != x.shape[0]:
        raise LogProblem(f"signal {key!r} has {x.shape[0]} samples but time has {len(log['time'])}")
    if finite:
        _check_finite(log, key, x)
    return x


def _check_finite(log: Mapping, key: str, x: np.ndarray) -> np.ndarray:
    """LogProblem naming the first sample of ``x`` (a signal or a part of it) with NaN or inf."""
    bad = ~np.isfinite(x)
    if bad.any():
        rows = np.nonzero(bad.reshape(x.shape[0], -1).any(axis=1))[0]
        raise LogProblem(
            f"signal {key!r} has {rows.size} sample(s) with NaN or inf, the first at {_time_of(log, rows[0])}"
        )
    return x


def _time_of(log: Mapping, i: int) -> str:
    try:
        return f"t = {float(np.asarray(log['time'])[i]):.2f} s"
    except Exception:  # noqa: BLE001 - only used to word a message
        return f"sample {i}"


def _time(log: Mapping) -> np.ndarray:
    t = _signal(log, "time", 1)
    if t.size > 1 and np.any(np.diff(t) <= 0):
        raise LogProblem("time is not strictly increasing")
    return t


def _names(log: Mapping, meta: Mapping, key: str) -> list[str]:
    for source in (log, meta):
        if key in source and source[key] is not None:
            return [str(n) for n in np.atleast_1d(np.asarray(source[key]))]
    raise LogProblem(f"neither the log nor meta has {key!r}")


def _meta_number(meta: Mapping, key: str) -> float:
    if key not in meta:
        raise LogProblem(f"meta has no {key!r}")
    x = float(meta[key])
    if not math.isfinite(x):
        raise LogProblem(f"meta {key!r} is {x}")
    return x


def activation_distances(meta: Mapping, wall_names: Sequence[str]) -> np.ndarray:
    """Activation distance x of each wall (m), from ``meta['activation_distance']``.

    Accepts one number for all walls, a sequence aligned with ``wall_names`` or a
    dict keyed by wall name.
    """
    if "activation_distance" not in meta:
        raise LogProblem("meta has no 'activation_distance'")
    a = meta["activation_distance"]
    if isinstance(a, Mapping):
        missing = [w for w in wall_names if w not in a]
        if missing:
            raise LogProblem(f"meta 'activation_distance' has no entry for wall(s) {missing}")
        x = np.array([float(a[w]) for w in wall_names])
    else:
        x = np.atleast_1d(np.asarray(a, dtype=float))
        if x.size == 1:
            x = np.full(len(wall_names), float(x[0]))
        elif x.size != len(wall_names):
            raise LogProblem(
                f"meta 'activation_distance' has {x.size} entries for {len(wall_names)} walls"
            )
    if not np.all(np.isfinite(x) & (x > 0)):
        raise LogProblem(f"meta 'activation_distance' must be positive, got {x.tolist()}")
    return x


def joint_activations(meta: Mapping, key: str = "joint_activation") -> np.ndarray:
    """Joint-limit activation distance qJ per joint (rad), from ``meta[key]`` (one number or 7)."""
    if key not in meta:
        raise LogProblem(f"meta has no {key!r}")
    x = np.atleast_1d(np.asarray(meta[key], dtype=float))
    if x.size == 1:
        x = np.full(7, float(x[0]))
    if x.size != 7 or not np.all(np.isfinite(x) & (x > 0)):
        raise LogProblem(f"meta {key!r} must be one or 7 positive numbers, got {x.tolist()}")
    return x


def joint_zones(log: Mapping, meta: Mapping) -> tuple[np.ndarray, np.ndarray]:
    """Distance to the nearer controller limit (N, 7, rad) and whether each joint is in its zone.

    A joint is in its zone when it is closer than ``joint_activation`` to its
    lower limit or closer than ``joint_activation_upper`` (default: the same) to
    its upper limit.  Without ``q`` and the limits, ``joint_limit_distance <
    joint_activation`` is used.
    """
    dist = _joint_limit_distance(log, meta)
    q_lo = joint_activations(meta)
    q_hi = joint_activations(meta, "joint_activation_upper") if "joint_activation_upper" in meta else q_lo
    if "q" in log and "joint_lower" in meta and "joint_upper" in meta:
        q = _signal(log, "q", 2)
        lower = q - _meta_vector(meta, "joint_lower")
        upper = _meta_vector(meta, "joint_upper") - q
        return dist, (lower < q_lo) | (upper < q_hi)
    return dist, dist < np.minimum(q_lo, q_hi)


def _meta_vector(meta: Mapping, key: str) -> np.ndarray:
    if key not in meta:
        raise LogProblem(f"meta has no {key!r}")
    x = np.asarray(meta[key], dtype=float).reshape(-1)
    if x.size != 7 or not np.all(np.isfinite(x)):
        raise LogProblem(f"meta {key!r} must be 7 finite numbers, got {x.tolist()}")
    return x


def _wall_dicts(meta: Mapping) -> dict[str, Mapping]:
    walls = meta.get("walls") or []
    return {str(w["name"]): w for w in walls if "name" in w}


def select_pairs(
    log: Mapping,
    meta: Mapping,
    links: Sequence[str] | None = None,
    walls: Sequence[str] | None = None,
) -> list[tuple[int, int]]:
    """Indices (link, wall) into ``wall_distance`` for the named links and walls.

    ``None`` selects all.  When a wall in ``meta['walls']`` lists the ``links``
    it acts on, pairs with other links are left out: they are not constrained.
    """
    link_names = _names(log, meta, "link_names")
    wall_names = _names(log, meta, "wall_names")
    for given, known, what in ((links, link_names, "link"), (walls, wall_names, "wall")):
        for n in given or []:
            if n not in known:
                raise LogProblem(f"unknown {what} {n!r}; the log has {what}s {known}")
    li = [link_names.index(n) for n in links] if links is not None else range(len(link_names))
    wi = [wall_names.index(n) for n in walls] if walls is not None else range(len(wall_names))
    acts_on = _wall_dicts(meta)
    pairs = []
    for w in wi:
        allowed = acts_on.get(wall_names[w], {}).get("links")
        for l in li:
            if allowed is None or link_names[l] in [str(a) for a in allowed]:
                pairs.append((l, w))
    if not pairs:
        raise LogProblem(
            f"no constrained (link, wall) pair among links {links or 'all'} and walls {walls or 'all'}"
        )
    return pairs


def _pair_label(log: Mapping, meta: Mapping, pair: tuple[int, int]) -> str:
    return f"{_names(log, meta, 'link_names')[pair[0]]}/{_names(log, meta, 'wall_names')[pair[1]]}"


def _pair_signal(log: Mapping, meta: Mapping, key: str, pairs: Sequence[tuple[int, int]]) -> np.ndarray:
    """The (N, L, W) signal ``key`` with NaN or inf checked on the selected pairs only."""
    d = _signal(log, key, 3, finite=False)
    L, W = len(_names(log, meta, "link_names")), len(_names(log, meta, "wall_names"))
    if d.shape[1:] != (L, W):
        raise LogProblem(f"{key} has shape {d.shape}, expected (N, {L}, {W}) for the link and wall names")
    _check_finite(log, key, np.stack([d[:, l, w] for l, w in pairs], axis=1))
    return d


def _joint_indices(joints: Sequence[int] | None) -> list[int]:
    """0-based indices from joint numbers 1-7 (ValueError: a specification error)."""
    if joints is None:
        return list(range(7))
    out = []
    for j in joints:
        if isinstance(j, bool) or int(j) != j or not FIRST_JOINT <= int(j) <= 7:
            raise ValueError(f"joints are numbered 1 to 7 as in the paper, got {j!r}")
        out.append(int(j) - FIRST_JOINT)
    if not out:
        raise ValueError("the list of joints is empty; give joint numbers 1 to 7 or leave it out")
    return out


def _joint_limit_distance(log: Mapping, meta: Mapping) -> np.ndarray:
    """``joint_limit_distance`` (N, 7), or computed from q and the controller limits."""
    if "joint_limit_distance" in log:
        x = _signal(log, "joint_limit_distance", 2)
    else:
        q = _signal(log, "q", 2)
        x = np.minimum(q - _meta_vector(meta, "joint_lower"), _meta_vector(meta, "joint_upper") - q)
    if x.shape[1] != 7:
        raise LogProblem(f"joint_limit_distance has shape {x.shape}, expected (N, 7)")
    return x


# ----------------------------------------------------------------------------
# Geometry of the walls (the desired point is not in the log's distances)


def _wall_array(wall: Mapping, key: str, shape: tuple[int, ...]) -> np.ndarray:
    """``wall[key]`` as a finite float array of the given shape, or LogProblem."""
    try:
        a = np.asarray(wall[key], dtype=float)
    except (TypeError, ValueError):
        raise LogProblem(f"wall {wall.get('name')!r}: {key} is not numeric ({type(wall[key]).__name__})") from None
    if a.shape != shape or not np.all(np.isfinite(a)):
        raise LogProblem(f"wall {wall.get('name')!r}: {key} must be {shape} finite numbers, got shape {a.shape}")
    return a


def wall_normal(wall: Mapping) -> np.ndarray:
    """Unit normal of a wall dict, pointing into the allowed half-space."""
    if "corners" in wall:
        c = _wall_array(wall, "corners", (4, 3))
        n = np.cross(c[1] - c[0], c[3] - c[0])
    elif "normal" in wall and "point" in wall:
        n = _wall_array(wall, "normal", (3,))
    else:
        raise LogProblem(f"wall {wall.get('name')!r} has neither corners nor point/normal")
    norm = np.linalg.norm(n)
    if not norm > 0:
        raise LogProblem(f"wall {wall.get('name')!r} has a degenerate normal")
    return n / norm


def signed_distance_to_wall(points: np.ndarray, wall: Mapping) -> np.ndarray:
    """Signed distance (m) of points (..., 3) to a wall dict (controller.md section 4).

    For a rectangle: the Euclidean distance to its nearest point, negative when
    the point is behind the plane within the rectangle's extent.  For a plane
    (``point`` and ``normal``): the signed distance to the plane.
    """
    p = np.asarray(points, dtype=float)
    n = wall_normal(wall)
    if "corners" not in wall:
        return (p - _wall_array(wall, "point", (3,))) @ n
    c = _wall_array(wall, "corners", (4, 3))
    e1, e2 = c[1] - c[0], c[3] - c[0]
    r = p - c[0]
    s = r @ n
    u = (r @ e1) / (e1 @ e1)
    w = (r @ e2) / (e2 @ e2)
    uc, wc = np.clip(u, 0.0, 1.0), np.clip(w, 0.0, 1.0)
    nearest = c[0] + uc[..., None] * e1 + wc[..., None] * e2
    dist = np.linalg.norm(p - nearest, axis=-1)
    behind = (s < 0) & (u == uc) & (w == wc)
    return np.where(behind, -dist, dist)


def wall_point(wall: Mapping) -> np.ndarray:
    """A point of a wall's plane (its first corner, or its ``point``), m."""
    return _wall_array(wall, "corners", (4, 3))[0] if "corners" in wall else _wall_array(wall, "point", (3,))


def _plane_distance(points: np.ndarray, wall: Mapping) -> np.ndarray:
    """Signed distance (m) of points to the plane of a wall, ignoring its extent."""
    return (np.asarray(points, dtype=float) - wall_point(wall)) @ wall_normal(wall)


def _segment_crosses(pa: np.ndarray, pb: np.ndarray, wall: Mapping) -> np.ndarray:
    """Per sample: does the segment from pa (N, 3) to pb (N, 3) pass through the wall, front to back?"""
    sa, sb = _plane_distance(pa, wall), _plane_distance(pb, wall)
    through = (sa >= 0) & (sb < 0)
    if "corners" not in wall:
        return through
    c = _wall_array(wall, "corners", (4, 3))
    e1, e2 = c[1] - c[0], c[3] - c[0]
    f = np.where(through, sa / np.where(through, sa - sb, 1.0), 0.0)
    hit = pa + f[:, None] * (pb - pa) - c[0]
    u, w = (hit @ e1) / (e1 @ e1), (hit @ e2) / (e2 @ e2)
    tol = 1e-9
    return through & (u >= -tol) & (u <= 1 + tol) & (w >= -tol) & (w <= 1 + tol)


def desired_wall_state(log: Mapping, meta: Mapping, walls: Sequence[str] | None = None) -> dict:
    """Where the desired end-effector point is relative to the walls, per sample and wall.

    The desired point is *behind* a wall when the straight segment to it from
    the end effector, or from the end effector's start position (on the
    allowed side), passes through that wall, or when it is behind the
    rectangle itself.  This reads the corner of two walls that meet along an
    edge (C1 and C2) right: a desired point beyond both edges is behind neither
    rectangle, yet the robot must cross one of them to reach it.  It is *in the
    zone* of a wall when it is behind it or closer to it than the activation
    distance.  The end effector is *through* a wall when the segment from its
    start position to it passes the wall, or its own signed distance is <= 0.
    (Walls that a path could go around within a straight line of the start are
    not read right; the paper's walls are 2 m wide.)

    Returns a dict with ``names`` (W), ``behind``, ``in_zone`` and
    ``ee_through`` (N, W bool), ``distance`` and ``ee_distance`` (N, W, signed
    distance of the desired point and of the end effector to each wall, m) and
    ``plane_distance`` (N, W, of the desired point to each wall's plane, m).
    """
    pe = _signal(log, "ee_position", 2)
    pd = _signal(log, "ee_desired_position", 2)
    dicts = _wall_dicts(meta)
    names = list(walls) if walls is not None else list(dicts)
    if not names:
        raise LogProblem("meta has no 'walls' to measure the desired point against")
    missing = [n for n in names if n not in dicts]
    if missing:
        raise LogProblem(f"meta 'walls' has no wall(s) {missing}; it has {list(dicts)}")
    dist = np.stack([signed_distance_to_wall(pd, dicts[n]) for n in names], axis=1)
    plane = np.stack([_plane_distance(pd, dicts[n]) for n in names], axis=1)
    start = np.broadcast_to(pe[0], pe.shape)
    behind = np.stack(
        [_segment_crosses(pe, pd, dicts[n]) | _segment_crosses(start, pd, dicts[n]) for n in names], axis=1
    ) | (dist < 0)
    ee_dist = np.stack([signed_distance_to_wall(pe, dicts[n]) for n in names], axis=1)
    ee_through = np.stack([_segment_crosses(start, pe, dicts[n]) for n in names], axis=1) | (ee_dist <= 0)
    x = activation_distances(meta, names)
    return {
        "names": names,
        "ee_distance": ee_dist,
        "ee_through": ee_through,
        "behind": behind,
        "in_zone": behind | (dist < x),
        "distance": dist,
        "plane_distance": plane,
    }


# ----------------------------------------------------------------------------
# Small tools on signals


def runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """Contiguous runs of True in a 1-D mask as (start, stop) index pairs, stop exclusive."""
    m = np.asarray(mask, dtype=bool).astype(np.int8)
    if m.size == 0:
        return []
    edges = np.diff(np.concatenate([[0], m, [0]]))
    return list(zip(np.nonzero(edges == 1)[0].tolist(), np.nonzero(edges == -1)[0].tolist()))


def reversal_indices(x: np.ndarray, h: float) -> list[int]:
    """Indices of the extrema where ``x`` reverses direction, with hysteresis h.

    A reversal is counted when the signal, having moved at least h in one
    direction, moves back by at least h from its extremum; the index returned is
    the extremum's.  Moves smaller than h (noise, slow creep) are not reversals.
    """
    if not h > 0:
        raise ValueError(f"the hysteresis h must be positive, got {h}")
    x = np.asarray(x, dtype=float)
    out: list[int] = []
    if x.size == 0:
        return out
    direction = 0  # 0 until the signal has first moved h away from its range so far
    lo = hi = x[0]
    ext, ext_i = x[0], 0
    for i in range(1, x.size):
        xi = x[i]
        if direction == 0:
            if xi - lo >= h:
                direction, ext, ext_i = 1, xi, i
            elif hi - xi >= h:
                direction, ext, ext_i = -1, xi, i
            else:
                lo, hi = min(lo, xi), max(hi, xi)
        elif direction > 0:
            if xi >= ext:
                ext, ext_i = xi, i
            elif ext - xi >= h:
                out.append(ext_i)
                direction, ext, ext_i = -1, xi, i
        else:
            if xi <= ext:
                ext, ext_i = xi, i
            elif xi - ext >= h:
                out.append(ext_i)
                direction, ext, ext_i = 1, xi, i
    return out


def desired_still_mask(log: Mapping, h: float, window: float = 0.5) -> np.ndarray:
    """True where the desired end-effector point moves less than h.

    A sample is still when the desired positions within ``window`` seconds
    centred on it span less than h (the diagonal of their bounding box).
    """
    if not h > 0 or not window >= 0:
        raise ValueError(f"h must be positive and window non-negative, got h={h}, window={window}")
    t = _time(log)
    pd = _signal(log, "ee_desired_position", 2)
    still = np.empty(t.size, dtype=bool)
    lo_idx = np.searchsorted(t, t - window / 2, side="left")
    hi_idx = np.searchsorted(t, t + window / 2, side="right")
    for i in range(t.size):
        seg = pd[lo_idx[i] : hi_idx[i]]
        still[i] = np.linalg.norm(seg.max(axis=0) - seg.min(axis=0)) < h
    return still


def _fmt_t(t: float) -> str:
    return f"{t:.2f} s"


def _guard(head: dict, body: Callable[[], dict]) -> Claim:
    """Run a metric body; a LogProblem becomes a failed claim with its message."""
    try:
        result = body()
    except LogProblem as exc:
        return Claim(**head, value=math.nan, passed=False, detail=f"not measured: {exc}")
    return Claim(**{**head, **result})


# ----------------------------------------------------------------------------
# The claims


def min_wall_distance(
    log: Mapping,
    meta: Mapping,
    *,
    links: Sequence[str] | None = None,
    walls: Sequence[str] | None = None,
    name: str = "min_wall_distance",
) -> Claim:
    """No constrained point ever crosses a wall: min signed distance > 0 (m).

    The minimum of ``wall_distance`` over the selected (link, wall) pairs and all
    samples; ``data`` holds the pair and time where it occurs.
    """
    head = dict(
        name=name,
        statement="No constrained link point ever crosses a wall: the minimum signed "
        "distance over all (link, wall) pairs and samples is > 0.",
        bound=0.0,
        unit="m",
        relation=">",
    )

    def body():
        t = _time(log)
        pairs = select_pairs(log, meta, links, walls)
        d = _pair_signal(log, meta, "wall_distance", pairs)
        sel = np.stack([d[:, l, w] for l, w in pairs], axis=1)
        i, k = np.unravel_index(np.argmin(sel), sel.shape)
        value = float(sel[i, k])
        label = _pair_label(log, meta, pairs[k])
        passed = value > 0
        per_pair = ", ".join(
            f"{_pair_label(log, meta, p)} {1e3 * sel[:, j].min():.1f} mm" for j, p in enumerate(pairs)
        )
        verdict = "stays in front" if passed else "CROSSES the wall"
        detail = (
            f"closest: {label} at {_fmt_t(t[i])}, {1e3 * value:.2f} mm ({verdict}); "
            f"per pair: {per_pair}"
        )
        if not passed:
            behind = (sel <= 0).any(axis=1)
            detail += f"; on or behind a wall during {behind.sum()} sample(s) from {_fmt_t(t[np.argmax(behind)])}"
        return dict(value=value, passed=passed, detail=detail, data={"pair": label, "time": float(t[i])})

    return _guard(head, body)


def energy_bound(
    log: Mapping, meta: Mapping, *, slack: float = 0.01, name: str = "energy_bound"
) -> Claim:
    """E_total <= E_max at every sample, with relative slack; value is max E_total / E_max."""
    if not 0 <= slack < 1:
        raise ValueError(f"slack is a fraction of E_max in [0, 1), got {slack}")
    head = dict(
        name=name,
        statement=f"The total energy E_total = T + lambda U never exceeds E_max "
        f"(max E_total / E_max <= {1 + slack:g}, i.e. {100 * slack:g} % slack).",
        bound=1.0 + slack,
        unit="E/E_max",
        relation="<=",
    )

    def body():
        t = _time(log)
        e = _signal(log, "E_total", 1)
        e_max = _meta_number(meta, "E_max")
        if not e_max > 0:
            raise LogProblem(f"meta 'E_max' must be positive, got {e_max}")
        ratio = e / e_max
        i = int(np.argmax(ratio))
        over = ratio > 1 + slack
        passed = not over.any()
        detail = f"peak E_total {e[i]:.3f} J at {_fmt_t(t[i])} (E_max {e_max:g} J)"
        if over.any():
            detail += f"; above the bound in {over.sum()} sample(s), first at {_fmt_t(t[np.argmax(over)])}"
        return dict(value=float(ratio[i]), passed=passed, detail=detail, data={"time": float(t[i])})

    return _guard(head, body)


def _count_approaches(t, dist, inside, h, still, label):
    """Reversal counts of one distance signal, one record per entry into its zone."""
    records = []
    for s, e in runs(inside):
        idx = [s + i for i in reversal_indices(dist[s:e], h)]
        counted = [i for i in idx if still[i]]
        records.append(
            {
                "label": label,
                "t_enter": float(t[s]),
                "t_leave": float(t[e - 1]),
                "reversals": len(counted),
                "ignored": len(idx) - len(counted),
                "times": [float(t[i]) for i in counted],
            }
        )
    return records


def reversals(
    log: Mapping,
    meta: Mapping,
    *,
    links: Sequence[str] | None = None,
    walls: Sequence[str] | None = None,
    joints: Sequence[int] | None = None,
    h: float | None = None,
    max_per_approach: int = 2,
    still_window: float = 0.5,
    use_desired_mask: bool = True,
    require_approach: bool = True,
    name: str | None = None,
) -> Claim:
    """No oscillation: at most ``max_per_approach`` reversals per approach (experiments.md).

    Follows each distance while it is inside its activation zone (wall distance
    d < x, or joint-limit distance < qJ when ``joints`` is given) and counts
    direction reversals with hysteresis ``h`` (default 1 mm for walls, 0.01 rad
    for joints, see :func:`reversal_indices`).  Each entry into a zone is one
    approach.  A reversal is counted only when the desired end-effector point
    is still at its extremum (:func:`desired_still_mask` with ``still_window``);
    ``use_desired_mask=False`` counts all (for runs whose desired pose follows
    the robot).  The value is the largest count of any approach; ``data`` has
    every approach.  With ``require_approach`` a run that never enters a zone
    fails: the claim was not exercised.
    """
    target = "joints" if joints is not None else "walls"
    if joints is not None and (links is not None or walls is not None):
        raise ValueError("give either joints or links/walls for a reversal count, not both")
    h = float(h if h is not None else (JOINT_HYSTERESIS if joints is not None else WALL_HYSTERESIS))
    if not h > 0:
        raise ValueError(f"the hysteresis h must be positive, got {h}")
    if not still_window >= 0:
        raise ValueError(f"still_window is a duration in s and must be >= 0, got {still_window}")
    if int(max_per_approach) != max_per_approach or max_per_approach < 0:
        raise ValueError(f"max_per_approach must be a non-negative integer, got {max_per_approach}")
    jidx = _joint_indices(joints) if joints is not None else None
    unit = "rad" if joints is not None else "m"
    head = dict(
        name=name or f"reversals_{target}",
        statement=f"No oscillation at the {'joint limits' if joints is not None else 'walls'}: "
        f"inside an activation zone the distance reverses direction (by at least {h:g} {unit}) "
        f"at most {max_per_approach} times per approach.",
        bound=float(max_per_approach),
        unit="reversals",
        relation="<=",
    )

    def body():
        t = _time(log)
        if use_desired_mask:
            still = desired_still_mask(log, h, still_window)
        else:
            still = np.ones(t.size, dtype=bool)
        records = []
        if jidx is not None:
            dist, zone = joint_zones(log, meta)
            for j in jidx:
                records += _count_approaches(t, dist[:, j], zone[:, j], h, still, f"joint {j + FIRST_JOINT}")
        else:
            pairs = select_pairs(log, meta, links, walls)
            d = _pair_signal(log, meta, "wall_distance", pairs)
            x = activation_distances(meta, _names(log, meta, "wall_names"))
            for l, w in pairs:
                records += _count_approaches(
                    t, d[:, l, w], d[:, l, w] < x[w], h, still, _pair_label(log, meta, (l, w))
                )
        total = sum(r["reversals"] for r in records)
        ignored = sum(r["ignored"] for r in records)
        data = {"approaches": records, "total": total, "ignored": ignored}
        if not records:
            passed = not require_approach
            why = "the claim was not exercised" if require_approach else "nothing to count"
            return dict(
                value=0.0,
                passed=passed,
                detail=f"no approach: no selected distance ever enters its activation zone ({why})",
                data=data,
            )
        worst = max(records, key=lambda r: r["reversals"])
        value = worst["reversals"]
        detail = (
            f"{len(records)} approach(es), {total} reversal(s) in total; most: {value} at "
            f"{worst['label']} (in the zone {_fmt_t(worst['t_enter'])}-{_fmt_t(worst['t_leave'])})"
        )
        if ignored:
            detail += f"; {ignored} more not counted because the desired pose was moving"
        return dict(value=float(value), passed=value <= max_per_approach, detail=detail, data=data)

    return _guard(head, body)


def return_to_desired(
    log: Mapping,
    meta: Mapping,
    *,
    tol: float = 0.005,
    bound: float = 5.0,
    release_time: float | None = None,
    walls: Sequence[str] | None = None,
    min_hold: float = 0.5,
    name: str = "return_time",
) -> Claim:
    """After the trajectory leaves the walls (or after a release), the end effector returns.

    The release instant is ``release_time`` when given (a hand lets go), else the
    first sample after which the desired point stays outside the activation zone
    of every wall in ``walls`` (default: all walls of ``meta``).  The value is the
    time from the release until the end-effector error |ee - desired| falls
    within ``tol`` and stays there to the end of the log, which must go on for at
    least ``min_hold`` seconds after that.  Passes when the value <= ``bound`` (s).
    """
    if not tol > 0 or not bound > 0 or not min_hold >= 0:
        raise ValueError(f"tol and bound must be positive and min_hold >= 0, got {tol}, {bound}, {min_hold}")
    head = dict(
        name=name,
        statement=f"After the trajectory leaves the walls (or the robot is released) the end "
        f"effector returns to within {1e3 * tol:g} mm of the desired position and stays "
        f"there, within {bound:g} s.",
        bound=float(bound),
        unit="s",
        relation="<=",
    )

    def body():
        t = _time(log)
        err = np.linalg.norm(_signal(log, "ee_position", 2) - _signal(log, "ee_desired_position", 2), axis=1)
        if release_time is not None:
            if not t[0] <= release_time <= t[-1]:
                raise LogProblem(f"release_time {release_time} s is outside the log ({t[0]:.2f}-{t[-1]:.2f} s)")
            i_r = int(np.searchsorted(t, release_time, side="left"))
            t_r = float(release_time)
            what = f"release at {_fmt_t(t_r)}"
        else:
            inside = desired_wall_state(log, meta, walls)["in_zone"].any(axis=1)
            if not inside.any():
                raise LogProblem(
                    "the desired point never enters an activation zone and no release_time was "
                    "given: there is nothing to return from"
                )
            last = int(np.nonzero(inside)[0][-1])
            if last == t.size - 1:
                raise LogProblem("the desired point is still inside an activation zone when the log ends")
            i_r = last + 1
            t_r = float(t[i_r])
            what = f"the desired point leaves the last activation zone at {_fmt_t(t_r)}"
        bad = np.nonzero(err[i_r:] > tol)[0]
        i_s = i_r if bad.size == 0 else i_r + int(bad[-1]) + 1
        if i_s >= t.size:
            return dict(
                value=math.inf,
                passed=False,
                detail=f"{what}; never back within {1e3 * tol:g} mm (error {1e3 * err[-1]:.1f} mm at the end)",
                data={"t_release": t_r},
            )
        t_s = float(t[i_s])
        value = max(0.0, t_s - t_r)
        hold = float(t[-1] - t_s)
        detail = (
            f"{what} (error {1e3 * err[i_r]:.1f} mm); within {1e3 * tol:g} mm from {_fmt_t(t_s)} "
            f"on, after {value:.2f} s"
        )
        passed = value <= bound
        if hold < min_hold:
            passed = False
            detail += f"; but the log ends {hold:.2f} s later, too soon to tell it stays (need {min_hold:g} s)"
        return dict(value=value, passed=passed, detail=detail, data={"t_release": t_r, "t_settled": t_s})

    return _guard(head, body)


def tracking_offset(
    log: Mapping,
    meta: Mapping,
    *,
    walls: Sequence[str] | None = None,
    max_tangential: float | None = None,
    name: str = "tracking_offset",
) -> Claim:
    """While the trajectory is behind a wall the end effector tracks it with an offset.

    While the desired point is behind one or more walls (see
    :func:`desired_wall_state`), the end effector must be held in front of
    each of them (its own signed distance to them stays > 0): it follows the
    trajectory with an offset instead of through the wall.  Fails when the
    trajectory is never behind a wall (the claim was not exercised).

    The value is the largest tracking error perpendicular to the normals of the
    walls that hold the end effector back (m): those the desired point is
    behind, and those whose plane it is behind or within the activation
    distance of while the end effector is in their zone (the corner of C1 and
    C2, and the way back out of a zone).  With energy scaling the spring is
    weak while the offset is large, so the paper expects this error too
    ("only able to track the trajectory with an offset"); it is reported, and
    bounded only when ``max_tangential`` (m) is given.  The detail gives the
    offset itself and how close the end effector came to the walls.
    """
    if max_tangential is not None and not max_tangential > 0:
        raise ValueError(f"max_tangential must be positive (m) or left out, got {max_tangential}")
    bounded = max_tangential is not None
    head = dict(
        name=name,
        statement="While the trajectory is behind a wall the end effector is held in front of "
        "it and follows the trajectory with an offset"
        + (
            f" (tracking error along the unrestricted directions <= {1e3 * max_tangential:g} mm)."
            if bounded
            else "; the tracking error along the unrestricted directions is reported."
        ),
        bound=float(max_tangential) if bounded else math.inf,
        unit="m",
        relation="<=",
    )

    def body():
        t = _time(log)
        pe = _signal(log, "ee_position", 2)
        pd = _signal(log, "ee_desired_position", 2)
        state = desired_wall_state(log, meta, walls)
        names, behind = state["names"], state["behind"]
        dicts = _wall_dicts(meta)
        de = state["ee_distance"]
        x = activation_distances(meta, names)
        normals = np.stack([wall_normal(dicts[n]) for n in names])
        anyb = behind.any(axis=1)
        if not anyb.any():
            raise LogProblem("the desired point is never behind a wall: the scenario does not exercise this claim")
        # A wall also holds the end effector back while the desired point is on
        # its far side of the plane or within x of it, if the end effector is in
        # its zone: the corner of C1 and C2, and the way out of a zone.
        restricting = behind | ((state["plane_distance"] < x) & (de < x))
        err = pe - pd
        tang = np.zeros(t.size)
        for key in {tuple(r) for r in restricting[anyb]}:
            rows = anyb & np.all(restricting == np.array(key), axis=1)
            nmat = normals[np.array(key)]
            proj = np.eye(3) - np.linalg.pinv(nmat) @ nmat
            tang[rows] = np.linalg.norm(err[rows] @ proj.T, axis=1)
        offset = np.linalg.norm(err, axis=1)
        i = int(np.argmax(np.where(anyb, tang, -np.inf)))
        value = float(tang[i])
        duration = float(np.sum(np.diff(t)[anyb[:-1]])) if t.size > 1 else 0.0
        closest = float(np.where(behind, de, np.inf)[anyb].min())
        detail = (
            f"trajectory behind {'/'.join(n for n, b in zip(names, behind.any(axis=0)) if b)} for "
            f"{duration:.2f} s; offset mean {1e3 * offset[anyb].mean():.1f} mm, max "
            f"{1e3 * offset[anyb].max():.1f} mm; end effector at least {1e3 * closest:.1f} mm in "
            f"front of those walls; largest error along unrestricted directions "
            f"{1e3 * value:.1f} mm at {_fmt_t(t[i])}"
        )
        through = (behind & state["ee_through"]).any(axis=1)
        held = not through.any()
        if not held:
            k = int(np.argmax(through))
            detail += f"; the end effector is NOT held back: on or behind a wall at {_fmt_t(t[k])}"
        return dict(
            value=value,
            passed=bool(held and (not bounded or value <= max_tangential)),
            detail=detail,
            data={
                "offset_mean": float(offset[anyb].mean()),
                "offset_max": float(offset[anyb].max()),
                "behind_intervals": [(float(t[a]), float(t[b - 1])) for a, b in runs(anyb)],
            },
        )

    return _guard(head, body)


def sigma_rises(
    log: Mapping,
    meta: Mapping,
    *,
    links: Sequence[str] | None = None,
    walls: Sequence[str] | None = None,
    rel_tol: float = 1e-6,
    require_entry: bool = True,
    name: str = "sigma_rises",
) -> Claim:
    """Each link's sigma rises once it is inside the activation zone.

    For each selected (link, wall) pair: sigma > 0 whenever d < x, sigma = 0
    whenever d > x, and sigma does not decrease as d decreases (checked over all
    samples inside the zone, sorted by d, within ``rel_tol`` of the pair's peak
    sigma).  The value is the number of samples that break one of these.  With
    ``require_entry``, each named pair (``links`` or ``walls`` given) that never
    enters its zone counts as one violation; with neither given, pairs that
    never enter are left out, and a run where none enters counts as one.
    """
    head = dict(
        name=name,
        statement="Each constrained link's potential scale sigma is zero outside the activation "
        "zone, positive inside it, and rises as the distance to the wall falls.",
        bound=0.0,
        unit="samples",
        relation="<=",
    )

    def body():
        pairs = select_pairs(log, meta, links, walls)
        d = _pair_signal(log, meta, "wall_distance", pairs)
        sig = _pair_signal(log, meta, "sigma", pairs)
        x = activation_distances(meta, _names(log, meta, "wall_names"))
        t = _time(log)
        violations, notes, data, entered = 0, [], {}, 0
        explicit = links is not None or walls is not None
        for l, w in pairs:
            label = _pair_label(log, meta, (l, w))
            dl, sl = d[:, l, w], sig[:, l, w]
            inside = dl < x[w]
            outside = dl > x[w]
            if not inside.any():
                if explicit:
                    notes.append(f"{label}: never inside its zone")
                    violations += int(require_entry)
                continue
            entered += 1
            peak = float(sl[inside].max())
            atol = rel_tol * max(peak, 1e-12)
            zero_in = int(np.sum(inside & ~(sl > 0)))
            nonzero_out = int(np.sum(outside & (np.abs(sl) > atol)))
            order = np.argsort(dl[inside], kind="stable")
            s_sorted = sl[inside][order]
            rising = int(np.sum(np.diff(s_sorted) > atol))
            v = zero_in + nonzero_out + rising
            violations += v
            entry = float(t[np.argmax(inside)])
            text = f"{label}: enters {_fmt_t(entry)}, min d {1e3 * dl.min():.1f} mm, peak sigma {peak:.3g}"
            if v:
                text += f" ({zero_in} zero inside, {nonzero_out} non-zero outside, {rising} not monotone)"
            notes.append(text)
            data[label] = {"entry": entry, "peak_sigma": peak, "violations": v}
        if not entered:
            notes.append("no selected link ever enters an activation zone: the claim was not exercised")
            violations += int(require_entry and not explicit)
        return dict(value=float(violations), passed=violations == 0, detail="; ".join(notes), data=data)

    return _guard(head, body)


def joint_limits(
    log: Mapping,
    meta: Mapping,
    *,
    joints: Sequence[int] | None = None,
    touch_tol: float = 1e-3,
    name: str = "joint_limits",
) -> Claim:
    """No joint passes its controller limit and none touches the hard stop.

    The value is the smallest margin of ``q`` to the controller limits
    (``joint_lower`` / ``joint_upper``) over the selected joints and all
    samples (rad, passes when >= 0); a joint within ``touch_tol`` of the model
    limits (``hard_lower`` / ``hard_upper``) fails the claim too.
    """
    jidx = _joint_indices(joints)
    if not touch_tol >= 0:
        raise ValueError(f"touch_tol must be non-negative, got {touch_tol}")
    head = dict(
        name=name,
        statement="No joint passes its (controller) limit and none touches the hard stop "
        f"(comes within {touch_tol:g} rad of the model limit).",
        bound=0.0,
        unit="rad",
        relation=">=",
    )

    def body():
        t = _time(log)
        q = _signal(log, "q", 2)
        if q.shape[1] != 7:
            raise LogProblem(f"q has shape {q.shape}, expected (N, 7)")
        lo, hi = _meta_vector(meta, "joint_lower"), _meta_vector(meta, "joint_upper")
        hlo, hhi = _meta_vector(meta, "hard_lower"), _meta_vector(meta, "hard_upper")
        qs = q[:, jidx]
        margin = np.minimum(qs - lo[jidx], hi[jidx] - qs)
        hard = np.minimum(qs - hlo[jidx], hhi[jidx] - qs)
        i, k = np.unravel_index(np.argmin(margin), margin.shape)
        value = float(margin[i, k])
        hi_, hk = np.unravel_index(np.argmin(hard), hard.shape)
        hard_min = float(hard[hi_, hk])
        touched = hard_min <= touch_tol
        detail = (
            f"closest to a controller limit: joint {jidx[k] + FIRST_JOINT} at {_fmt_t(t[i])}, "
            f"margin {value:.4f} rad; closest to a hard stop: joint {jidx[hk] + FIRST_JOINT}, "
            f"{hard_min:.4f} rad at {_fmt_t(t[hi_])}"
        )
        if value < 0:
            detail += " -- PAST the controller limit"
        if touched:
            detail += " -- TOUCHES the hard stop"
        return dict(
            value=value,
            passed=bool(value >= 0 and not touched),
            detail=detail,
            data={"hard_margin": hard_min},
        )

    return _guard(head, body)


def _active_mask(log, meta, links, walls, joints) -> tuple[np.ndarray, list[str]]:
    if joints is not None:
        if links is not None or walls is not None:
            raise ValueError("give either joints or links/walls, not both")
        _, zone = joint_zones(log, meta)
        jidx = _joint_indices(joints)
        inside = zone[:, jidx]
        return inside.all(axis=1), [f"joint {j + FIRST_JOINT}" for j in jidx]
    pairs = select_pairs(log, meta, links, walls)
    d = _pair_signal(log, meta, "wall_distance", pairs)
    x = activation_distances(meta, _names(log, meta, "wall_names"))
    inside = np.stack([d[:, l, w] < x[w] for l, w in pairs], axis=1)
    return inside.all(axis=1), [_pair_label(log, meta, p) for p in pairs]


def simultaneous_intervals(
    log: Mapping,
    meta: Mapping,
    *,
    links: Sequence[str] | None = None,
    walls: Sequence[str] | None = None,
    joints: Sequence[int] | None = None,
) -> list[tuple[float, float]]:
    """Time intervals (start, end) in s where all selected pairs (or joints) are in their zones.

    Raises LogProblem when the log cannot tell (plots catch it).
    """
    t = _time(log)
    mask, _ = _active_mask(log, meta, links, walls, joints)
    return [(float(t[s]), float(t[e - 1])) for s, e in runs(mask)]


def simultaneous_activity(
    log: Mapping,
    meta: Mapping,
    *,
    links: Sequence[str] | None = None,
    walls: Sequence[str] | None = None,
    joints: Sequence[int] | None = None,
    min_duration: float = 4.0,
    name: str | None = None,
) -> Claim:
    """The constraints act together: the longest interval with all selected zones active (s).

    All selected (link, wall) pairs inside their walls' activation zones at once
    (or, with ``joints``, all those joints inside their joint-limit zones).
    Passes when that interval lasts at least ``min_duration`` seconds; ``data``
    holds every interval.
    """
    if not min_duration >= 0:
        raise ValueError(f"min_duration must be non-negative, got {min_duration}")
    if joints is not None and (links is not None or walls is not None):
        raise ValueError("give either joints or links/walls, not both")
    if joints is not None:
        _joint_indices(joints)
    target = "joints" if joints is not None else "walls"
    what = "joints are inside their joint-limit" if joints is not None else "links are inside their walls'"
    head = dict(
        name=name or f"simultaneous_{target}",
        statement=f"The constraints act together: all selected {what} activation zones at the "
        f"same time for at least {min_duration:g} s.",
        bound=float(min_duration),
        unit="s",
        relation=">=",
    )

    def body():
        t = _time(log)
        mask, labels = _active_mask(log, meta, links, walls, joints)
        intervals = [(float(t[s]), float(t[e - 1])) for s, e in runs(mask)]
        data = {"intervals": intervals, "members": labels}
        if not intervals:
            return dict(
                value=0.0,
                passed=min_duration <= 0,
                detail=f"{', '.join(labels)} are never all inside their zones at once",
                data=data,
            )
        a, b = max(intervals, key=lambda ab: ab[1] - ab[0])
        value = b - a
        detail = (
            f"{', '.join(labels)} all inside from {_fmt_t(a)} to {_fmt_t(b)} ({value:.2f} s); "
            f"{len(intervals)} interval(s) in all"
        )
        return dict(value=value, passed=value >= min_duration, detail=detail, data=data)

    return _guard(head, body)


def _hand_entries(meta: Mapping, hands: Sequence[str] | None) -> list[Mapping]:
    """The Cartesian hands of ``meta['hands']`` (all, or those named), LogProblem if none."""
    entries = [h for h in (meta.get("hands") or []) if h.get("link")]
    known = [str(h["name"]) for h in entries]
    if hands is not None:
        unknown = [h for h in hands if h not in known]
        if unknown:
            raise LogProblem(f"unknown Cartesian hand(s) {unknown}; the run has {known}")
        entries = [h for h in entries if str(h["name"]) in hands]
    if not entries:
        raise LogProblem("the run has no Cartesian hand (meta 'hands' with a 'link')")
    return entries


def _any_zone_active(log: Mapping, meta: Mapping) -> np.ndarray:
    """Per sample: is any constrained (link, wall) pair or any joint inside its activation zone?"""
    t = _time(log)
    active = np.zeros(t.size, dtype=bool)
    if _wall_dicts(meta) and "wall_distance" in log:
        pairs = select_pairs(log, meta)
        d = _pair_signal(log, meta, "wall_distance", pairs)
        x = activation_distances(meta, _names(log, meta, "wall_names"))
        for l, w in pairs:
            active |= d[:, l, w] < x[w]
    _, zone = joint_zones(log, meta)
    return active | zone.any(axis=1)


def freely_movable(
    log: Mapping,
    meta: Mapping,
    *,
    hands: Sequence[str] | None = None,
    max_force: float = 20.0,
    settle: float = 0.3,
    min_duration: float = 1.0,
    spring_tol: float = 1e-6,
    name: str = "freely_movable",
) -> Claim:
    """Manual guidance: where no constraint acts, a hand moves the robot with little force (N).

    The samples of *free guiding* are those where a Cartesian hand (``hands``,
    names; default all hands with a ``link`` in ``meta['hands']``) holds the
    robot, from ``settle`` s after its contact to its release, while no
    constrained (link, wall) pair is inside its wall's activation zone and no
    joint inside its joint-limit zone.  The value is the largest force of those
    hands there (``hand_force``), passing when <= ``max_force``.  It fails too
    when the motion spring acts at all (max ``U`` or max ``|tau_motion|`` above
    ``spring_tol``, J and N m) or when the run guides freely for less than
    ``min_duration`` s (the claim was not exercised).  A spring that pulls the
    robot back (automatic mode) makes the hand press up to its force cap.
    """
    if not max_force > 0 or not settle >= 0 or not min_duration >= 0 or not spring_tol >= 0:
        raise ValueError(
            f"max_force must be > 0 (N), settle, min_duration and spring_tol >= 0, got "
            f"{max_force}, {settle}, {min_duration}, {spring_tol}"
        )
    head = dict(
        name=name,
        statement="Under manual guidance the robot is otherwise freely movable: the motion spring "
        f"stores nothing, and where no wall or joint limit acts a hand moves it with at most "
        f"{max_force:g} N.",
        bound=float(max_force),
        unit="N",
        relation="<=",
    )

    def body():
        t = _time(log)
        force = _signal(log, "hand_force", 3)
        names = _names(log, meta, "hand_names")
        if force.shape[1] != len(names):
            raise LogProblem(f"hand_force has {force.shape[1]} hands, hand_names {len(names)}")
        entries = _hand_entries(meta, hands)
        free = ~_any_zone_active(log, meta)
        fmag = np.linalg.norm(force, axis=2)
        guided = np.zeros(t.size, dtype=bool)
        value = 0.0
        worst = None
        for h in entries:
            k = names.index(str(h["name"]))
            release = h.get("release")
            end = float(release) if release is not None else float(t[-1])
            mine = free & (t >= float(h["contact"]) + settle) & (t <= end)
            guided |= mine
            if mine.any():
                i = int(np.argmax(np.where(mine, fmag[:, k], -np.inf)))
                if fmag[i, k] >= value:
                    value, worst = float(fmag[i, k]), (str(h["name"]), float(t[i]))
        dt = np.diff(t, append=t[-1])
        duration = float(np.sum(dt[guided]))
        u_max = float(np.max(np.abs(_signal(log, "U", 1))))
        tau_max = float(np.max(np.abs(_signal(log, "tau_motion", 2))))
        spring = max(u_max, tau_max) > spring_tol
        detail = f"free guiding for {duration:.2f} s"
        if worst is not None:
            detail += f"; largest hand force there {value:.1f} N ({worst[0]} at {_fmt_t(worst[1])})"
        detail += f"; spring: max U {u_max:.3g} J, max |tau_motion| {tau_max:.3g} N m"
        passed = value <= max_force and not spring and duration >= min_duration
        if spring:
            detail += " -- the motion spring ACTS"
        if duration < min_duration:
            detail += f" -- not exercised (needs {min_duration:g} s of free guiding)"
        return dict(value=value if worst is not None else math.nan, passed=passed, detail=detail,
                    data={"duration": duration, "U_max": u_max, "tau_motion_max": tau_max})

    return _guard(head, body)


# ----------------------------------------------------------------------------
# Claims from a scenario file

#: The claim kinds a scenario file may list, and the function measuring each.
CLAIM_KINDS: dict[str, Callable[..., Claim]] = {
    "min_wall_distance": min_wall_distance,
    "energy_bound": energy_bound,
    "reversals": reversals,
    "return_to_desired": return_to_desired,
    "tracking_offset": tracking_offset,
    "sigma_rises": sigma_rises,
    "joint_limits": joint_limits,
    "simultaneous_activity": simultaneous_activity,
    "freely_movable": freely_movable,
}


def _spec_entries(spec: Iterable[Any]) -> list[tuple[str, dict]]:
    """(kind, keyword arguments) of each entry; ValueError for a malformed entry."""
    if isinstance(spec, Mapping) or isinstance(spec, str):
        raise ValueError("the claim specification must be a list of entries, each with a 'kind'")
    out = []
    for n, entry in enumerate(spec):
        if dataclasses.is_dataclass(entry) and not isinstance(entry, type):
            entry = dataclasses.asdict(entry)
        if not isinstance(entry, Mapping):
            raise ValueError(f"claim entry {n} must be a mapping with a 'kind', got {entry!r}")
        entry = dict(entry)
        params = entry.pop("params", None) or {}
        if not isinstance(params, Mapping):
            raise ValueError(f"claim entry {n}: 'params' must be a mapping, got {params!r}")
        kind = entry.pop("kind", None)
        if kind not in CLAIM_KINDS:
            raise ValueError(f"claim entry {n}: unknown kind {kind!r}; known kinds are {sorted(CLAIM_KINDS)}")
        kwargs = {**entry, **params}
        kwargs = {k: v for k, v in kwargs.items() if not (k == "name" and v is None)}
        allowed = [
            p for p, par in inspect.signature(CLAIM_KINDS[kind]).parameters.items()
            if par.kind is inspect.Parameter.KEYWORD_ONLY
        ]
        unknown = sorted(set(kwargs) - set(allowed))
        if unknown:
            raise ValueError(f"claim entry {n} ({kind}): unknown parameter(s) {unknown}; allowed: {allowed}")
        out.append((kind, kwargs))
    return out


def validate_claim_specs(spec: Iterable[Any]) -> None:
    """Raise ValueError if a claim specification is malformed (before any run)."""
    entries = _spec_entries(spec)
    empty_log: dict = {}
    for kind, kwargs in entries:
        # Parameter values are checked by the functions themselves; on an empty
        # log they stop at the first missing signal and return a failed claim.
        CLAIM_KINDS[kind](empty_log, {}, **kwargs)
    names = [CLAIM_KINDS[k](empty_log, {}, **kw).name for k, kw in entries]
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise ValueError(f"claim names must be unique; give a 'name' to tell apart {dup}")


def evaluate_claims(log: Mapping, meta: Mapping | None, spec: Iterable[Any]) -> list[Claim]:
    """Measure every claim of a scenario's specification on one run.

    ``spec`` is a list of entries, each a mapping with ``kind`` (a key of
    :data:`CLAIM_KINDS`), an optional ``name`` and the keyword parameters of
    that kind's function, either flat or under ``params``::

        - {kind: min_wall_distance, links: [iiwa_link_7], walls: [C1, C2]}
        - {kind: energy_bound, slack: 0.01}
        - {kind: reversals, name: reversals_C3, walls: [C3]}
        - {kind: simultaneous_activity, joints: [2, 4, 6], min_duration: 4.0}

    ``meta=None`` takes ``log.meta`` (a ``RunLog``).  Returns one
    :class:`Claim` per entry, in order.
    """
    if meta is None:
        meta = getattr(log, "meta", {})
    validate_claim_specs(spec)
    return [CLAIM_KINDS[kind](log, meta, **kwargs) for kind, kwargs in _spec_entries(spec)]


def write_metrics_json(claims: Sequence[Claim], path: str | Path) -> Path:
    """Write ``{"claims": [...], "all_passed": bool}`` to ``path`` and return it.

    Each claim is ``{name, statement, value, bound, unit, passed, detail}``;
    values that are not finite (a return that never happens) are written as null.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    doc = {"claims": [c.to_dict() for c in claims], "all_passed": all_passed(claims)}
    path.write_text(json.dumps(doc, indent=2, allow_nan=False) + "\n")
    return path


def all_passed(claims: Sequence[Claim]) -> bool:
    """True when there is at least one claim and every claim passed."""
    return bool(claims) and all(c.passed for c in claims)


def _fmt_value(x: float, unit: str) -> str:
    if not math.isfinite(x):
        return str(x)
    if unit == "m":
        return f"{1e3 * x:.2f} mm"
    if unit in ("samples", "reversals"):
        return f"{x:g} {unit}"
    return f"{x:.4g} {unit}"


def summary_lines(claims: Sequence[Claim]) -> list[str]:
    """Terminal summary: one line per claim, then a verdict line."""
    lines = []
    for c in claims:
        mark = "PASS" if c.passed else "FAIL"
        need = f"needs {c.relation} {_fmt_value(c.bound, c.unit)}" if math.isfinite(c.bound) else "reported, no bound"
        lines.append(f"{mark}  {c.name}: {_fmt_value(c.value, c.unit)} ({need})  {c.detail}")
    failed = sum(not c.passed for c in claims)
    if not claims:
        lines.append("no claims were checked")
    elif failed:
        lines.append(f"{failed} of {len(claims)} claims FAILED")
    else:
        lines.append(f"all {len(claims)} claims passed")
    return lines


# ----------------------------------------------------------------------------
# Synthetic runs, for tests and for trying plots without a simulation

_HARD_UPPER = np.array([2.96706, 2.0944, 2.96706, 2.0944, 2.96706, 2.0944, 3.05433])
_EFFORT = np.array([176.0, 176.0, 110.0, 110.0, 110.0, 40.0, 40.0])
#: Rough diagonal of the iiwa 7 mass matrix with reflected rotor inertia (kg m^2).
_M_DIAG = np.array([2.3, 5.2, 3.5, 2.3, 1.5, 1.45, 1.4])

#: Walls of controller.md section 7, corners counter-clockwise seen from the allowed side.
SYNTHETIC_WALLS = {
    "C1": [[0.5, 1, 0], [0.5, -1, 0], [0.5, -1, 0.9], [0.5, 1, 0.9]],
    "C2": [[0.5, 1, 0.9], [0.5, -1, 0.9], [-1, -1, 0.9], [-1, 1, 0.9]],
    "C3": [[-1, -1, 0.2], [1, -1, 0.2], [1, 1, 0.2], [-1, 1, 0.2]],
}


def _min_jerk_path(t: np.ndarray, knots: Sequence[tuple[float, Sequence[float]]]) -> np.ndarray:
    """Positions along minimum-jerk segments between (time, point) knots, held outside them."""
    times = [k[0] for k in knots]
    pts = [np.asarray(k[1], dtype=float) for k in knots]
    out = np.tile(pts[0], (t.size, 1))
    for (t0, p0), (t1, p1) in zip(zip(times, pts), zip(times[1:], pts[1:])):
        s = np.clip((t - t0) / (t1 - t0), 0.0, 1.0)
        blend = 10 * s**3 - 15 * s**4 + 6 * s**5
        sel = t >= t0
        out[sel] = p0 + blend[sel, None] * (p1 - p0)
    return out


def _soft_stop(s: np.ndarray, rest: float, onset: float) -> np.ndarray:
    """A distance that follows s until ``onset`` and then settles smoothly towards ``rest`` > 0."""
    span = onset - rest
    return np.where(s >= onset, s, rest + span * np.exp((np.minimum(s, onset) - onset) / span))


def _lag(x: np.ndarray, dt: float, tau: float) -> np.ndarray:
    """First-order lag along axis 0 (the robot following a moving equilibrium)."""
    a = 1.0 - math.exp(-dt / tau)
    y = np.array(x, dtype=float, copy=True)
    for k in range(1, y.shape[0]):
        y[k] = y[k - 1] + a * (x[k] - y[k - 1])
    return y


def refresh_synthetic_walls(log: dict, meta: Mapping, *, stiffness: float = 10.0, d_min: float = 1e-3) -> None:
    """Recompute ``wall_distance``, ``sigma`` and ``tau_walls`` of a synthetic log from ``link_positions``.

    Uses the walls of ``meta`` and sigma = (1/2)(1/d - 1/x)^2 (gamma = 2),
    held at d_min below it; lets a test move a link and keep the log consistent.
    """
    dicts = _wall_dicts(meta)
    names = [str(n) for n in log["wall_names"]]
    x = activation_distances(meta, names)
    p = np.asarray(log["link_positions"], dtype=float)
    n_samples, n_links = p.shape[:2]
    d = np.zeros((n_samples, n_links, len(names)))
    for w, wn in enumerate(names):
        d[:, :, w] = signed_distance_to_wall(p, dicts[wn])
    dc = np.maximum(d, d_min)
    sigma = np.where(d <= x, 0.5 * (1.0 / dc - 1.0 / x) ** 2, 0.0)
    log["wall_distance"] = d
    log["sigma"] = sigma
    tau = np.zeros((n_samples, 7))
    jac = log["_jacobian"]
    for w, wn in enumerate(names):
        normal = wall_normal(dicts[wn])
        for l in range(n_links):
            force = (sigma[:, l, w] * stiffness * np.abs(dc[:, l, w]))[:, None] * normal
            tau += force @ jac[l]
    log["tau_walls"] = tau


def synthetic_run(scenario: str = "corner", *, dt: float = 0.01) -> tuple[dict, dict]:
    """A plausible run log and its meta, shaped like the real ones, for tests and plots.

    ``"corner"`` (scenario 1): the desired end-effector point runs behind C1
    (x = 0.5 m) at 4 s, into the corner behind C1 and C2 (z = 0.9 m) from 6 to
    9 s, along C2 and back out by 15 s; the end effector settles about 12 mm
    in front of each wall and lags the trajectory by about 0.15 s.

    ``"links"`` (scenario 2): hands push links 4, 6 and 7 down onto C3
    (z = 0.2 m), all three inside its zone together for about 6 s, and let go
    at 12.5 s (``meta['release_time']``); the desired pose is fixed.

    ``"joints"`` (scenario 3): a hand drags the end effector 0.2 m off its
    desired pose (lambda falls to about 0.05) while hands push joints 2, 4 and 6
    towards their limits (2 and 6 upper, 4 lower), all three inside their zones
    together for about 8 s; release at 16 s.

    Signals follow simple smooth models (minimum-jerk paths, a soft stop in
    front of each wall or limit, a first-order lag), not a simulation; the
    energy, torque terms and sigma are computed from them with Table I gains.
    The private ``_jacobian`` entry is what :func:`refresh_synthetic_walls` uses.
    """
    link_names = ["iiwa_link_4", "iiwa_link_6", "iiwa_link_7"]
    rest, onset = 0.02, 0.045  # where the wall force (about 90 N at 20 mm) holds the push
    q0 = np.array([0.0, 0.8, 0.0, -1.2, 0.0, 1.0, 0.0])
    hands: dict[str, np.ndarray] = {}
    if scenario == "corner":
        duration, wall_names = 20.0, ["C1", "C2"]
        t = np.arange(0.0, duration + dt / 2, dt)
        p0 = np.array([0.40, -0.10, 0.80])
        pd = _min_jerk_path(
            t,
            [(1.0, p0), (4.0, [0.56, -0.05, 0.80]), (6.0, [0.56, 0.0, 0.96]), (9.0, [0.56, 0.0, 0.96]),
             (12.0, [0.42, 0.08, 0.96]), (15.0, [0.40, 0.10, 0.80])],
        )
        target = pd.copy()
        for wn in wall_names:
            n, c0 = wall_normal({"corners": SYNTHETIC_WALLS[wn]}), np.asarray(SYNTHETIC_WALLS[wn][0])
            s = (target - c0) @ n
            target += (_soft_stop(s, rest, onset) - s)[:, None] * n
        pe = _lag(target, dt, 0.15)
        p7 = pe
        p6 = pe + np.array([-0.07, 0.0, -0.06])
        p4 = np.array([0.10, 0.0, 0.60]) + 0.3 * (pe - p0)
        release = None
    elif scenario == "links":
        duration, wall_names = 22.0, ["C3"]
        t = np.arange(0.0, duration + dt / 2, dt)
        starts = {"iiwa_link_4": [0.10, 0.0, 0.60], "iiwa_link_6": [0.32, 0.0, 0.50], "iiwa_link_7": [0.40, 0.0, 0.45]}
        pushes = {"iiwa_link_6": (2.0, 6.0), "iiwa_link_4": (3.0, 7.0), "iiwa_link_7": (3.5, 7.5)}
        release = 12.5
        pos = {}
        for ln in link_names:
            a = np.asarray(starts[ln], dtype=float)
            low = a + np.array([0.02, 0.0, 0.17 - a[2]])
            t0, t1 = pushes[ln]
            hand_target = _min_jerk_path(t, [(t0, a), (t1, low), (release, low)])
            # Let go: the robot's own spring brings the link back, at a speed the energy bound allows.
            back = _min_jerk_path(t, [(release, low), (release + 2.0, a)])
            hand_target[t >= release] = back[t >= release]
            s = hand_target[:, 2] - 0.2
            target = hand_target.copy()
            target[:, 2] = 0.2 + _soft_stop(s, rest, onset)
            pos[ln] = _lag(target, dt, 0.3)
            hands[f"hand_{ln.split('_')[-1]}"] = hand_target - pos[ln]  # turned into forces below
        p4, p6, p7 = pos["iiwa_link_4"], pos["iiwa_link_6"], pos["iiwa_link_7"]
        pe = p7
        pd = np.tile(starts["iiwa_link_7"], (t.size, 1))
    elif scenario == "joints":
        duration, wall_names = 22.0, ["C3"]
        t = np.arange(0.0, duration + dt / 2, dt)
        release = 16.0
        pd = np.tile([0.35, 0.0, 0.60], (t.size, 1))
        drag = _min_jerk_path(
            t, [(1.0, [0, 0, 0]), (4.0, [0.0, 0.2, 0.0]), (release, [0.0, 0.2, 0.0]), (release + 3.0, [0, 0, 0])]
        )
        pe = pd + _lag(drag, dt, 0.4)
        hands["hand_ee"] = np.where(t[:, None] < release, np.clip(300.0 * (pd + drag - pe) + [0, 40.0, 0], -60.0, 60.0), 0.0)
        p7 = pe
        p6 = pe + np.array([-0.07, 0.0, 0.05])
        p4 = np.array([0.10, 0.0, 0.60]) + 0.3 * (pe - pd)
    else:
        raise ValueError(f"scenario must be 'corner', 'links' or 'joints', got {scenario!r}")

    n_samples = t.size
    hard_lo, hard_hi = -_HARD_UPPER, _HARD_UPPER.copy()
    lo, hi = hard_lo + 0.05, hard_hi - 0.05
    # Joints follow the end effector through a fixed local map; scenario 3 pushes three of them.
    rng = np.random.default_rng(7)
    jac = rng.normal(0.0, 0.25, size=(3, 3, 7))
    for l, last_joint in enumerate((4, 6, 7)):
        jac[l, :, last_joint:] = 0.0
    q = q0 + (pe - pe[0]) @ np.linalg.pinv(jac[2]).T
    if scenario == "joints":
        qj = 0.2
        pushes = {1: (3.0, 9.0, +1), 3: (4.0, 10.0, -1), 5: (5.0, 11.0, +1)}
        for j, (t0, t1, side) in pushes.items():
            limit = hi[j] if side > 0 else lo[j]
            d0 = abs(limit - q0[j])
            knots = [(t0, [d0]), (t1, [-0.05]), (release, [-0.05]), (release + 4.0, [d0])]
            dist_target = _min_jerk_path(t, knots)[:, 0]
            dist = _lag(_soft_stop(dist_target, 0.035, 0.85 * qj), dt, 0.3)
            q[:, j] = limit - side * dist
            hands[f"hand_joint_{j + 1}"] = np.zeros((n_samples, 3))
            hands[f"hand_joint_{j + 1}"][:, 2] = np.where(t < release, np.clip(200.0 * (dist - dist_target), 0.0, 50.0), 0.0)
    v = np.gradient(q, t, axis=0)

    log: dict[str, Any] = {
        "time": t,
        "q": q,
        "v": v,
        "ee_position": pe,
        "ee_desired_position": pd,
        "link_positions": np.stack([p4, p6, p7], axis=1),
        "link_names": np.array(link_names),
        "wall_names": np.array(wall_names),
        "_jacobian": jac,
    }
    walls = [{"name": wn, "corners": SYNTHETIC_WALLS[wn], "links": list(link_names)} for wn in wall_names]
    meta: dict[str, Any] = {
        "E_max": 2.0,
        "activation_distance": [0.05] * len(wall_names),
        "joint_activation": 0.2,
        "joint_lower": lo.tolist(),
        "joint_upper": hi.tolist(),
        "hard_lower": hard_lo.tolist(),
        "hard_upper": hard_hi.tolist(),
        "walls": walls,
        "wall_stiffness": 10.0,
        "scenario_name": f"synthetic_{scenario}",
        "description": f"synthetic {scenario} run (smooth models, not a simulation)",
    }
    if release is not None:
        meta["release_time"] = release
    refresh_synthetic_walls(log, meta)
    if scenario == "links":
        # Each hand balances the wall's push on its link, plus a spring towards its target, capped.
        for l, ln in enumerate(link_names):
            key = f"hand_{ln.split('_')[-1]}"
            wall_push = log["sigma"][:, l, 0] * meta["wall_stiffness"] * np.maximum(log["wall_distance"][:, l, 0], 1e-3)
            force = 300.0 * hands[key]
            force[:, 2] -= wall_push
            scale = np.minimum(1.0, 100.0 / np.maximum(np.linalg.norm(force, axis=1), 1e-12))
            hands[key] = np.where(t[:, None] < release, force * scale[:, None], 0.0)

    # Energy scaling (controller.md section 2), translation only, Table I gains.
    kt, e_max = 2000.0, 2.0
    err = pd - pe
    T = 0.5 * np.sum(_M_DIAG * v**2, axis=1)
    U = 0.5 * kt * np.sum(err**2, axis=1)
    lam = np.where(T + U <= e_max, 1.0, np.clip((e_max - T) / np.maximum(U, 1e-12), 0.0, 1.0))
    tau_motion = np.einsum("ni,ij->nj", lam[:, None] * kt * err, jac[2])
    B = 5.0
    vbv = B * np.sum(v**2, axis=1)
    p_drive = np.sum(tau_motion * v, axis=1)
    beta = np.where(p_drive - vbv <= 0.5, 1.0, (p_drive - 0.5) / np.maximum(vbv, 1e-9))
    dl = np.maximum(q - lo, 1e-3)
    du = np.maximum(hi - q, 1e-3)
    omega, qj = 0.025, 0.2
    tau_jla = np.where(dl <= qj, omega / dl**2 * (1 / dl - 1 / qj), 0.0) - np.where(
        du <= qj, omega / du**2 * (1 / du - 1 / qj), 0.0
    )
    tau_damping = beta[:, None] * B * v
    tau_coriolis = 0.3 * v * np.abs(v)
    total = tau_motion - tau_damping + log["tau_walls"] + tau_jla + tau_coriolis
    log.update(
        {
            "tau_motion": tau_motion,
            "tau_damping": tau_damping,
            "tau_jla": tau_jla,
            "tau_coriolis": tau_coriolis,
            "tau_commanded": np.clip(total, -_EFFORT, _EFFORT),
            "T": T,
            "U": U,
            "lambda": lam,
            "beta": beta,
            "P_motion": p_drive - vbv,
            "E_total": T + lam * U,
            "joint_limit_distance": np.minimum(q - lo, hi - q),
        }
    )
    if hands:
        log["hand_names"] = np.array(list(hands))
        log["hand_force"] = np.stack(list(hands.values()), axis=1)
    return log, meta
