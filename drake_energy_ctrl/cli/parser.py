"""The options of ``drake-energy-ctrl`` and of each of its commands (argparse), with one-line errors.

:func:`_parser` builds the command line: ``simulate``, ``view``, ``diagram``,
``reproduce``, ``sweep``, ``tune``, ``trials`` and ``fri-sim`` (whose options
are ``fri_sim/cli.py``'s), ``--verbose`` and ``--version``; ``--set PATH=VALUE``
on every command that takes a scenario (:func:`_add_set_arg`) and the runner's
options on the studies that run many simulations (:func:`_add_engine_args`).
:class:`_Parser` prints an argparse error as one line with exit status 2, not
the usage block.  ``docs/user/cli.md`` shows each command's ``--help`` as this
prints it (``scripts/cli_help.py`` writes it, ``tests/test_docs.py`` checks it).
"""

from __future__ import annotations

import argparse

from drake_energy_ctrl.cli.checks import EXIT_BAD_INPUT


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
