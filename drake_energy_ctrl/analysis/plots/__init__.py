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

from pathlib import Path
from typing import TYPE_CHECKING, Callable, Mapping, Sequence

from drake_energy_ctrl.config.figures import FIGURES as CONFIG_FIGURES
from drake_energy_ctrl.analysis.metrics import LogProblem
from drake_energy_ctrl.analysis.plots.common import FIGURE_FILES, SkipFigure, _logger
from drake_energy_ctrl.analysis.plots.figures import plot_fig3, plot_fig4, plot_fig6, plot_fig7
from drake_energy_ctrl.analysis.plots.overview import _TORQUE_TERMS, plot_overview

if TYPE_CHECKING:
    from drake_energy_ctrl.wiring.run_model import RunModel

__all__ = [
    "FIGURES",
    "FIGURE_FILES",
    "SkipFigure",
    "make_plots",
    "plot_fig3",
    "plot_fig4",
    "plot_fig6",
    "plot_fig7",
    "plot_overview",
    "_TORQUE_TERMS",
]

_PLOTTERS: dict[str, Callable] = {
    "fig3": plot_fig3,
    "fig4": plot_fig4,
    "fig6": plot_fig6,
    "fig7": plot_fig7,
    "overview": plot_overview,
}

#: Figure names :func:`make_plots` knows, in the order it draws them (the scenario's registry).
FIGURES = CONFIG_FIGURES
if tuple(_PLOTTERS) != FIGURES:
    raise ImportError("config.figures and analysis.plots disagree on the figure names")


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
            zone (default: the end-effector frame when it is a constrained
            point, as a tool's TCP is, else ``iiwa_link_7``).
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
