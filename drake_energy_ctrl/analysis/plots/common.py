"""What the figures share: file names, styles, the run's walls and zones as the axes need them."""

from __future__ import annotations

import logging
from pathlib import Path
from typing import TYPE_CHECKING, Mapping, Sequence

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from drake_energy_ctrl.analysis import metrics
from drake_energy_ctrl.analysis.metrics import LogProblem

if TYPE_CHECKING:  # annotations only: read a run model, never build one here
    from drake_energy_ctrl.wiring.run_model import RunModel, WallInfo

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
    n = getattr(wall.shape, "normal", None)
    if n is None:  # a solid (sphere, box, cylinder, keep-in box) restricts no single axis
        return None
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
    # The end-effector frame when it is a constrained point (a tool's TCP is one), as ee_position is its position.
    frame = model.controller.end_effector_frame if model.controller is not None else None
    tcp = model.tool.tcp_frame if getattr(model, "tool", None) is not None else None
    for candidate in (frame, tcp):
        if candidate in names:
            return candidate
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
