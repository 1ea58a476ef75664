"""The paper's figures: Fig. 3 (end effector vs desired), Fig. 4 (energy), Fig. 6 (links at a wall), Fig. 7 (joint limits)."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Mapping, Sequence

import numpy as np
from matplotlib.figure import Figure

from drake_energy_ctrl.analysis import metrics
from drake_energy_ctrl.analysis.metrics import LogProblem
from drake_energy_ctrl.analysis.plots.common import (
    _ACTIVATION,
    _AXES,
    SkipFigure,
    _activation,
    _ee_link,
    _intervals,
    _legend,
    _need,
    _save,
    _shade,
    _title,
    _together,
    _wall_axis,
    _ylim_with,
)

if TYPE_CHECKING:  # annotations only: read a run model, never build one here
    from drake_energy_ctrl.wiring.run_model import RunModel, WallInfo


def plot_fig3(log: Mapping, model: RunModel, path: Path, *, ee_link: str | None = None, dpi: int = 120) -> Path:
    """Fig. 3: end-effector and desired position per axis, walls and activation bands."""
    _need(log, "fig3", "time", "ee_position", "ee_desired_position")
    t = np.asarray(log["time"], dtype=float)
    pe = np.asarray(log["ee_position"], dtype=float)
    pd = np.asarray(log["ee_desired_position"], dtype=float)
    walls = model.walls
    act = _activation(model)
    link = _ee_link(model, ee_link)
    wall_names = model.wall_names
    together = _intervals(log, model, links=[link]) if link is not None else []
    try:
        wall_count = len({w for _, w in metrics.select_pairs(model, [link], None)}) if link else 0
    except LogProblem:
        wall_count = 0
    fig = Figure(figsize=(12, 8.5), layout="constrained")
    axes = fig.subplots(3, 1, sharex=True)
    together_label = None
    if link is not None and wall_count >= 1:
        active = [wall_names[w] for _, w in metrics.select_pairs(model, [link], None)]
        together_label = f"{' and '.join(active)} active together" if len(active) > 1 else f"{active[0]} active"
    manual = model.manual_guidance
    desired_label = "desired (follows the robot: manual guidance)" if manual else "desired"
    for a, ax in enumerate(axes):
        levels = []
        ax.plot(t, pd[:, a], color="black", ls="--", lw=1.3, label=desired_label)
        ax.plot(t, pe[:, a], color="tab:blue", lw=1.6, label="end effector")
        for w in walls:
            spec = _wall_axis(w)
            if spec is None or spec[0] != a:
                continue
            _, coord, sign = spec
            ax.axhline(coord, color="dimgray", lw=2.0, label=f"wall {w.name} ({_AXES[a]} = {coord:g} m)")
            levels.append(coord)
            x = act.get(w.name)
            if x:
                lo, hi = sorted((coord, coord + sign * x))
                ax.axhspan(lo, hi, color="gray", alpha=0.18, lw=0, label=f"{w.name} activation band ({1e3 * x:g} mm)")
                ax.axhline(coord + sign * x, **_ACTIVATION)
                levels.append(coord + sign * x)
        if together_label:
            _shade(ax, together, together_label)
        if not together and link is not None:
            # No two walls at once: show when each wall restricting this axis acts on the end effector.
            for w in walls:
                spec = _wall_axis(w)
                if spec is not None and spec[0] == a:
                    for k, (t0, t1) in enumerate(_intervals(log, model, links=[link], walls=[w.name])):
                        ax.axvspan(
                            t0,
                            t1,
                            color="tab:orange",
                            alpha=0.12,
                            lw=0,
                            label=f"{w.name} acts on the end effector" if k == 0 else None,
                        )
        _ylim_with(ax, [pe[:, a], pd[:, a]], levels, min_span=0.02)
        ax.set_ylabel(f"{_AXES[a]} (m)")
        ax.grid(alpha=0.3)
        _legend(ax)
    axes[-1].set_xlabel("time (s)")
    axes[0].set_title(_title(model, "end-effector position vs desired (Fig. 3)"))
    return _save(fig, path, dpi)


def plot_fig4(log: Mapping, model: RunModel, path: Path, *, dpi: int = 120) -> Path:
    """Fig. 4: E_total, T, lambda U, E_fields and E_max over time, lambda on a second axis."""
    _need(log, "fig4", "time", "E_total", "T", "U", "lambda")
    t = np.asarray(log["time"], dtype=float)
    lam = np.asarray(log["lambda"], dtype=float)
    e_max = model.E_max
    fig = Figure(figsize=(12, 5), layout="constrained")
    ax = fig.subplots()
    ax.plot(t, log["E_total"], color="tab:blue", lw=2.4, label="E_total = T + lambda U", zorder=3)
    ax.plot(t, log["T"], color="tab:green", lw=1.2, label="T (kinetic)")
    ax.plot(t, lam * np.asarray(log["U"], dtype=float), color="tab:orange", lw=1.2, label="lambda U (scaled spring)")
    if "E_fields" in log:  # the fields' energy counted too (terms/field_energy.py); older logs lack it
        ax.plot(t, log["E_fields"], color="tab:gray", lw=1.2, ls="-.", label="E_fields = E_total + V_walls + V_jla")
    ax.axhline(e_max, color="tab:red", ls="--", lw=1.5, label=f"E_max = {e_max:g} J")
    together, together_label = _together(log, model)
    _shade(ax, together, together_label)
    ax.set_ylim(bottom=min(0.0, ax.get_ylim()[0]), top=max(1.25 * e_max, ax.get_ylim()[1]))
    ax.set_xlabel("time (s)")
    ax.set_ylabel("energy (J)")
    ax.grid(alpha=0.3)
    ax2 = ax.twinx()
    ax2.plot(t, lam, color="tab:purple", lw=1.0, ls=":", label="lambda (right axis)")
    ax2.set_ylim(-0.05, 1.1)
    ax2.set_ylabel("lambda (-)", color="tab:purple")
    h1, l1 = ax.get_legend_handles_labels()
    h2, l2 = ax2.get_legend_handles_labels()
    # Below the axes: the right side holds lambda's scale.
    ax.legend(h1 + h2, l1 + l2, fontsize=8, loc="upper center", bbox_to_anchor=(0.5, -0.13), ncols=5)
    ax.set_title(_title(model, "energy and its scaling (Fig. 4)"))
    return _save(fig, path, dpi)


def _hands_on(log: Mapping, model: RunModel, link: str | None = None, joint: int | None = None):
    """(name, signal) of the hands holding ``link`` (force, N x 3) or turning joint ``joint`` (1-7; torque, N)."""
    out = []
    for k, h in enumerate(model.hands):
        if link is not None and h.link == link and "hand_force" in log:
            out.append((h.name, np.asarray(log["hand_force"], dtype=float)[:, k]))
        if joint is not None and h.joint == f"iiwa_joint_{joint}" and "hand_torque" in log:
            out.append((h.name, np.asarray(log["hand_torque"], dtype=float)[:, k]))
    return out


def _pick_wall(log, model: RunModel, wall: str | None) -> WallInfo:
    walls = {w.name: w for w in model.walls}
    if wall is not None:
        if wall not in walls:
            raise SkipFigure(f"fig6: no wall {wall!r} in the run (walls: {list(walls)})")
        return walls[wall]
    # The wall most links come close to, among those that restrict one axis.
    best, best_score = None, -1
    d = log.get("wall_distance")
    wall_names = list(model.wall_names)
    for name, w in walls.items():
        if _wall_axis(w) is None:
            continue
        score = 0
        if d is not None:
            score = int(np.sum(np.nanmin(np.asarray(d)[:, :, wall_names.index(name)], axis=0) < w.activation_distance))
        if score > best_score:
            best, best_score = w, score
    if best is None:
        raise SkipFigure("fig6 needs a wall that restricts one axis (a plane normal to x, y or z)")
    return best


def plot_fig6(
    log: Mapping,
    model: RunModel,
    path: Path,
    *,
    wall: str | None = None,
    links: Sequence[str] | None = None,
    dpi: int = 120,
) -> Path:
    """Fig. 6: link positions along a wall's normal vs the wall, and their repelling forces.

    ``wall`` defaults to the axis-aligned wall that most links enter (C3 in
    scenario 2), ``links`` to the links it acts on that enter its zone.  The
    force is this wall's, ``sigma * l * |d|`` with the wall's stiffness l; without
    ``sigma`` it is the logged ``wall_force``, which sums all walls.
    """
    _need(log, "fig6", "time", "link_positions", "wall_distance")
    if "wall_force" not in log and "sigma" not in log:
        raise SkipFigure("fig6 needs 'wall_force' or 'sigma' for the repelling forces, the log has neither")
    w = _pick_wall(log, model, wall)
    wname = w.name
    axis, coord, sign = _wall_axis(w)
    link_names, wall_names = model.point_names, list(model.wall_names)
    try:
        pairs = metrics.select_pairs(model, links, [wname])
    except LogProblem as exc:
        raise SkipFigure(f"fig6: {exc}") from None
    x = w.activation_distance
    t = np.asarray(log["time"], dtype=float)
    pos = np.asarray(log["link_positions"], dtype=float)
    d = np.asarray(log["wall_distance"], dtype=float)
    wi = wall_names.index(wname)
    if links is None and x:
        # By default only the links that come into the zone, as in the paper's figure.
        entering = [(l, w) for l, w in pairs if np.nanmin(d[:, l, w], initial=np.inf) < x]
        pairs = entering or pairs
    fig = Figure(figsize=(12, 7.5), layout="constrained")
    ax, axf = fig.subplots(2, 1, sharex=True)
    colors = [f"C{k}" for k in range(10)]
    together = _intervals(log, model, links=[link_names[l] for l, _ in pairs], walls=[wname])
    for k, (l, _) in enumerate(pairs):
        ax.plot(t, pos[:, l, axis], color=colors[k % 10], lw=1.5, label=link_names[l])
    ax.axhline(coord, color="dimgray", lw=2.0, label=f"wall {wname} ({_AXES[axis]} = {coord:g} m)")
    if x:
        ax.axhline(coord + sign * x, label=f"activation distance ({1e3 * x:g} mm)", **_ACTIVATION)
    _shade(ax, together, "all inside together")
    _ylim_with(ax, [pos[:, l, axis] for l, _ in pairs], [coord, coord + sign * (x or 0.0)], min_span=0.02)
    ax.set_ylabel(f"link {_AXES[axis]} (m)")
    ax.grid(alpha=0.3)
    _legend(ax)
    ax.set_title(_title(model, f"links at wall {wname} (Fig. 6)"))
    if "sigma" in log:
        # This wall's own force (the logged wall_force sums all walls).
        stiffness, d_min = w.stiffness, model.d_min
        sig = np.asarray(log["sigma"], dtype=float)
        fvalues = {l: sig[:, l, wi] * stiffness * np.maximum(np.abs(d[:, l, wi]), d_min) for l, _ in pairs}
        flabel = f"force on the link (N)\nsolid: {wname}'s sigma l |d|, l = {stiffness:g} N/m"
    else:
        force = np.linalg.norm(np.asarray(log["wall_force"], dtype=float), axis=-1)
        flabel = "force on the link (N)\nsolid: repelling force of all walls"
        fvalues = {l: force[:, l] for l, _ in pairs}
    for k, (l, _) in enumerate(pairs):
        axf.plot(t, fvalues[l], color=colors[k % 10], lw=1.5, label=link_names[l])
    # The people pressing the links against the wall (what the repelling force holds).
    normal = w.shape.normal
    for k, (l, _) in enumerate(pairs):
        for name, force in _hands_on(log, model, link_names[l]):
            axf.plot(
                t, -(force @ normal), color=colors[k % 10], lw=1.1, ls="--", label=f"{name}: push into {wname} (N)"
            )
    _shade(axf, together, None)
    axf.set_ylabel(flabel)
    axf.set_xlabel("time (s)")
    axf.grid(alpha=0.3)
    _legend(axf)
    return _save(fig, path, dpi)


def plot_fig7(
    log: Mapping, model: RunModel, path: Path, *, joints: Sequence[int] | None = None, dpi: int = 120
) -> Path:
    """Fig. 7: joint positions vs their limits and tau_JLA, one row per joint (numbered 1-7).

    ``joints`` defaults to the joints that enter their activation zones, or
    2, 4 and 6 (the paper's) when none does.
    """
    _need(log, "fig7", "time", "q", "tau_jla")
    t = np.asarray(log["time"], dtype=float)
    q = np.asarray(log["q"], dtype=float)
    tau = np.asarray(log["tau_jla"], dtype=float)
    limits = model.joint_limits
    lo, hi = limits.q_lower, limits.q_upper
    hlo, hhi = model.hard_lower, model.hard_upper
    try:
        _, zone = metrics.joint_zones(log, model)
    except LogProblem:
        zone = None
    if joints is None:
        entered = [j + 1 for j in range(7)] if zone is None else [j + 1 for j in range(7) if zone[:, j].any()]
        joints = entered if zone is not None and entered else [2, 4, 6]
    jidx = [int(j) - 1 for j in joints]
    if any(not 0 <= j < 7 for j in jidx):
        raise SkipFigure(f"fig7: joints are numbered 1 to 7, got {list(joints)}")
    qj_lo, qj_hi = limits.q_activation_lower, limits.q_activation_upper
    together = _intervals(log, model, joints=[j + 1 for j in jidx]) if len(jidx) > 1 else []
    fig = Figure(figsize=(13, 2.4 * len(jidx) + 1.0), layout="constrained")
    grid = fig.subplots(len(jidx), 2, sharex=True, squeeze=False)
    for row, j in enumerate(jidx):
        ax, axt = grid[row]
        ax.plot(t, q[:, j], color="tab:blue", lw=1.6, label=f"q{j + 1}")
        # Draw the limit the joint comes nearer to, so the scale stays readable.
        upper = np.nanmin(hi[j] - q[:, j]) < np.nanmin(q[:, j] - lo[j])
        lim, hard, qj = (hi[j], hhi[j], qj_hi[j]) if upper else (lo[j], hlo[j], qj_lo[j])
        side = "upper" if upper else "lower"
        ax.axhline(lim, color="black", lw=1.8, label=f"{side} limit {lim:.3f} rad")
        if np.isfinite(hard):
            ax.axhline(hard, color="black", ls=":", lw=1.2, label=f"hard stop {hard:.3f} rad")
        boundary = (lim - qj if upper else lim + qj) if np.isfinite(qj) else np.nan
        if np.isfinite(boundary):
            ax.axhline(boundary, label=f"activation ({qj:g} rad)", **_ACTIVATION)
        _shade(ax, together, "all inside together" if row == 0 else None)
        _ylim_with(ax, [q[:, j]], [lim, hard, boundary])
        ax.set_ylabel(f"q{j + 1} (rad)")
        ax.grid(alpha=0.3)
        _legend(ax)
        axt.plot(t, tau[:, j], color="tab:orange", lw=1.5, label=f"tau_JLA,{j + 1}")
        for name, torque in _hands_on(log, model, joint=j + 1):
            axt.plot(t, torque, color="dimgray", lw=1.1, ls="--", label=f"{name} (pushing)")
        _shade(axt, together, None)
        axt.set_ylabel(f"torque on joint {j + 1} (N m)")
        axt.grid(alpha=0.3)
        _legend(axt)
    grid[-1, 0].set_xlabel("time (s)")
    grid[-1, 1].set_xlabel("time (s)")
    fig.suptitle(_title(model, "joint-limit avoidance (Fig. 7)"))
    return _save(fig, path, dpi)
