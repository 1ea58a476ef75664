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

The command is in four modules: ``cli/parser.py`` (the options of every
command), ``cli/checks.py`` (the checks of the options before anything runs,
the ``--out`` lock, the exit codes), ``cli/commands.py`` (each command's run
and what it prints) and this package's :func:`main`, which dispatches and
turns bad input into one line and exit 2.  ``python -m drake_energy_ctrl.cli``
runs :func:`main` (``cli/__main__.py``).
"""

from __future__ import annotations

import logging
import signal
import sys
import threading

from drake_energy_ctrl.cli.checks import (
    EXIT_BAD_INPUT,
    EXIT_FAILED,
    EXIT_OK,
    LOCK_NAME as LOCK_NAME,
    _BadInput,
    _check_duration as _check_duration,
    _check_out_dir as _check_out_dir,
    _engine as _engine,
    _held_locks as _held_locks,
    _load as _load,
    _lock_out_dir as _lock_out_dir,
    _release_locks,
    _with_controller_period as _with_controller_period,
)
from drake_energy_ctrl.cli.commands import (
    _cmd_diagram,
    _cmd_fri_sim,
    _cmd_reproduce,
    _cmd_simulate,
    _cmd_sweep,
    _cmd_trials,
    _cmd_tune,
    _cmd_view,
    _print_envelope as _print_envelope,
    _print_summary as _print_summary,
)
from drake_energy_ctrl.cli.parser import (
    _add_engine_args as _add_engine_args,
    _add_set_arg as _add_set_arg,
    _parser,
    _Parser as _Parser,
    _version as _version,
)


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
