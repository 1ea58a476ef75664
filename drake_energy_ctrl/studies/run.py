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


def run_scenario(
    scenario,
    out_dir: Path | None = None,
    *,
    duration: float | None = None,
    progress: bool = True,
    plots: bool = True,
    meshcat=None,
    interactive: bool = False,
):
    """Build, simulate and evaluate one scenario; write the outputs into ``out_dir``.

    ``meshcat``: draw the cell there (``viz``) and write ``replay.html``;
    ``interactive``: add its sliders (``viz.interactive``) and write ``interactive_changes.json``.

    Returns ``(log, claims, run_info)``.  ``run_info["status"]`` is
    ``completed``, or ``failed`` when the station says the run could not go on
    or did not hold (FRI: the robot aborted, the session never reached
    COMMANDING_ACTIVE, too many cycles lost; ``run_info["failure"]`` says why,
    and the ``fri_session`` claim fails).  With ``out_dir`` the log streams to
    disk while the run goes (``logs.LogStream``): a run interrupted by Ctrl-C
    or an exception still writes ``log.npz`` and ``metrics.json`` for the
    part that ran (status ``interrupted`` / ``crashed``) before the exception
    goes on; a killed one leaves ``log.parts/``, which ``load_log`` reads.
    A run that did not complete in an ``out_dir`` holding a completed one
    writes into ``out_dir/<status>/`` instead (``run_info["outputs"]``), so
    a complete result is never replaced by a partial one.
    """
    from pydrake.systems.analysis import Simulator

    from drake_energy_ctrl.wiring.builder import build_diagram
    from drake_energy_ctrl.wiring.logs import LogStream, add_received, collect_log

    end = float(duration if duration is not None else scenario.duration)
    for note in late_people(scenario, end):
        print(f"note: {note}", file=sys.stderr)
    built = build_diagram(scenario, meshcat=meshcat, interactive=interactive)
    simulator = Simulator(built.diagram)
    rate = scenario.robot.target_realtime_rate if scenario.simulated else 0.0
    # Sliders are for a person: an interactive simulation runs no faster than real time.
    simulator.set_target_realtime_rate(max(rate, 1.0) if interactive and scenario.simulated else rate)
    if out_dir is not None:
        out_dir = Path(out_dir)
        out_dir.mkdir(parents=True, exist_ok=True)
    stream = LogStream(built, out_dir) if out_dir is not None else None
    if meshcat is not None:
        meshcat.StartRecording()
    bar = _Progress(end) if progress else None
    wall_start = time.perf_counter()
    status, failure, error = "completed", None, None
    context = simulator.get_context()
    run_problem = getattr(built.station, "run_problem", lambda root_context: None)
    try:
        _warm_up(built, context)
        simulator.Initialize()
        chunk = max(0.05, end / 200.0)
        t = 0.0
        failure = run_problem(context)
        while t < end and failure is None:
            t = min(end, t + chunk)
            simulator.AdvanceTo(t)
            if stream is not None:
                stream.flush(context)
            if bar:
                bar.update(t)
            failure = run_problem(context)
        if failure is not None:
            status = "failed"
    except KeyboardInterrupt as e:
        status, failure, error = "interrupted", f"interrupted at t = {context.get_time():.3f} s", e
    except Exception as e:  # a fault inside a system: keep what was logged, then let it go on
        status, failure, error = "crashed", f"{type(e).__name__} at t = {context.get_time():.3f} s: {e}", e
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
    if stream is not None:
        stream.flush(context, final=True)
        log = stream.collect()
    else:
        log = add_received(collect_log(built, context), built.station)
    if log.model.walls and len(log["time"]):  # the body judged on the model's own collision geometry (metrics.body)
        from drake_energy_ctrl.analysis.metrics import add_body_distance

        add_body_distance(log)
    claims, failure, status = _evaluate(scenario, built, log, failure, status)
    simulated = float(log["time"][-1]) if len(log["time"]) and status != "completed" else end
    run_info = {
        "scenario": scenario.name,
        "robot": built.model.robot,
        "status": status,
        "failure": failure,
        # The simulated joints' friction model (stations.friction), or the real robot's own.
        "friction": scenario.robot.friction.kind if scenario.simulated else "robot's own",
        # robot: !Sim {controller_period}: the controller's period behind the zero-order hold (None: every plant step).
        "controller_period_s": getattr(scenario.robot, "controller_period", None),
        "simulated_time_s": simulated,
        "wall_time_s": wall,
        "real_time_factor": simulated / wall if wall > 0 else None,
        "samples": int(len(log["time"])),
        "min_wall_distance_m": _finite_or_none(_min_wall_distance(log)),
        "min_body_distance_m": _finite_or_none(_min_body_distance(log)),
        "max_E_total_J": _finite_or_none(float(np.max(log["E_total"])) if len(log["E_total"]) else None),
        "E_max_J": scenario.controller.E_max,
        # The bounded damping injection (terms/damping_injector.py): the energy above P_max it let through.
        "power_excess_energy_J": _power_excess(log),
        # What the walls' and joint limits' fields stop at the start pose (control/envelope.py).
        "envelope": _envelope(scenario, built),
        "controller_saturated_samples": int(np.sum(log.get("saturated", np.zeros(0)) > 0.5)),
        "drive_clipped_samples": int(np.sum(log.get("torque_clipped", np.zeros(0)) > 0.5)),
        "fault_samples": int(np.sum(log.get("fault", np.zeros(0)) > 0.5)),
    }
    if "fri_status" in log and len(log["fri_status"]):
        from drake_energy_ctrl.stations.fri.station import FRI_STATUS_FIELDS

        run_info["fri_status"] = {k: float(v) for k, v in zip(FRI_STATUS_FIELDS, log["fri_status"][-1])}
    if out_dir is not None:
        target = out_dir
        if status != "completed" and holds_complete_result(out_dir):
            # A partial result never replaces a complete one: it goes beside it.
            target = out_dir / status
            run_info["outputs"] = str(target)
            print(f"note: {out_dir} holds a completed run; this {status} one is written to {target}/", file=sys.stderr)
        _write_outputs(built, scenario, log, claims, run_info, target, stream, plots and status == "completed", meshcat)
    if error is not None:
        raise error
    return log, claims, run_info


def holds_complete_result(out_dir) -> bool:
    """Whether ``out_dir`` holds the ``metrics.json`` and ``log.npz`` of a run that completed."""
    import json

    metrics, log = Path(out_dir) / "metrics.json", Path(out_dir) / "log.npz"
    try:
        return log.is_file() and json.loads(metrics.read_text()).get("run", {}).get("status") == "completed"
    except (OSError, ValueError, AttributeError):
        return False


def late_people(scenario, end: float) -> list[str]:
    """One line for each hand or push that the run ends before (``--duration``): it would never act, silently."""
    notes = []
    for i, hand in enumerate(scenario.hands):
        if hand.contact >= end:
            notes.append(
                f"hands[{i}] ({hand.name}) makes contact at {float(hand.contact):g} s, not before the run "
                f"ends at {end:g} s: it never acts in this run"
            )
    for i, push in enumerate(scenario.pushes):
        start = getattr(push, "start", None)
        if start is not None and start >= end:
            notes.append(
                f"pushes[{i}] ({push.name}) starts at {float(start):g} s, not before the run ends at "
                f"{end:g} s: it never acts in this run"
            )
    return notes


def _warm_up(built, root_context) -> None:
    """Evaluate, once before the run starts, everything the run computes each tick.

    The first evaluation of a term is far slower than the others: first calls
    into numpy and Drake, and the compiled kernels (``kernels/``) are compiled
    on their first call, seconds each when numba's cache is cold.  Against a
    robot that expects a reply within milliseconds of COMMANDING_ACTIVE none of
    that may happen in a cycle, so the station's torque input (the controller)
    is evaluated first and then every connected input port of every system
    (the loggers' inputs: the energy accounting's field potentials, the
    monitors), at the context's initial state.
    """
    port = built.station.GetInputPort("torque_commanded")
    context = built.station.GetMyContextFromRoot(root_context)
    try:
        port.Eval(context)
    except RuntimeError:  # nothing connected (a diagram without a controller)
        pass
    for system in built.diagram.GetSystems():
        sub = system.GetMyContextFromRoot(root_context)
        for i in range(system.num_input_ports()):
            port = system.get_input_port(i)
            if port.HasValue(sub):
                port.Eval(sub)


def _evaluate(scenario, built, log, failure, status):
    """The scenario's claims on the log, plus the station's own verdict (FRI: the ``fri_session`` claim)."""
    from drake_energy_ctrl.analysis.metrics import evaluate_claims

    try:
        claims = evaluate_claims(log, log.model, scenario.claims)
    except Exception as e:  # an interrupted run's log may be too short for a claim
        if status == "completed":
            raise
        claims = []
        failure = f"{failure}; claims not evaluated ({type(e).__name__}: {e})"
    judge = getattr(built.station, "judge_log", None)
    if judge is not None:
        from drake_energy_ctrl.analysis.metrics.core import Claim

        share, problems = judge(log)
        if not problems and failure is not None and status == "failed":
            problems = [failure]  # e.g. the link went silent: the log still says COMMANDING_ACTIVE
        config = built.station.config
        claims.append(
            Claim(
                name="fri_session",
                statement=(
                    f"the FRI session reached COMMANDING_ACTIVE and stayed in it to the end, with at most "
                    f"{100 * config.max_lost_share:g} % of the robot's cycles lost"
                ),
                value=share,
                bound=config.max_lost_share,
                unit="1",
                passed=not problems,
                detail="; ".join(problems) if problems else f"{100 * share:.3f} % of the cycles lost",
            )
        )
        if problems and status == "completed":
            status, failure = "failed", "; ".join(problems)
    return claims, failure, status


def _write_outputs(built, scenario, log, claims, run_info, out_dir: Path, stream, plots: bool, meshcat) -> None:
    """log.npz/csv (then the streamed parts are dropped), metrics.json, the diagram, replay and plots."""
    from drake_energy_ctrl.wiring.logs import save_log
    from drake_energy_ctrl.analysis.metrics import write_metrics_json

    save_log(log, out_dir)
    if stream is not None:
        stream.remove()
    write_metrics_json(claims, out_dir / "metrics.json", run=run_info)
    notes = []
    write_diagram(built.diagram, out_dir / "diagram.svg", quiet=True, notes=notes)
    if notes and shutil.which("dot") is not None:  # installed but broken: say so (not installed: the README's note)
        print(f"note: {notes[0]}", file=sys.stderr)
    if meshcat is not None:
        from drake_energy_ctrl.viz.replay import write_replay

        write_replay(meshcat, out_dir / "replay.html", log)
    if built.interactive is not None:
        import json

        from drake_energy_ctrl.viz.interactive import changes

        (out_dir / "interactive_changes.json").write_text(json.dumps(changes(log), indent=1))
    if plots:
        from drake_energy_ctrl.analysis.plots import make_plots

        make_plots(log, log.model, out_dir, figures=scenario.figures)


def _envelope(scenario, built) -> dict | None:
    from drake_energy_ctrl.config.model_checks import scenario_envelope

    try:
        return scenario_envelope(scenario, built.controller.plant).to_dict()
    except Exception as e:  # a figure for the record: never the reason a finished run fails
        return {"error": f"{type(e).__name__}: {e}"}


def _power_excess(log) -> float | None:
    from drake_energy_ctrl.control.terms.damping_injector import power_excess_energy

    return _finite_or_none(power_excess_energy(log["time"], log["P_excess"])) if "P_excess" in log else None


def _finite_or_none(x):
    return float(x) if x is not None and np.isfinite(x) else None


def _min_wall_distance(log) -> float | None:
    """Smallest signed distance over the (point, wall) pairs on which a wall acts (metrics' own measure)."""
    from drake_energy_ctrl.analysis.metrics import min_wall_distance

    if not log.model.walls:
        return None
    return min_wall_distance(log, log.model).value


def _min_body_distance(log) -> float | None:
    """Smallest signed distance of a link's collision geometry to a wall it is subject to (``metrics.body``)."""
    from drake_energy_ctrl.analysis.metrics import min_body_distance

    if "body_distance" not in log:
        return None
    return min_body_distance(log, log.model).value


def write_diagram(diagram, out: Path, *, quiet: bool = False, notes: list | None = None) -> list[Path]:
    """Write the diagram's Graphviz source (``.dot``) and, with ``dot`` installed, the picture.

    ``out`` may end in .dot, .svg or .png; the .dot file is always written
    beside it.  The picture is optional: without Graphviz, or with one that
    fails (no SVG support, a crash), the ``.dot`` is kept, a one-line note is
    printed (unless ``quiet``) and appended to ``notes``, and nothing is raised.
    Returns the files written.
    """
    out = Path(out)
    dot_path = out.with_suffix(".dot")
    dot_path.parent.mkdir(parents=True, exist_ok=True)
    dot_path.write_text(diagram.GetGraphvizString(max_depth=2))
    written = [dot_path]
    if out.suffix in (".svg", ".png"):
        note = None
        exe = shutil.which("dot")
        if exe is None:
            note = (
                f"Graphviz 'dot' is not installed; wrote {dot_path} only "
                f"(install graphviz, e.g. 'apt-get install graphviz', for {out.suffix})"
            )
        else:
            try:
                done = subprocess.run(
                    [exe, f"-T{out.suffix[1:]}", str(dot_path), "-o", str(out)],
                    capture_output=True,
                    text=True,
                    timeout=120,
                )
            except (OSError, subprocess.TimeoutExpired) as e:
                done, why = None, str(e)
            if done is not None and done.returncode == 0 and out.is_file():
                written.append(out)
            else:
                if done is not None:
                    lines = (done.stderr or "").strip().splitlines()
                    why = lines[0] if lines else f"exit status {done.returncode}"
                note = f"Graphviz could not write {out.name} ({why}); wrote {dot_path} only"
        if note is not None:
            if notes is not None:
                notes.append(note)
            if not quiet:
                print(f"note: {note}", file=sys.stderr)
    return written
