"""Command line: ``drake-energy-ctrl simulate | view | diagram | reproduce | sweep | tune | trials | fri-sim``.

``simulate SCENARIO --out DIR`` runs a scenario and writes into DIR the logs
(``log.npz``, ``log.csv``), ``metrics.json``, the plots (PNG) and the diagram
(``diagram.dot``, and ``diagram.svg`` when Graphviz is installed); it prints a
progress bar and a summary (duration, real-time factor, minimum wall distance,
maximum E_total, which claims held).

``simulate --controller-period 0.005`` runs the controller every 5 ms behind
a zero-order hold while the plant steps at 1 ms (``command_hold.py``).

``simulate --meshcat`` draws the cell in Meshcat (on localhost) and writes
``replay.html``; ``--interactive`` adds sliders for the gains, bounds and target
(``viz.interactive``).  ``view SCENARIO`` draws the cell at the start posture
without starting any station (``viz.view``).

``diagram SCENARIO --out FILE`` writes the wired diagram as Graphviz.

Every command that takes a scenario takes ``--set PATH=VALUE`` (repeatable):
one field by the field paths of the sweeps, e.g. ``simulate
diagrams/scenario1_multi_wall_fri.yaml --set robot.port=30251``.  A scenario
file may be an overlay on another (``base: other.yaml``, see ``config.scenario``).

``reproduce --out DIR`` runs the paper's four scenarios with the paper's
controller and with zone damping, measures the edge of their constraints and
writes ``DIR/report.md`` (see :mod:`drake_energy_ctrl.studies.reproduce`).

``sweep SPEC --out DIR`` and ``tune SPEC --out DIR`` run many simulations on
the runner (:mod:`drake_energy_ctrl.studies.runner`: a local Dask cluster by default,
``--workers 0`` serial, ``--scheduler tcp://HOST:8786`` an existing cluster);
see :mod:`drake_energy_ctrl.studies.sweep` and :mod:`drake_energy_ctrl.studies.tune`.  ``trials --runs N
--seed S --out DIR`` runs randomized trials on it (:mod:`drake_energy_ctrl.studies.trials`), its
people drawn inside the safety envelope (``--beyond``: outside it, with the table of how each
trial degraded), and exits 1 when a trial violated a claim.  ``simulate`` prints the envelope
(:mod:`drake_energy_ctrl.control.envelope`) before it runs.

Each claim is passed, failed or not exercised (the run never tested it: a
2 s run and a claim about the return after the walls); the summary says
``4 passed, 2 not exercised``, as do ``metrics.json`` and ``report.md``.

Exit status: 0 when the run completed and no claim failed (``--strict``: and
none was left not exercised), 1 when a claim failed (``--strict``: or was not
exercised) or the run itself failed (on FRI: the
robot aborted, the session never reached COMMANDING_ACTIVE, too many cycles
lost; or it was interrupted: the log of the part that ran is written), 2 for bad
input (a wrong scenario file, a bad option, an FRI port in use, an ``--out``
another run holds, ``diagram --out x.svg`` without a working Graphviz), with
one line on stderr and no traceback.

A run holds a lock on its ``--out`` folder (``.drake-energy-ctrl.lock``) while
it runs; one that does not complete in a folder holding a completed run
writes into ``--out/<status>/`` instead.  ``--version`` prints the version.
"""

from __future__ import annotations

import argparse
import dataclasses
import logging
import os
import signal
import sys
import tempfile
import threading
from pathlib import Path

from drake_energy_ctrl.studies.run import run_scenario, write_diagram

EXIT_OK, EXIT_FAILED, EXIT_BAD_INPUT = 0, 1, 2


def _print_summary(run_info: dict, claims, out_dir: Path | None) -> None:
    rtf = run_info["real_time_factor"]
    print(
        f"scenario {run_info['scenario']}: {run_info['simulated_time_s']:.2f} s simulated in "
        f"{run_info['wall_time_s']:.1f} s (real-time factor {rtf:.2f})"
    )
    dmin = run_info["min_wall_distance_m"]
    if dmin is not None:
        print(f"  min wall distance  {1000 * dmin:8.2f} mm")
    dbody = run_info.get("min_body_distance_m")
    if dbody is not None:
        print(f"  min body distance  {1000 * dbody:8.2f} mm (link collision geometry; the body judge)")
    excess = run_info.get("power_excess_energy_J")
    if excess:
        print(f"  energy above P_max {excess:8.3f} J (the bounded damping injection's cap bound)")
    if run_info["max_E_total_J"] is not None:
        print(f"  max E_total        {run_info['max_E_total_J']:8.3f} J (E_max {run_info['E_max_J']:.3f} J)")
    print(f"  joint friction     {run_info['friction']}")
    if run_info.get("controller_period_s") is not None:
        print(f"  controller period  {1000 * run_info['controller_period_s']:8.2f} ms (zero-order hold on the command)")
    from drake_energy_ctrl.analysis.metrics import summary_lines

    for line in summary_lines(claims):
        print(f"  {line}")
    if out_dir is not None:
        print(f"  outputs in {run_info.get('outputs', out_dir)}/")


def _load(path: str, settings=()):
    """The scenario file (an overlay on its ``base:``) with the ``--set PATH=VALUE`` settings applied."""
    from drake_energy_ctrl.config import load_scenario

    return load_scenario(path, settings=settings or ())


def _add_set_arg(p) -> None:
    p.add_argument(
        "--set",
        dest="settings",
        action="append",
        default=[],
        metavar="PATH=VALUE",
        help="set one scenario field, by the field paths of the sweeps (e.g. --set robot.port=30251, "
        "--set walls[0].stiffness=20); repeatable",
    )


def _check_duration(duration, scenario_duration=None) -> None:
    """``--duration``: a finite number of seconds > 0 (and not longer than the scenario's limit)."""
    from drake_energy_ctrl.config.scenario import MAX_DURATION

    if duration is not None and not 0 < duration <= MAX_DURATION:
        raise _BadInput(f"--duration: must be > 0 and at most {MAX_DURATION:g} s, got {duration}")


def _check_out_dir(out: Path) -> Path:
    """``--out``: a folder that exists or can be made and written, checked before anything runs."""
    if out.exists() and not out.is_dir():
        raise _BadInput(f"--out: {out} is a file, not a folder")
    parent = out
    while not parent.exists():
        parent = parent.parent
    if not parent.is_dir():
        raise _BadInput(f"--out: {parent} is a file, so {out} cannot be made")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise _BadInput(f"--out: cannot write in {parent}")
    try:  # permissions are not the whole story (root, read-only or special file systems): try it
        tempfile.TemporaryDirectory(dir=parent).cleanup()
    except OSError as error:
        raise _BadInput(f"--out: cannot write in {parent} ({error.strerror})") from None
    return out


#: The lock file a run holds in its --out folder while it runs.
LOCK_NAME = ".drake-energy-ctrl.lock"
_held_locks = []  # open lock files of the command running: released when it ends


def _release_locks() -> None:
    import fcntl

    while _held_locks:
        fh = _held_locks.pop()
        try:
            fcntl.flock(fh.fileno(), fcntl.LOCK_UN)
        finally:
            fh.close()


def _lock_out_dir(out: Path) -> None:
    """Hold ``out``'s lock until the command ends (``main``), or refuse: another run is writing there.

    The lock is ``fcntl.flock`` on ``out/.drake-energy-ctrl.lock``: the system
    releases it when the process ends, however it ends, so a killed run leaves
    no stale lock; the file keeps the holder's pid for the message.
    """
    import fcntl

    out.mkdir(parents=True, exist_ok=True)
    path = out / LOCK_NAME
    try:
        fh = open(path, "a+")
    except OSError as e:
        raise _BadInput(f"--out: cannot write in {out} ({e.strerror})") from None
    try:
        fcntl.flock(fh.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        fh.seek(0)
        holder = fh.read().strip() or "unknown"
        fh.close()
        raise _BadInput(
            f"--out: {out} is in use by another run (pid {holder}); wait for it to end or choose another --out"
        ) from None
    fh.seek(0)
    fh.truncate()
    fh.write(f"{os.getpid()}\n")
    fh.flush()
    _held_locks.append(fh)


def _with_controller_period(scenario, period):
    """``--controller-period``: the simulated robot's controller period (``robot: !Sim {controller_period}``)."""
    if period is None:
        return scenario
    from drake_energy_ctrl.config.robot import hold_steps
    from drake_energy_ctrl.common.validation import ConfigError

    if not scenario.simulated:
        raise _BadInput(
            f"--controller-period: sets the simulated robot's controller period (robot: !Sim); "
            f"this scenario's robot is !{type(scenario.robot).__name__}"
        )
    try:
        hold_steps(period, scenario.robot.time_step)
    except ConfigError as e:
        raise _BadInput(f"--controller-period{str(e).removeprefix('controller_period')}") from None
    return dataclasses.replace(scenario, robot=dataclasses.replace(scenario.robot, controller_period=period))


def _print_envelope(scenario) -> None:
    """The envelope the loader computed (control/envelope.py) and, for walls on the link origins, the warning
    that the links' bodies are not held (the run's summary gives the body judge's figure)."""
    from drake_energy_ctrl.config.model_checks import scenario_envelope

    for line in scenario_envelope(scenario).summary():
        print(line)
    origins = [w.name for w in scenario.walls if w.contact_mode(scenario.wall_field) == "origins"]
    if origins:
        print(
            f"warning: walls {', '.join(origins)} act on the link origins (contact: origins): the links' bodies "
            f"are not kept out of them; see the min body distance below",
            file=sys.stderr,
        )


def _cmd_simulate(args) -> int:
    scenario = _load(args.scenario, args.settings)
    _check_duration(args.duration)
    scenario = _with_controller_period(scenario, args.controller_period)
    out = _check_out_dir(Path(args.out))
    _lock_out_dir(out)
    _print_envelope(scenario)
    meshcat = None
    if args.meshcat or args.interactive:
        from drake_energy_ctrl.viz import make_meshcat

        meshcat = make_meshcat()
        print(f"Meshcat: {meshcat.web_url()}", file=sys.stderr)
    _, claims, run_info = run_scenario(
        scenario,
        out,
        duration=args.duration,
        progress=not args.quiet,
        plots=not args.no_plots,
        meshcat=meshcat,
        interactive=args.interactive,
    )
    _print_summary(run_info, claims, out)
    from drake_energy_ctrl.analysis.metrics import claims_hold

    if run_info["status"] != "completed":
        print(f"error: the run {run_info['status']}: {run_info['failure']}", file=sys.stderr)
        return EXIT_FAILED
    return EXIT_OK if claims_hold(claims, strict=args.strict) else EXIT_FAILED


def _cmd_view(args) -> int:
    from drake_energy_ctrl.viz import make_meshcat
    from drake_energy_ctrl.wiring.view import show

    scenario = _load(args.scenario, args.settings)
    if args.wait is not None and not args.wait >= 0:
        raise _BadInput(f"--wait: must be >= 0 s, got {args.wait}")
    if args.html is not None and Path(args.html).suffix != ".html":
        raise _BadInput(f"--html: must end in .html, got {Path(args.html).name!r}")
    meshcat = make_meshcat()
    print(f"Meshcat: {meshcat.web_url()} (scenario {scenario.name} at q0; no station started)", file=sys.stderr)
    show(scenario, meshcat, html=args.html, wait=args.wait)
    if args.html is not None:
        print(f"wrote {args.html}")
    return EXIT_OK


def _cmd_diagram(args) -> int:
    from drake_energy_ctrl.wiring.builder import build_diagram

    scenario = _load(args.scenario, args.settings)
    out = Path(args.out)
    if out.suffix not in (".dot", ".svg", ".png"):
        raise _BadInput(f"--out: must end in .dot, .svg or .png, got {out.name!r}")
    if out.is_dir():
        raise _BadInput(f"--out: {out} is a folder; give a file name, e.g. {out / 'diagram.svg'}")
    _check_out_dir(out.parent)
    notes = []
    written = write_diagram(build_diagram(scenario).diagram, out, quiet=True, notes=notes)
    for path in written:
        print(f"wrote {path}")
    if notes:  # the picture asked for was not made: a user who wanted it must know
        raise _BadInput(f"--out: {notes[0]}")
    return EXIT_OK


def _cmd_reproduce(args) -> int:
    from drake_energy_ctrl.studies.reproduce import SCENARIOS, reproduce

    _check_duration(args.duration)
    if args.edge_steps < 1:
        raise _BadInput(f"--edge-steps: must be >= 1, got {args.edge_steps}")
    if args.jobs < 1:
        raise _BadInput(f"--jobs: must be >= 1, got {args.jobs}")
    keys = [k.strip() for k in args.scenarios.split(",") if k.strip()] if args.scenarios else None
    known = [s.key for s in SCENARIOS]
    for k in keys or []:
        if k not in known:
            raise _BadInput(f"--scenarios: unknown scenario {k!r}; the paper's scenarios are {', '.join(known)}")
    out = _check_out_dir(Path(args.out))
    _lock_out_dir(out)
    data = reproduce(
        out,
        scenarios=keys,
        duration=args.duration,
        edge=not args.no_edge,
        edge_steps=args.edge_steps,
        jobs=args.jobs,
        progress=not args.quiet,
    )
    print(f"wrote {out / 'report.md'} ({data['wall_time_s']:.0f} s)")
    from drake_energy_ctrl.analysis.metrics import FAILED, NOT_EXERCISED, claim_verdict, claims_hold, verdict_counts
    from drake_energy_ctrl.analysis.metrics import verdict_sentence

    for run in data["runs"]:
        verdicts = [claim_verdict(c) for c in run["claims"]]
        line = verdict_sentence(verdict_counts(run["claims"]))
        for what, label in ((FAILED, "FAILED"), (NOT_EXERCISED, "not exercised")):
            names = [c["name"] for c, v in zip(run["claims"], verdicts) if v == what]
            if names:
                line += f"; {label}: {', '.join(names)}"
        print(f"  scenario {run['key']} ({run.get('friction', 'published')} friction, {run['controller']}): {line}")
    if args.strict:
        zone = [c for run in data["runs"] if run["controller"] == "zone_damping" for c in run["claims"]]
        if not claims_hold(zone, strict=True):
            return EXIT_FAILED
    return EXIT_OK


def _engine(args):
    """The runner's engine from ``--workers`` / ``--scheduler`` (drake_energy_ctrl.studies.runner)."""
    from drake_energy_ctrl.studies.runner import Engine

    if args.workers is not None and args.workers < 0:
        raise _BadInput(f"--workers: must be >= 0 (0: serial), got {args.workers}")
    try:
        engine = Engine(workers=args.workers, scheduler=args.scheduler)
    except ValueError as e:
        raise _BadInput(f"--{e}") from None
    if not engine.serial:
        import importlib.util

        if importlib.util.find_spec("distributed") is None:
            raise _BadInput(
                "--workers: Dask is not installed (pip install 'drake-energy-ctrl[dist]'); "
                "--workers 0 runs in this process"
            )
    return engine


def _add_engine_args(p) -> None:
    p.add_argument(
        "--workers",
        type=int,
        default=None,
        help="local Dask worker processes (default: one per core; 0: serial, in this process)",
    )
    p.add_argument("--scheduler", default=None, help="run on an existing Dask cluster, e.g. tcp://HOST:8786")
    p.add_argument("--resume", action="store_true", help="keep the rows already in --out and run only the rest")
    p.add_argument("--quiet", action="store_true", help="no progress bar")


def _cmd_sweep(args) -> int:
    from drake_energy_ctrl.studies.sweep import run_sweep

    engine = _engine(args)
    out = _check_out_dir(Path(args.out))
    _lock_out_dir(out)
    summary = run_sweep(args.spec, out, engine=engine, resume=args.resume, progress=not args.quiet)
    print(
        f"wrote {summary['table']} ({summary['tasks']} runs: {summary['executed']} run now, "
        f"{summary['resumed']} resumed, {summary['failed']} failed; {summary['wall_time_s']:.1f} s, "
        f"{summary['rate_runs_per_s']:.2f} runs/s on {summary['engine']})"
    )
    for f in summary["figures"]:
        print(f"wrote {f}")
    return EXIT_OK


def _cmd_tune(args) -> int:
    from drake_energy_ctrl.studies.tune import tune

    engine = _engine(args)
    out = _check_out_dir(Path(args.out))
    _lock_out_dir(out)
    result = tune(args.spec, out, engine=engine, resume=args.resume, progress=not args.quiet)
    print(
        f"wrote {out / 'report.md'} ({len(result['candidates'])} candidates, {result['runs_executed']} runs, "
        f"{result['wall_time_s']:.0f} s on {result['engine']})"
    )
    if result["best"] is None:
        print("  no candidate kept every safety claim")
        return EXIT_FAILED
    values = ", ".join(f"{p} = {v:g}" for p, v in zip(result["parameters"], result["best_values"]))
    print(f"  best: {values}: {result['objective']} {result['best']['objective']:.6g}")
    for f in result["best_files"]:
        print(f"wrote {f}")
    return EXIT_OK


def _cmd_trials(args) -> int:
    from drake_energy_ctrl.studies.trials import run_trials

    engine = _engine(args)
    if args.runs < 1:
        raise _BadInput(f"--runs: must be >= 1, got {args.runs}")
    if not 0.5 <= args.max_duration <= 60:
        raise _BadInput(f"--max-duration: must be in [0.5, 60] s, got {args.max_duration}")
    out = _check_out_dir(Path(args.out))
    _lock_out_dir(out)
    result = run_trials(
        args.runs,
        args.seed,
        out,
        engine=engine,
        resume=args.resume,
        progress=not args.quiet,
        max_duration=args.max_duration,
        beyond=args.beyond,
    )
    print(
        f"wrote {result['table']} ({result['executed']} run now; {result['wall_time_s']:.0f} s, "
        f"{result['rate_runs_per_s']:.3f} runs/s on {result['engine']}; contact modes: "
        f"{', '.join(result['contact_modes'])})"
    )
    for kind, n in sorted(result["by_kind"].items()):
        print(f"  {kind}: {n}")
    if result["violations"]:
        print(f"  failing trials as scenario files in {out / 'failures'}/")
    if result.get("min_envelope_margin_J") is not None:
        print(f"  smallest envelope margin (W_people - W_in): {result['min_envelope_margin_J']:.3g} J")
    if result["beyond"]:  # every degradation with how far outside the envelope its trial was
        print("  | trial | W_in / W_people | degraded | crossing (mm) | largest step (N m) | joint margin (rad) |")
        print("  |---|---|---|---|---|---|")
        for d in result["degradation"]:
            ratio = "-" if d["outside_ratio"] is None else f"{d['outside_ratio']:.2f}"
            print(
                f"  | {d['key']} | {ratio} | {d['degraded']} | {1e3 * (d['max_crossing_m'] or 0.0):.1f} | "
                f"{d['max_torque_step']:.2f} | {d['min_joint_margin']:.4f} |"
            )
    print(f"runs={result['runs']} violations={result['violations']}")
    return EXIT_FAILED if result["violations"] else EXIT_OK


def _cmd_fri_sim(args, rest) -> int:
    from drake_energy_ctrl.fri_sim.cli import main as fri_sim_main

    return fri_sim_main(rest)


class _BadInput(Exception):
    pass


def _version() -> str:
    import drake_energy_ctrl

    return drake_energy_ctrl.__version__


class _Parser(argparse.ArgumentParser):
    """argparse with one-line errors: the message and where to look, not the usage block."""

    def error(self, message):
        self.exit(EXIT_BAD_INPUT, f"error: {self.prog}: {message} (see {self.prog} --help)\n")


def _parser() -> argparse.ArgumentParser:
    p = _Parser(
        prog="drake-energy-ctrl",
        description="Energy-aware impedance control with virtual walls and joint-limit avoidance (KUKA LBR iiwa 7).",
    )
    p.add_argument("-v", "--verbose", action="store_true", help="log warnings and info from the systems")
    p.add_argument("--version", action="version", version=f"%(prog)s {_version()}")
    sub = p.add_subparsers(dest="command", required=True)
    s = sub.add_parser("simulate", help="run a scenario; write logs, metrics.json and plots")
    s.add_argument("scenario", help="scenario YAML file (see diagrams/)")
    s.add_argument("--out", required=True, help="output folder")
    s.add_argument("--duration", type=float, default=None, help="simulate this long instead (s)")
    s.add_argument(
        "--controller-period",
        type=float,
        default=None,
        help="run the controller every this many s, a whole number of plant steps, the station holding "
        "each command in between (robot: !Sim {controller_period})",
    )
    s.add_argument("--meshcat", action="store_true", help="visualise in Meshcat and save replay.html")
    s.add_argument(
        "--interactive",
        action="store_true",
        help="Meshcat sliders for Kt, E_max, P_max, wall stiffness and the target (implies --meshcat)",
    )
    s.add_argument("--no-plots", action="store_true", help="skip the plots")
    s.add_argument("--quiet", action="store_true", help="no progress bar")
    _add_set_arg(s)
    s.add_argument(
        "--strict",
        action="store_true",
        help="exit 1 unless every claim was exercised and held (a claim not exercised counts as failed)",
    )
    w = sub.add_parser("view", help="draw the cell in Meshcat at the start posture; starts no station")
    w.add_argument("scenario")
    w.add_argument("--html", default=None, help="also save the drawing as a static page (FILE.html)")
    w.add_argument("--wait", type=float, default=None, help="keep Meshcat open this long (s; default: until Ctrl-C)")
    _add_set_arg(w)
    d = sub.add_parser("diagram", help="write the wired diagram as Graphviz (.dot, .svg, .png)")
    d.add_argument("scenario")
    d.add_argument("--out", required=True, help="output file: .dot, .svg or .png")
    _add_set_arg(d)
    r = sub.add_parser("reproduce", help="run the paper's four scenarios with both controllers; write report.md")
    r.add_argument("--out", required=True, help="output folder (one subfolder per scenario and controller)")
    r.add_argument("--scenarios", default=None, help="comma-separated keys, e.g. 1,3 (default: 1,2,3,4)")
    r.add_argument("--duration", type=float, default=None, help="cut every run at this many seconds (a quick look)")
    r.add_argument("--no-edge", action="store_true", help="skip the edge measurement")
    r.add_argument("--edge-steps", type=int, default=6, help="bisection steps per edge (default 6)")
    r.add_argument("--jobs", type=int, default=1, help="worker processes (default 1)")
    r.add_argument("--quiet", action="store_true", help="no progress lines")
    r.add_argument(
        "--strict", action="store_true", help="exit 1 unless every claim was exercised and held with zone damping"
    )
    w = sub.add_parser("sweep", help="run a scenario over a grid of parameters; write a table and plots")
    w.add_argument("spec", help="sweep spec YAML (see diagrams/sweeps/wall_field.yaml)")
    w.add_argument("--out", required=True, help="output folder")
    _add_engine_args(w)
    t = sub.add_parser("tune", help="search parameters for the least tracking error with every safety claim held")
    t.add_argument("spec", help="tune spec YAML (see diagrams/sweeps/tune_wall_field.yaml)")
    t.add_argument("--out", required=True, help="output folder")
    _add_engine_args(t)
    tr = sub.add_parser("trials", help="randomized closed-loop trials judged from their logs")
    tr.add_argument("--runs", type=int, required=True, help="number of trials")
    tr.add_argument(
        "--beyond",
        action="store_true",
        help="draw the people outside the safety envelope and report how the controller degrades",
    )
    tr.add_argument("--seed", type=int, default=0, help="seed of the campaign (trial i draws from [seed, i])")
    tr.add_argument("--out", required=True, help="output folder")
    tr.add_argument("--max-duration", type=float, default=8.0, help="longest trial, s (default 8)")
    _add_engine_args(tr)
    sub.add_parser("fri-sim", help="run the robot-side FRI simulator (options: fri-sim --help)", add_help=False)
    return p


def main(argv=None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    parser = _parser()
    if argv and argv[0] == "fri-sim":
        return _cmd_fri_sim(None, argv[1:])
    try:
        args = parser.parse_args(argv)
    except SystemExit as e:  # argparse already printed the usage line
        return EXIT_BAD_INPUT if e.code not in (0, None) else EXIT_OK
    if threading.current_thread() is threading.main_thread():
        # SIGTERM ends a run like Ctrl-C: the torque fades out, the log is written.
        signal.signal(signal.SIGTERM, signal.default_int_handler)
    logging.basicConfig(
        level=logging.INFO if args.verbose else logging.WARNING, format="%(levelname)s %(name)s: %(message)s"
    )
    from drake_energy_ctrl.common.validation import ConfigError

    try:
        if args.command == "simulate":
            return _cmd_simulate(args)
        if args.command == "view":
            return _cmd_view(args)
        if args.command == "diagram":
            return _cmd_diagram(args)
        if args.command == "reproduce":
            return _cmd_reproduce(args)
        if args.command == "sweep":
            return _cmd_sweep(args)
        if args.command == "tune":
            return _cmd_tune(args)
        if args.command == "trials":
            return _cmd_trials(args)
    except (ConfigError, _BadInput) as e:
        print(f"error: {e}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        print("interrupted (the log of the part that ran is in --out)", file=sys.stderr)
        return EXIT_FAILED
    finally:
        _release_locks()
    return EXIT_BAD_INPUT


if __name__ == "__main__":
    sys.exit(main())
