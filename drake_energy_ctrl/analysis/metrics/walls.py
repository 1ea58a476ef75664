"""Claims about the walls: no crossing, no oscillation, return after the walls, tracking with an offset, sigma.

Each function measures one claim of the paper on one run (``log``, a mapping of
arrays, and ``model``, its ``RunModel``) and returns a ``Claim``; see
``metrics.core`` for how problems with the log become failed claims.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Mapping, Sequence

import numpy as np

from drake_energy_ctrl.config import claims
from drake_energy_ctrl.analysis.metrics.core import (
    FIRST_JOINT,
    JOINT_HYSTERESIS,
    WALL_HYSTERESIS,
    Claim,
    LogProblem,
    NotExercised,
    _fmt_t,
    _guard,
    _joint_indices,
    _signal,
    _time,
    desired_still_mask,
    reversal_indices,
    runs,
)
from drake_energy_ctrl.analysis.metrics.selection import (
    _pair_label,
    _pair_signal,
    desired_wall_state,
    joint_zones,
    select_pairs,
)

if TYPE_CHECKING:  # annotations only: read a run model, never build one here
    from drake_energy_ctrl.wiring.run_model import RunModel


def min_wall_distance(
    log: Mapping,
    model: RunModel,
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
        pairs = select_pairs(model, links, walls)
        d = _pair_signal(log, model, "wall_distance", pairs)
        sel = np.stack([d[:, l, w] for l, w in pairs], axis=1)
        i, k = np.unravel_index(np.argmin(sel), sel.shape)
        value = float(sel[i, k])
        label = _pair_label(model, pairs[k])
        passed = value > 0
        per_pair = ", ".join(f"{_pair_label(model, p)} {1e3 * sel[:, j].min():.1f} mm" for j, p in enumerate(pairs))
        verdict = "stays in front" if passed else "CROSSES the wall"
        detail = f"closest: {label} at {_fmt_t(t[i])}, {1e3 * value:.2f} mm ({verdict}); per pair: {per_pair}"
        if not passed:
            behind = (sel <= 0).any(axis=1)
            detail += f"; on or behind a wall during {behind.sum()} sample(s) from {_fmt_t(t[np.argmax(behind)])}"
        return dict(value=value, passed=passed, detail=detail, data={"pair": label, "time": float(t[i])})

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
    model: RunModel,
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
    """No oscillation: at most ``max_per_approach`` reversals per approach (the paper's claim).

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
    claims.Reversals(
        links=links, walls=walls, joints=joints, h=h, max_per_approach=max_per_approach, still_window=still_window
    ).check()
    h = float(h if h is not None else (JOINT_HYSTERESIS if joints is not None else WALL_HYSTERESIS))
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
            dist, zone = joint_zones(log, model)
            for j in jidx:
                records += _count_approaches(t, dist[:, j], zone[:, j], h, still, f"joint {j + FIRST_JOINT}")
        else:
            pairs = select_pairs(model, links, walls)
            d = _pair_signal(log, model, "wall_distance", pairs)
            x = model.activation_distances()
            for l, w in pairs:
                records += _count_approaches(t, d[:, l, w], d[:, l, w] < x[w], h, still, _pair_label(model, (l, w)))
        total = sum(r["reversals"] for r in records)
        ignored = sum(r["ignored"] for r in records)
        data = {"approaches": records, "total": total, "ignored": ignored}
        if not records:
            passed = not require_approach
            why = "the claim was not exercised" if require_approach else "nothing to count"
            return dict(
                value=0.0,
                passed=passed,
                exercised=not require_approach,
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
    model: RunModel,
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
    of every wall in ``walls`` (default: all walls of the run).  The value is the
    time from the release until the end-effector error ``|ee - desired|`` falls
    within ``tol`` and stays there to the end of the log, which must go on for at
    least ``min_hold`` seconds after that.  Passes when the value <= ``bound`` (s).
    """
    claims.ReturnToDesired(tol=tol, bound=bound, min_hold=min_hold).check()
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
            if release_time > t[-1]:  # the run ended before the release: it never got to test the return
                raise NotExercised(f"release_time {release_time} s is after the log's end ({t[0]:.2f}-{t[-1]:.2f} s)")
            if not t[0] <= release_time:
                raise LogProblem(f"release_time {release_time} s is outside the log ({t[0]:.2f}-{t[-1]:.2f} s)")
            i_r = int(np.searchsorted(t, release_time, side="left"))
            t_r = float(release_time)
            what = f"release at {_fmt_t(t_r)}"
        else:
            inside = desired_wall_state(log, model, walls)["in_zone"].any(axis=1)
            if not inside.any():
                raise NotExercised(
                    "the desired point never enters an activation zone and no release_time was "
                    "given: there is nothing to return from"
                )
            last = int(np.nonzero(inside)[0][-1])
            if last == t.size - 1:
                raise NotExercised("the desired point is still inside an activation zone when the log ends")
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
        exercised = True
        if hold < min_hold and passed:  # back in time, but too late in the log to see it stay: not tested
            passed = exercised = False
            detail += f"; but the log ends {hold:.2f} s later, too soon to tell it stays (need {min_hold:g} s)"
        return dict(
            value=value, passed=passed, detail=detail, data={"t_release": t_r, "t_settled": t_s}, exercised=exercised
        )

    return _guard(head, body)


def tracking_offset(
    log: Mapping,
    model: RunModel,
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
    claims.TrackingOffset(max_tangential=max_tangential).check()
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
        state = desired_wall_state(log, model, walls)
        names, behind = state["names"], state["behind"]
        de = state["ee_distance"]
        x = model.activation_distances(names)
        normals = np.stack([model.wall(n).shape.normal for n in names])
        anyb = behind.any(axis=1)
        if not anyb.any():
            raise NotExercised("the desired point is never behind a wall: the scenario does not exercise this claim")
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
    model: RunModel,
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
        t = _time(log)
        pairs = select_pairs(model, links, walls)
        d = _pair_signal(log, model, "wall_distance", pairs)
        sig = _pair_signal(log, model, "sigma", pairs)
        x = model.activation_distances()
        violations, notes, data, entered, missed = 0, [], {}, 0, 0
        explicit = links is not None or walls is not None
        for l, w in pairs:
            label = _pair_label(model, (l, w))
            dl, sl = d[:, l, w], sig[:, l, w]
            inside = dl < x[w]
            outside = dl > x[w]
            if not inside.any():
                if explicit:
                    notes.append(f"{label}: never inside its zone")
                    violations += int(require_entry)
                    missed += int(require_entry)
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
            missed += int(require_entry and not explicit)
        # Only pairs that never entered count against it: the run did not test the claim (on them).
        exercised = not (missed and violations == missed)
        return dict(
            value=float(violations), passed=violations == 0, detail="; ".join(notes), data=data, exercised=exercised
        )

    return _guard(head, body)
