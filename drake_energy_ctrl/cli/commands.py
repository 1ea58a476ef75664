"""The commands of ``drake-energy-ctrl``: what each runs and what it prints, and its exit status.

One function per command, ``_cmd_simulate`` ... ``_cmd_trials``, each taking
the parsed options (``cli/parser.py``), checking them (``cli/checks.py``),
running the study (``studies/run.py``, ``studies/reproduce.py``, ``studies/sweep.py``,
``studies/tune.py``, ``studies/trials.py``; ``wiring/view.py`` for ``view``,
``wiring/builder.py`` for ``diagram``) and printing its summary:
:func:`_print_summary` after a run (duration, real-time factor, the minimum wall
and body distances, the peak of E_total, eq. 10, against E_max, which claims
held), :func:`_print_envelope` before it (``control/envelope.py``).  Each returns
``EXIT_OK`` or ``EXIT_FAILED``; ``fri-sim`` hands its arguments to
``fri_sim/cli.py``.
"""

from __future__ import annotations

import sys
from pathlib import Path

from drake_energy_ctrl.cli.checks import (
    EXIT_FAILED,
    EXIT_OK,
    _BadInput,
    _check_duration,
    _check_out_dir,
    _engine,
    _load,
    _lock_out_dir,
    _with_controller_period,
)
from drake_energy_ctrl.studies.run import run_scenario, write_diagram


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
