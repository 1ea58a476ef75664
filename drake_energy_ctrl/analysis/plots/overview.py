"""The overview figure: wall distances, sigma, joint-limit distances, the torque terms of eq. (2), the people."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Callable, Mapping

import numpy as np
from matplotlib.figure import Figure

from drake_energy_ctrl.analysis import metrics
from drake_energy_ctrl.analysis.metrics import LogProblem
from drake_energy_ctrl.analysis.plots.common import (
    _ACTIVATION,
    SkipFigure,
    _activation,
    _legend,
    _need,
    _save,
    _shade,
    _title,
    _together,
)
from drake_energy_ctrl.control.terms import TORQUE_TERMS

if TYPE_CHECKING:  # annotations only: read a run model, never build one here
    from drake_energy_ctrl.wiring.run_model import RunModel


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
            ax.text(
                0.5,
                0.75,
                "sigma = 0 throughout: no link enters an activation zone",
                transform=ax.transAxes,
                ha="center",
                va="center",
                fontsize=9,
                color="dimgray",
            )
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
                ax.plot(
                    t,
                    np.linalg.norm(np.asarray(log[key], dtype=float), axis=1),
                    lw=1.3 if key == "tau_commanded" else 1.0,
                    label=key,
                )
        ax.set_ylabel("|tau| (N m)")
        ax.set_title("torque terms of eq. (2), Euclidean norm over the 7 joints", fontsize=9)

    def hands_panel(ax):
        # Cartesian hands and pushes: |force| (N); joint hands and joint pushes: |torque| (N m).
        joint_hands = {h.name for h in model.hands if h.joint}
        for key, names_key, unit in (
            ("hand_force", "hand_names", "N"),
            ("push_force", "push_names", "N"),
            ("hand_torque", "hand_names", "N m"),
            ("push_torque", "push_names", "N m"),
        ):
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
        ax.set_title(
            "people's hands and scripted pushes: force on a link (solid), torque on a joint (dashed)", fontsize=9
        )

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
    if any(
        np.asarray(log.get(k, np.zeros((0, 0)))).size
        for k in ("hand_force", "hand_torque", "push_force", "push_torque")
    ):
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
