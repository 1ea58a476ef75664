"""Plots of a run, one per figure of the paper, as PNG files.

=========  ===================================================================
name       what it shows
=========  ===================================================================
fig3       end-effector position and desired position per axis (x, y, z), the
           walls that restrict each axis with their activation bands, and the
           interval where the end effector is inside all its walls' zones at
           once (red, like the paper's red zones; when that never happens,
           orange where each wall acts on it)
fig4       E_total, T, lambda U and E_max over time, lambda on a second axis;
           red where the run's constraints act together
fig6       the position of the links a wall acts on along its normal (z for
           C3) with the wall and its activation distance, and the repelling
           force on each link beside the force with which people's hands
           press it into the wall; the interval with all of them inside is red
fig7       joint positions against their limits (controller limit, activation
           boundary, hard stop) and tau_JLA beside the torque of the hand that
           turns the joint, one row per joint; the interval with all of them
           inside their zones is red
overview   distances to every wall (thin: each link, thick: the closest),
           sigma, joint-limit distances, the torque terms of eq. (2) and the
           hand forces when the log has them; red where the constraints act
           together
=========  ===================================================================

:func:`make_plots` draws the figures asked for.  A figure whose signals the log
lacks is skipped with a warning that names them (and reported through the
``skipped`` list), never an exception: a long run still gets its other plots.
Figures are drawn on ``matplotlib.figure.Figure`` objects with the Agg canvas,
so nothing depends on a display or on pyplot's global state.
"""

from __future__ import annotations

import logging
from pathlib import Path
from typing import TYPE_CHECKING, Callable, Mapping, Sequence

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from drake_energy_ctrl import metrics
from drake_energy_ctrl.metrics import LogProblem
from drake_energy_ctrl.terms import TORQUE_TERMS

if TYPE_CHECKING:  # annotations only: read a run model, never build one here
    from drake_energy_ctrl.run_model import RunModel, WallInfo


_logger = logging.getLogger(__name__)

#: File name of each figure in the output folder.
FIGURE_FILES = {
    "fig3": "fig3_ee_position.png",
    "fig4": "fig4_energy.png",
    "fig6": "fig6_link_walls.png",
    "fig7": "fig7_joint_limits.png",
    "overview": "overview.png",
}

_RED_ZONE = dict(color="tab:red", alpha=0.13, lw=0)
_ACTIVATION = dict(color="tab:red", ls="-.", lw=1.2)
_AXES = "xyz"


class SkipFigure(Exception):
    """The log cannot support a figure; the message says why."""


def _need(log: Mapping, figure: str, *keys: str) -> None:
    missing = [k for k in keys if k not in log]
    if missing:
        raise SkipFigure(f"{figure} needs {', '.join(repr(k) for k in missing)}, which the log does not have")


def _title(model: RunModel, what: str) -> str:
    return f"{model.name or 'run'}: {what}"


def _shade(ax, intervals: Sequence[tuple[float, float]], label: str | None) -> None:
    for k, (a, b) in enumerate(intervals):
        ax.axvspan(a, b, label=label if k == 0 else None, **_RED_ZONE)


def _save(fig: Figure, path: Path, dpi: int) -> Path:
    FigureCanvasAgg(fig)
    fig.savefig(path, dpi=dpi)
    return path


def _wall_axis(wall: WallInfo) -> tuple[int, float, float] | None:
    """(axis, coordinate of the plane, sign of the normal along it) if the wall restricts one axis."""
    n = wall.shape.normal
    axis = int(np.argmax(np.abs(n)))
    if abs(n[axis]) < 0.9:
        return None
    return axis, float(wall.shape.p_WC[axis]), float(np.sign(n[axis]))


def _activation(model: RunModel) -> dict[str, float]:
    return {w.name: w.activation_distance for w in model.walls}


def _ee_link(model: RunModel, ee_link: str | None) -> str | None:
    names = list(model.point_names)
    if ee_link is not None:
        return ee_link
    for candidate in ("iiwa_link_7", "iiwa_link_ee", "iiwa_link_ee_kuka"):
        if candidate in names:
            return candidate
    return names[-1] if names else None


def _intervals(log, model, **selection) -> list[tuple[float, float]]:
    try:
        return metrics.simultaneous_intervals(log, model, **selection)
    except (LogProblem, ValueError):
        return []


def _together(log, model) -> tuple[list[tuple[float, float]], str | None]:
    """The interval where the run's constraints act together, and its label.

    The (link, wall) pairs that enter their zones, all inside at once; else the
    joints that enter their zones, all inside at once; a single pair or joint
    gives the intervals where it alone acts.
    """
    try:
        pairs = metrics.select_pairs(model)
        d = np.asarray(log["wall_distance"], dtype=float)
        x = model.activation_distances()
        entering = [(l, w) for l, w in pairs if np.nanmin(d[:, l, w], initial=np.inf) < x[w]]
    except (LogProblem, KeyError, ValueError):
        entering = []
    links, walls = model.point_names, model.wall_names
    if entering:
        members = [f"{links[l]}/{walls[w]}" for l, w in entering]
        t = np.asarray(log["time"], dtype=float)
        inside = np.all([d[:, l, w] < x[w] for l, w in entering], axis=0)
        label = "all constraints active together" if len(entering) > 1 else f"{members[0]} active"
        return [(float(t[a]), float(t[b - 1])) for a, b in metrics.runs(inside)], label
    try:
        _, zone = metrics.joint_zones(log, model)
    except LogProblem:
        return [], None
    joints = [j + 1 for j in range(zone.shape[1]) if zone[:, j].any()]
    if not joints:
        return [], None
    label = "all joint limits active together" if len(joints) > 1 else f"joint {joints[0]}'s limit active"
    return _intervals(log, model, joints=joints), label


def _legend(ax, handles=None, labels=None) -> None:
    """Legend outside the axes on the right, so that it never hides a curve."""
    if handles is None:
        handles, labels = ax.get_legend_handles_labels()
    if handles:
        ax.legend(handles, labels, fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0)


def _ylim_with(
    ax, data: Sequence[np.ndarray], levels: Sequence[float], margin: float = 0.06, min_span: float = 0.0
) -> None:
    """Y range covering the curves and the horizontal lines (walls, limits) drawn across them.

    ``min_span`` keeps sub-millimetre wiggles of an unrestricted axis from
    filling the panel as if they were large motions.
    """
    values = [np.asarray(a, dtype=float).ravel() for a in data] + [np.asarray(levels, dtype=float)]
    values = np.concatenate(values)
    values = values[np.isfinite(values)]
    if values.size == 0:
        return
    lo, hi = float(values.min()), float(values.max())
    if hi - lo < min_span:
        mid = 0.5 * (lo + hi)
        lo, hi = mid - 0.5 * min_span, mid + 0.5 * min_span
    pad = margin * (hi - lo) if hi > lo else max(abs(hi), 1.0) * 0.05
    ax.set_ylim(lo - pad, hi + pad)


# ----------------------------------------------------------------------------
# The figures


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
                        ax.axvspan(t0, t1, color="tab:orange", alpha=0.12, lw=0,
                                   label=f"{w.name} acts on the end effector" if k == 0 else None)
        _ylim_with(ax, [pe[:, a], pd[:, a]], levels, min_span=0.02)
        ax.set_ylabel(f"{_AXES[a]} (m)")
        ax.grid(alpha=0.3)
        _legend(ax)
    axes[-1].set_xlabel("time (s)")
    axes[0].set_title(_title(model, "end-effector position vs desired (Fig. 3)"))
    return _save(fig, path, dpi)


def plot_fig4(log: Mapping, model: RunModel, path: Path, *, dpi: int = 120) -> Path:
    """Fig. 4: E_total, T, lambda U and E_max over time, lambda on a second axis."""
    _need(log, "fig4", "time", "E_total", "T", "U", "lambda")
    t = np.asarray(log["time"], dtype=float)
    lam = np.asarray(log["lambda"], dtype=float)
    e_max = model.E_max
    fig = Figure(figsize=(12, 5), layout="constrained")
    ax = fig.subplots()
    ax.plot(t, log["E_total"], color="tab:blue", lw=2.4, label="E_total = T + lambda U", zorder=3)
    ax.plot(t, log["T"], color="tab:green", lw=1.2, label="T (kinetic)")
    ax.plot(t, lam * np.asarray(log["U"], dtype=float), color="tab:orange", lw=1.2, label="lambda U (scaled spring)")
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
    force is this wall's, sigma * l * |d| with the wall's stiffness l; without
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
            axf.plot(t, -(force @ normal), color=colors[k % 10], lw=1.1, ls="--",
                     label=f"{name}: push into {wname} (N)")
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


_TORQUE_TERMS = ("tau_commanded",) + tuple(t.name for t in TORQUE_TERMS)  # eq. (2)'s terms, from terms.TERMS


def plot_overview(log: Mapping, model: RunModel, path: Path, *, dpi: int = 120) -> Path:
    """Overview: wall distances, sigma, joint-limit distances, torque terms, hand forces.

    Panels whose signals are missing are left out (their names are listed in the
    title); the figure is skipped only when the log has no ``time``.
    """
    _need(log, "overview", "time")
    t = np.asarray(log["time"], dtype=float)
    link_names, wall_names = model.point_names, model.wall_names
    panels: list[Callable] = []
    missing: list[str] = []
    try:
        pairs = metrics.select_pairs(model)
    except LogProblem:
        pairs = []
    act = _activation(model)
    colors = {w: f"C{k % 10}" for k, w in enumerate(wall_names)}

    def walls_panel(ax):
        d = np.asarray(log["wall_distance"], dtype=float)
        for w, wn in enumerate(wall_names):
            mine = [l for l, ww in pairs if ww == w]
            if not mine:
                continue
            for l in mine:
                ax.plot(t, d[:, l, w], color=colors[wn], lw=0.6, alpha=0.5)
            closest = np.nanmin(d[:, mine, w], axis=1)
            ax.plot(t, closest, color=colors[wn], lw=1.8, label=f"{wn}: closest link")
            if wn in act:
                ax.axhline(act[wn], **{**_ACTIVATION, "color": colors[wn]})
        ax.axhline(0.0, color="black", lw=1.0)
        ax.set_ylabel("distance to wall (m)")
        top = max(act.values()) * 3 if act else None
        selected = np.stack([d[:, l, w] for l, w in pairs], axis=1)
        near = top is not None and np.nanmin(selected, initial=np.inf) < top
        if near:
            ax.set_ylim(min(-0.005, np.nanmin(selected) - 0.005), top)
        cut = f", axis cut at {1e3 * top:g} mm" if near else ""
        ax.set_title(f"wall distances (thin: each link, thick: closest; dash-dot: activation{cut})", fontsize=9)

    def sigma_panel(ax):
        s = np.asarray(log["sigma"], dtype=float)
        active = [(l, w) for l, w in pairs if np.nanmax(np.abs(s[:, l, w]), initial=0.0) > 0]
        for l, w in active:
            ax.plot(t, s[:, l, w], lw=1.2, label=f"{link_names[l]}/{wall_names[w]}")
        if not active:
            ax.plot(t, np.zeros_like(t), color="gray", lw=1.0)
            ax.text(0.5, 0.75, "sigma = 0 throughout: no link enters an activation zone",
                    transform=ax.transAxes, ha="center", va="center", fontsize=9, color="dimgray")
        ax.set_ylabel("sigma (-)")
        ax.set_title("potential scale sigma of each active (link, wall) pair", fontsize=9)

    def joints_panel(ax):
        dist = np.asarray(log["joint_limit_distance"], dtype=float)
        for j in range(dist.shape[1]):
            ax.plot(t, dist[:, j], lw=1.2, label=f"joint {j + 1}")
        ax.axhline(float(np.min(model.joint_limits.q_activation_lower)), label="activation", **_ACTIVATION)
        ax.axhline(0.0, color="black", lw=1.0)
        near = np.nanmin(dist, initial=np.inf) < 0.6
        top = 0.6 if near else 1.05 * np.nanmax(dist, initial=1.0)
        ax.set_ylim(min(-0.02, np.nanmin(dist, initial=0.0) - 0.02), top)
        ax.set_ylabel("to nearer limit (rad)")
        ax.set_title("joint-limit distances" + (" (axis cut at 0.6 rad)" if near else ""), fontsize=9)

    def torque_panel(ax):
        for key in _TORQUE_TERMS:
            if key in log:
                ax.plot(t, np.linalg.norm(np.asarray(log[key], dtype=float), axis=1), lw=1.3 if key == "tau_commanded" else 1.0, label=key)
        ax.set_ylabel("|tau| (N m)")
        ax.set_title("torque terms of eq. (2), Euclidean norm over the 7 joints", fontsize=9)

    def hands_panel(ax):
        # Cartesian hands and pushes: |force| (N); joint hands and joint pushes: |torque| (N m).
        joint_hands = {h.name for h in model.hands if h.joint}
        for key, names_key, unit in (("hand_force", "hand_names", "N"), ("push_force", "push_names", "N"),
                                     ("hand_torque", "hand_names", "N m"), ("push_torque", "push_names", "N m")):
            if key not in log or np.asarray(log[key]).size == 0:
                continue
            a = np.abs(np.asarray(log[key], dtype=float))
            mag = np.linalg.norm(a, axis=-1) if a.ndim == 3 else a
            names = list(model.hand_names if names_key == "hand_names" else model.push_names)
            for h in range(mag.shape[1]):
                label = names[h] if h < len(names) else f"{key} {h}"
                if not np.any(mag[:, h] > 0) and (unit == "N m") != (label in joint_hands or key == "push_torque"):
                    continue  # the other kind's column (a joint hand has no Cartesian force)
                ax.plot(t, mag[:, h], lw=1.2, ls="-" if unit == "N" else "--", label=f"{label} ({unit})")
        ax.set_ylabel("|force| (N), |torque| (N m)")
        ax.set_title("people's hands and scripted pushes: force on a link (solid), torque on a joint (dashed)",
                     fontsize=9)

    for keys, panel in (
        (("wall_distance",), walls_panel),
        (("sigma",), sigma_panel),
        (("joint_limit_distance",), joints_panel),
        (("tau_commanded",), torque_panel),
    ):
        if all(k in log for k in keys) and (panel not in (walls_panel, sigma_panel) or pairs):
            panels.append(panel)
        elif panel in (walls_panel, sigma_panel) and not model.walls:
            continue  # a run without walls: nothing is missing
        else:
            missing.extend(k for k in keys if k not in log)
    if any(np.asarray(log.get(k, np.zeros((0, 0)))).size for k in ("hand_force", "hand_torque", "push_force", "push_torque")):
        panels.append(hands_panel)
    if not panels:
        raise SkipFigure("overview: the log has none of wall_distance, sigma, joint_limit_distance, tau_commanded")
    fig = Figure(figsize=(12, 2.3 * len(panels) + 1.0), layout="constrained")
    axes = np.atleast_1d(fig.subplots(len(panels), 1, sharex=True))
    together, together_label = _together(log, model)
    for k, (ax, panel) in enumerate(zip(axes, panels)):
        panel(ax)
        _shade(ax, together, together_label if k == 0 else None)
        ax.grid(alpha=0.3)
        _legend(ax)
    axes[-1].set_xlabel("time (s)")
    title = _title(model, "overview")
    if missing:
        title += f" (not logged: {', '.join(missing)})"
    fig.suptitle(title)
    return _save(fig, path, dpi)


_PLOTTERS: dict[str, Callable] = {
    "fig3": plot_fig3,
    "fig4": plot_fig4,
    "fig6": plot_fig6,
    "fig7": plot_fig7,
    "overview": plot_overview,
}

#: Figure names :func:`make_plots` knows, in the order it draws them.
FIGURES = tuple(_PLOTTERS)


def make_plots(
    log: Mapping,
    model: RunModel | None,
    out_dir: str | Path,
    figures: Sequence[str] | None = None,
    *,
    ee_link: str | None = None,
    wall: str | None = None,
    links: Sequence[str] | None = None,
    joints: Sequence[int] | None = None,
    dpi: int = 120,
    skipped: list | None = None,
) -> list[Path]:

    """Draw the named figures of one run into ``out_dir`` and return the files written.

    Args:
        log, model: the run log and its ``RunModel`` (``model=None`` takes ``log.model``).
        out_dir: folder for the PNG files (created); names are :data:`FIGURE_FILES`.
        figures: names from :data:`FIGURES`; None draws them all.
        ee_link: the constrained point of the end effector for Fig. 3's red
            zone (default ``iiwa_link_7``).
        wall, links: the wall and links of Fig. 6 (default: the axis-aligned
            wall most links enter, and the links it acts on).
        joints: joints of Fig. 7, numbered 1-7 (default: those that enter
            their zones, else 2, 4, 6).
        dpi: resolution of the PNG files.
        skipped: if given, receives ``(figure, reason)`` for each figure skipped.

    A figure the log cannot support is skipped with a logged warning, not an
    exception; an unknown figure name raises ValueError.
    """
    if model is None:
        model = log.model
    names = list(FIGURES if figures is None else figures)
    unknown = [n for n in names if n not in _PLOTTERS]
    if unknown:
        raise ValueError(f"unknown figure(s) {unknown}; known figures are {list(FIGURES)}")
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    options = {
        "fig3": {"ee_link": ee_link},
        "fig6": {"wall": wall, "links": links},
        "fig7": {"joints": joints},
    }
    written = []
    for name in names:
        try:
            written.append(_PLOTTERS[name](log, model, out / FIGURE_FILES[name], dpi=dpi, **options.get(name, {})))
        except (SkipFigure, LogProblem) as exc:
            reason = str(exc)
            _logger.warning("skipping %s: %s", name, reason)
            if skipped is not None:
                skipped.append((name, reason))
    return written
