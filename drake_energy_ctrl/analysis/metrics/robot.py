"""Claims about the robot as a whole: the energy bound, the joint limits, constraints acting together, free guiding.

Each function measures one claim of the paper on one run (``log`` and its
``RunModel``) and returns a ``Claim``; see ``metrics.core``.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Mapping, Sequence

import numpy as np

from drake_energy_ctrl.config import claims
from drake_energy_ctrl.analysis.metrics.core import (
    FIRST_JOINT,
    Claim,
    LogProblem,
    _fmt_t,
    _guard,
    _joint_indices,
    _signal,
    _time,
    runs,
)
from drake_energy_ctrl.analysis.metrics.selection import _pair_label, _pair_signal, joint_zones, select_pairs

if TYPE_CHECKING:  # annotations only: read a run model, never build one here
    from drake_energy_ctrl.wiring.run_model import HandInfo, RunModel


def energy_bound(log: Mapping, model: RunModel, *, slack: float = 0.01, name: str = "energy_bound") -> Claim:
    """E_total <= E_max at every sample, with relative slack; value is max E_total / E_max."""
    claims.EnergyBound(slack=slack).check()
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
        e_max = model.E_max
        ratio = e / e_max
        i = int(np.argmax(ratio))
        over = ratio > 1 + slack
        passed = not over.any()
        detail = f"peak E_total {e[i]:.3f} J at {_fmt_t(t[i])} (E_max {e_max:g} J)"
        if over.any():
            detail += f"; above the bound in {over.sum()} sample(s), first at {_fmt_t(t[np.argmax(over)])}"
        return dict(value=float(ratio[i]), passed=passed, detail=detail, data={"time": float(t[i])})

    return _guard(head, body)


def joint_limits(
    log: Mapping,
    model: RunModel,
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
    claims.JointLimits(joints=joints, touch_tol=touch_tol).check()
    jidx = _joint_indices(joints)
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
        lo, hi = model.joint_limits.q_lower, model.joint_limits.q_upper
        hlo, hhi = model.hard_lower, model.hard_upper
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


def _active_mask(log, model, links, walls, joints) -> tuple[np.ndarray, list[str]]:
    if joints is not None:
        if links is not None or walls is not None:
            raise ValueError("give either joints or links/walls, not both")
        _, zone = joint_zones(log, model)
        jidx = _joint_indices(joints)
        inside = zone[:, jidx]
        return inside.all(axis=1), [f"joint {j + FIRST_JOINT}" for j in jidx]
    pairs = select_pairs(model, links, walls)
    d = _pair_signal(log, model, "wall_distance", pairs)
    x = model.activation_distances()
    inside = np.stack([d[:, l, w] < x[w] for l, w in pairs], axis=1)
    return inside.all(axis=1), [_pair_label(model, p) for p in pairs]


def simultaneous_intervals(
    log: Mapping,
    model: RunModel,
    *,
    links: Sequence[str] | None = None,
    walls: Sequence[str] | None = None,
    joints: Sequence[int] | None = None,
) -> list[tuple[float, float]]:
    """Time intervals (start, end) in s where all selected pairs (or joints) are in their zones.

    Raises LogProblem when the log cannot tell (plots catch it).
    """
    t = _time(log)
    mask, _ = _active_mask(log, model, links, walls, joints)
    return [(float(t[s]), float(t[e - 1])) for s, e in runs(mask)]


def simultaneous_activity(
    log: Mapping,
    model: RunModel,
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
    claims.SimultaneousActivity(links=links, walls=walls, joints=joints, min_duration=min_duration).check()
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
        mask, labels = _active_mask(log, model, links, walls, joints)
        intervals = [(float(t[s]), float(t[e - 1])) for s, e in runs(mask)]
        data = {"intervals": intervals, "members": labels}
        if not intervals:
            return dict(
                value=0.0,
                passed=min_duration <= 0,
                exercised=min_duration <= 0,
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


def _hand_entries(model: RunModel, hands: Sequence[str] | None) -> list[HandInfo]:
    """The Cartesian hands of the run (all, or those named), LogProblem if none."""
    entries = [h for h in model.hands if h.link]
    known = [h.name for h in entries]
    if hands is not None:
        unknown = [h for h in hands if h not in known]
        if unknown:
            raise LogProblem(f"unknown Cartesian hand(s) {unknown}; the run has {known}")
        entries = [h for h in entries if h.name in hands]
    if not entries:
        raise LogProblem("the run has no Cartesian hand (a hand with a 'link')")
    return entries


def _any_zone_active(log: Mapping, model: RunModel) -> np.ndarray:
    """Per sample: is any constrained (link, wall) pair or any joint inside its activation zone?"""
    t = _time(log)
    active = np.zeros(t.size, dtype=bool)
    if model.walls and "wall_distance" in log:
        pairs = select_pairs(model)
        d = _pair_signal(log, model, "wall_distance", pairs)
        x = model.activation_distances()
        for l, w in pairs:
            active |= d[:, l, w] < x[w]
    _, zone = joint_zones(log, model)
    return active | zone.any(axis=1)


def freely_movable(
    log: Mapping,
    model: RunModel,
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
    names; default all hands of the run that hold a ``link``) holds the
    robot, from ``settle`` s after its contact to its release, while no
    constrained (link, wall) pair is inside its wall's activation zone and no
    joint inside its joint-limit zone.  The value is the largest force of those
    hands there (``hand_force``), passing when <= ``max_force``.  It fails too
    when the motion spring acts at all (max ``U`` or max ``|tau_motion|`` above
    ``spring_tol``, J and N m) or when the run guides freely for less than
    ``min_duration`` s (the claim was not exercised).  A spring that pulls the
    robot back (automatic mode) makes the hand press up to its force cap.
    """
    claims.FreelyMovable(max_force=max_force, settle=settle, min_duration=min_duration, spring_tol=spring_tol).check()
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
        names = list(model.hand_names)
        if force.shape[1] != len(names):
            raise LogProblem(f"hand_force has {force.shape[1]} hands, hand_names {len(names)}")
        entries = _hand_entries(model, hands)
        free = ~_any_zone_active(log, model)
        fmag = np.linalg.norm(force, axis=2)
        guided = np.zeros(t.size, dtype=bool)
        value = 0.0
        worst = None
        for h in entries:
            k = names.index(h.name)
            release = h.release
            end = float(release) if release is not None else float(t[-1])
            mine = free & (t >= h.contact + settle) & (t <= end)
            guided |= mine
            if mine.any():
                i = int(np.argmax(np.where(mine, fmag[:, k], -np.inf)))
                if fmag[i, k] >= value:
                    value, worst = float(fmag[i, k]), (h.name, float(t[i]))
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
        # Too little free guiding, and nothing wrong in it: the run did not test the claim.
        exercised = duration >= min_duration or (value > max_force or spring)
        if spring:
            detail += " -- the motion spring ACTS"
        if duration < min_duration:
            detail += f" -- not exercised (needs {min_duration:g} s of free guiding)"
        return dict(
            value=value if worst is not None else math.nan,
            passed=passed,
            exercised=exercised,
            detail=detail,
            data={"duration": duration, "U_max": u_max, "tau_motion_max": tau_max},
        )

    return _guard(head, body)
