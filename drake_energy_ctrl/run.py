"""One run, end to end: build the diagram, simulate, collect the logs, judge the claims, write the outputs.

``run_scenario`` is what ``drake-energy-ctrl simulate`` and ``reproduce`` (and
the tests) call; it sits below both, so neither imports the other.
"""

from __future__ import annotations

import shutil
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

class _Progress:
    """A one-line progress bar on a terminal; sparse lines otherwise."""

    def __init__(self, total: float, stream=sys.stderr, width: int = 30):
        self._total, self._stream, self._width = total, stream, width
        self._tty = hasattr(stream, "isatty") and stream.isatty()
        self._next_line = 0.0
        self._start = time.perf_counter()

    def update(self, t: float) -> None:
        frac = min(1.0, t / self._total) if self._total > 0 else 1.0
        elapsed = time.perf_counter() - self._start
        rtf = t / elapsed if elapsed > 0 else float("nan")
        if self._tty:
            filled = int(round(frac * self._width))
            bar = "#" * filled + "-" * (self._width - filled)
            self._stream.write(f"\r[{bar}] {t:6.2f}/{self._total:.2f} s  real-time factor {rtf:5.2f}")
            self._stream.flush()
        elif frac >= self._next_line:
            self._stream.write(f"  simulated {t:6.2f}/{self._total:.2f} s ({100 * frac:3.0f} %)\n")
            self._next_line += 0.25

    def close(self) -> None:
        if self._tty:
            self._stream.write("\n")


def run_scenario(scenario, out_dir: Path | None = None, *, duration: float | None = None, progress: bool = True,
                 plots: bool = True, meshcat=None, interactive: bool = False):
    """Build, simulate and evaluate one scenario; write the outputs into ``out_dir``.

    ``meshcat``: draw the cell there (``viz``) and write ``replay.html``;
    ``interactive``: add its sliders (``viz.interactive``) and write ``interactive_changes.json``.

    Returns ``(log, claims, run_info)``.
    """
    from pydrake.systems.analysis import Simulator

    from drake_energy_ctrl.builder import build_diagram
    from drake_energy_ctrl.logs import collect_log, save_log
    from drake_energy_ctrl.metrics import add_body_distance, evaluate_claims, write_metrics_json

    built = build_diagram(scenario, meshcat=meshcat, interactive=interactive)
    end = float(duration if duration is not None else scenario.duration)
    simulator = Simulator(built.diagram)
    rate = scenario.robot.target_realtime_rate if scenario.simulated else 0.0
    # Sliders are for a person: an interactive simulation runs no faster than real time.
    simulator.set_target_realtime_rate(max(rate, 1.0) if interactive and scenario.simulated else rate)
    if meshcat is not None:
        meshcat.StartRecording()
    bar = _Progress(end) if progress else None
    wall_start = time.perf_counter()
    try:
        simulator.Initialize()
        chunk = max(0.05, end / 200.0)
        t = 0.0
        while t < end:
            t = min(end, t + chunk)
            simulator.AdvanceTo(t)
            if bar:
                bar.update(t)
    finally:
        # A hardware station fades its torque out and lets go of the robot, also when
        # the run ends early (Ctrl-C, a fault); the simulated station has nothing to close.
        close = getattr(built.station, "close", None)
        if close is not None:
            close()
    wall = time.perf_counter() - wall_start
    if bar:
        bar.close()
    if meshcat is not None:
        meshcat.StopRecording()
        meshcat.PublishRecording()
    log = collect_log(built, simulator.get_context())
    if log.model.walls:  # the body judged on the model's own collision geometry (metrics.body)
        add_body_distance(log)
    claims = evaluate_claims(log, log.model, scenario.claims)
    run_info = {
        "scenario": scenario.name,
        "robot": built.model.robot,
        # The simulated joints' friction model (stations.friction), or the real robot's own.
        "friction": scenario.robot.friction.kind if scenario.simulated else "robot's own",
        "simulated_time_s": end,
        "wall_time_s": wall,
        "real_time_factor": end / wall if wall > 0 else None,
        "samples": int(len(log["time"])),
        "min_wall_distance_m": _finite_or_none(_min_wall_distance(log)),
        "min_body_distance_m": _finite_or_none(_min_body_distance(log)),
        "max_E_total_J": _finite_or_none(float(np.max(log["E_total"])) if len(log["E_total"]) else None),
        "E_max_J": scenario.controller.E_max,
        "controller_saturated_samples": int(np.sum(log.get("saturated", np.zeros(0)) > 0.5)),
        "drive_clipped_samples": int(np.sum(log.get("torque_clipped", np.zeros(0)) > 0.5)),
        "fault_samples": int(np.sum(log.get("fault", np.zeros(0)) > 0.5)),
    }
    if out_dir is not None:
        out_dir = Path(out_dir)
        out_dir.mkdir(parents=True, exist_ok=True)
        save_log(log, out_dir)
        write_metrics_json(claims, out_dir / "metrics.json", run=run_info)
        write_diagram(built.diagram, out_dir / "diagram.svg", quiet=True)
        if meshcat is not None:
            from drake_energy_ctrl.viz.replay import write_replay

            write_replay(meshcat, out_dir / "replay.html", log)
        if built.interactive is not None:
            import json

            from drake_energy_ctrl.viz.interactive import changes

            (out_dir / "interactive_changes.json").write_text(json.dumps(changes(log), indent=1))
        if plots:
            from drake_energy_ctrl.plots import make_plots

            make_plots(log, log.model, out_dir, figures=scenario.figures)
    return log, claims, run_info


def _finite_or_none(x):
    return float(x) if x is not None and np.isfinite(x) else None


def _min_wall_distance(log) -> float | None:
    """Smallest signed distance over the (point, wall) pairs on which a wall acts (metrics' own measure)."""
    from drake_energy_ctrl.metrics import min_wall_distance

    if not log.model.walls:
        return None
    return min_wall_distance(log, log.model).value


def _min_body_distance(log) -> float | None:
    """Smallest signed distance of a link's collision geometry to a wall it is subject to (``metrics.body``)."""
    from drake_energy_ctrl.metrics import min_body_distance

    if "body_distance" not in log:
        return None
    return min_body_distance(log, log.model).value


def write_diagram(diagram, out: Path, *, quiet: bool = False) -> list[Path]:
    """Write the diagram's Graphviz source (``.dot``) and, with ``dot`` installed, the picture.

    ``out`` may end in .dot, .svg or .png; the .dot file is always written
    beside it.
    """
    out = Path(out)
    dot_path = out.with_suffix(".dot")
    dot_path.parent.mkdir(parents=True, exist_ok=True)
    dot_path.write_text(diagram.GetGraphvizString(max_depth=2))
    written = [dot_path]
    if out.suffix in (".svg", ".png"):
        exe = shutil.which("dot")
        if exe is None:
            if not quiet:
                print(f"note: Graphviz 'dot' is not installed; wrote {dot_path} only "
                      f"(install graphviz, e.g. 'apt-get install graphviz', for {out.suffix})", file=sys.stderr)
        else:
            subprocess.run([exe, f"-T{out.suffix[1:]}", str(dot_path), "-o", str(out)], check=True)
            written.append(out)
    return written


