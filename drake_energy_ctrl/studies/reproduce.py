"""``drake-energy-ctrl reproduce``: the paper's four experiments, two plants, three controllers, one report.

Runs every scenario of :data:`SCENARIOS` on two simulated plants
(:data:`FRICTIONS`: frictionless joints, the worst case, and the published
joint friction, the default) with three controllers each: the paper's controller
(zone damping off, the walls on the link origins where the paper puts them:
``diagrams/paper/``, the paper's numbers), with the zone damping of docs/theory.md,
"Choices and where the physics disagrees with the paper" (:data:`ZONE_DAMPING`,
the same geometry), and the shipped controller (the walls on the links' bodies,
``wall_field.contact: body``, as the shipped scenario files say, whose walls
stand further out so that the arm's body fits; :func:`controller_file`), each into its own folder
``DIR/<scenario>/<friction>/<controller>/`` (logs, ``metrics.json``, every figure, the
diagram), then measures the edge of every scenario's constraints on the default plant
(:mod:`drake_energy_ctrl.studies.edge`) and writes ``DIR/report.md`` (and the same
data as ``DIR/report.json``): for every claim of every scenario the paper's
statement, the bound, and the measured value and verdict of every plant and controller;
where the physics disagreed with the paper; the energy table (the peaks of the paper's
``E_total = T + lambda U`` and of ``E_fields``, which adds what the wall and
joint-limit fields store, ``terms/field_energy.py``); the measured edge; links to the
figures.

The zone damping used here (docs/theory.md, "Choices and where the physics disagrees with the paper"):

- walls: ``c_wall = 400 N s/m`` (the prototype's value), 0.4-0.85 of critical
  for the end effector (effective mass 45 kg along x and 9 kg along z at
  scenario 1's start, mostly the drives' reflected rotor inertia) against the
  wall field's stiffness where a 50 N push rests (``|dF/dd|`` = 6 kN/m at
  d = 25 mm);
- joints: ``c_joint = 50 N m s/rad``, 0.4 of critical for joint 2 and 0.8 for
  joint 6 against the joint-limit field's stiffness where a 20 N m push rests
  (``|dtau/dq|`` = 0.8 kN m/rad at 0.09 rad from the limit; joint inertias 5.85
  and 1.41 kg m^2 at scenario 3's pushed pose).  The paper's B = 5 N m s/rad
  alone gives 0.04 and 0.07 of critical there.

Scenario runs and edge cases are independent; ``jobs`` > 1 runs them on a local
Dask cluster of that many worker processes (:mod:`drake_energy_ctrl.studies.runner`).

The report itself (``report.md``: :func:`write_report`, the paper's statements,
the value formats) is written by ``studies/reproduce_report.py``; its names are
importable from here too.
"""

from __future__ import annotations

import dataclasses

import copy
import json
import math
import time
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

from drake_energy_ctrl.studies.reproduce_report import (
    PAPER_STATEMENTS as PAPER_STATEMENTS,
    _NOT_EXERCISED as _NOT_EXERCISED,
    _claims_by_run as _claims_by_run,
    _column_name as _column_name,
    _columns as _columns,
    _edge_text as _edge_text,
    _verdict_cell as _verdict_cell,
    disagreements as disagreements,
    energy_table as energy_table,
    fmt_bound as fmt_bound,
    fmt_value as fmt_value,
    not_exercised as not_exercised,
    unexercised as unexercised,
    write_report,
)

#: Zone damping of the second controller: wall N s/m, joint N m s/rad.
ZONE_DAMPING = {"wall": 400.0, "joint": 50.0}

#: The two simulated plants: name -> what it is (``robot: !Sim {friction: ...}``, ``config/robot.py``).
FRICTIONS = {
    "none": "frictionless joints (`!NoFriction`, the worst case)",
    "published": "published joint friction (`!PublishedFriction`, the default)",
}

#: The controllers: name -> what it is.  ``paper`` and ``zone_damping`` put the walls on the link
#: origins (``wall_field.contact: origins``, the paper); ``body`` is the shipped controller, as the
#: scenario files say: the walls act on the links' bodies (``contact: body``), no zone damping.
CONTROLLERS = {
    "paper": "the paper's controller (Table I, no zone damping, walls on the link origins)",
    "zone_damping": f"with zone damping: c_wall = {ZONE_DAMPING['wall']:g} N s/m, "
    f"c_joint = {ZONE_DAMPING['joint']:g} N m s/rad (walls on the link origins)",
    "body": "the shipped controller: walls on the links' bodies (collision geometry as capsules), no zone damping",
}
#: The controllers whose constraints the edge is measured for (it pushes link origins).
EDGE_CONTROLLERS = ("paper", "zone_damping")


@dataclass(frozen=True)
class PaperScenario:
    key: str  # "1".."4"
    file: str  # in drake_energy_ctrl.scenarios (diagrams/)
    title: str


SCENARIOS = (
    PaperScenario("1", "scenario1_multi_wall.yaml", "Multi Cartesian constraints (Figs. 2-4)"),
    PaperScenario("2", "scenario2_multi_link.yaml", "Multiple link restriction (Figs. 5-6)"),
    PaperScenario("3", "scenario3_joint_limits.yaml", "Joint-limit avoidance in a compliant state (Fig. 7)"),
    PaperScenario("4", "scenario4_manual_guidance.yaml", "Manual guidance (abstract, section V)"),
)

#: The edge cases: (scenario key, constraint).  Link 7 (the end effector) at
#: each wall, link 4 (the elbow) at C3 too, and the three joints of scenario 3.
EDGE_CASES = (
    ("1", {"wall": "C1", "link": "iiwa_link_7"}),
    ("1", {"wall": "C2", "link": "iiwa_link_7"}),
    ("2", {"wall": "C3", "link": "iiwa_link_7"}),
    ("2", {"wall": "C3", "link": "iiwa_link_4"}),
    ("3", {"joint": 2, "side": "upper"}),
    ("3", {"joint": 4, "side": "upper"}),
    ("3", {"joint": 6, "side": "upper"}),
    ("4", {"wall": "C1", "link": "iiwa_link_7"}),
)


def scenario_file(name: str) -> Path:
    """A scenario file shipped with the package (the repository's ``diagrams/``).

    Run from a checkout of the repository (the working folder holds its
    ``pyproject.toml`` and ``diagrams/``) with the package installed apart from
    it (``pip install .``), the checkout's file is the one used, so that an edit
    of ``diagrams/*.yaml`` takes; an INFO log line (``-v``) says so, once per process.
    """
    shipped = Path(str(resources.files("drake_energy_ctrl.scenarios") / name))
    checkout = _checkout_diagrams()
    if checkout is None or not (checkout / name).is_file():
        return shipped
    mine = checkout / name
    if shipped.is_file() and shipped.resolve() != mine.resolve() and checkout not in _told:
        _told.add(checkout)
        import logging

        logging.getLogger(__name__).info(
            "shipped scenarios are read from this checkout's %s/, not the installed copies in %s "
            "(pip install -e . makes them one)",
            checkout,
            shipped.parent,
        )
    return mine


_told: set = set()


def _checkout_diagrams() -> Path | None:
    """The working folder's ``diagrams/`` when the working folder is a checkout of this project, else None."""
    here = Path.cwd()
    project = here / "pyproject.toml"
    try:
        if not (here / "diagrams").is_dir() or 'name = "drake-energy-ctrl"' not in project.read_text():
            return None
    except OSError:
        return None
    return here / "diagrams"


#: Controllers that run on the paper's geometry (``diagrams/paper/``, walls on the link origins where
#: the paper puts them), where a file for the scenario is there; ``body`` runs the shipped files.
PAPER_GEOMETRY = ("paper", "zone_damping")


def controller_file(spec: "PaperScenario", controller: str) -> Path:
    """The scenario file a controller runs: the paper's geometry (``paper/``) for the paper's controllers.

    The shipped files keep the arm's body out of the walls, for which their walls
    stand further out than the paper's; the paper's own walls are in ``paper/``
    (a scenario without walls, 3, has one file).
    """
    if controller in PAPER_GEOMETRY:
        paper = scenario_file(f"paper/{spec.file}")
        if paper.exists():
            return paper
    return scenario_file(spec.file)


def with_controller(scenario, controller: str):
    """A copy of ``scenario`` with the named controller of :data:`CONTROLLERS`."""
    if controller not in CONTROLLERS:
        raise ValueError(f"controller must be one of {list(CONTROLLERS)}, got {controller!r}")
    s = copy.deepcopy(scenario)
    if controller != "body":
        s.wall_field.contact = "origins"
        for wall in s.walls:
            wall.contact = None
    if controller in PAPER_GEOMETRY:  # the paper's controllers: eq. 15 as printed, the fields without the brakes
        s.controller.damping_injection = "printed"
        s.joint_limits.braking = 0.0
        s.wall_field.braking = 0.0
    if controller == "zone_damping":
        s.wall_field.zone_damping = ZONE_DAMPING["wall"]
        s.joint_limits.zone_damping = ZONE_DAMPING["joint"]
    else:
        s.wall_field.zone_damping = 0.0
        s.joint_limits.zone_damping = 0.0
    return s


def with_friction(scenario, friction: str):
    """A copy of ``scenario`` on the simulated plant with the named friction of :data:`FRICTIONS`."""
    from drake_energy_ctrl.config.robot import NoFriction, PublishedFriction

    if friction not in FRICTIONS:
        raise ValueError(f"friction must be one of {list(FRICTIONS)}, got {friction!r}")
    s = copy.deepcopy(scenario)
    s.robot.friction = NoFriction() if friction == "none" else PublishedFriction()
    return s


def energy_peaks(log) -> dict:
    """The peaks of the energies of a run log (J) and when E_fields peaked (s)."""
    import numpy as np

    i = int(np.argmax(log["E_fields"]))
    return {
        "E_total": float(np.max(log["E_total"])),
        "E_fields": float(log["E_fields"][i]),
        "t_E_fields": float(log["time"][i]),
        "V_walls": float(np.max(log["V_walls"])),
        "V_jla": float(np.max(log["V_jla"])),
        "E_max": float(log.model.E_max),
    }


# ----------------------------------------------------------------------------
# Work items (module-level functions so that worker processes can run them)


def _run_scenario(job: dict) -> dict:
    from drake_energy_ctrl.studies.run import run_scenario
    from drake_energy_ctrl.analysis.metrics import evaluate_claims
    from drake_energy_ctrl.analysis.metrics.specs import Reversals
    from drake_energy_ctrl.analysis.plots import FIGURE_FILES
    from drake_energy_ctrl.config import load_scenario

    spec = next(s for s in SCENARIOS if s.key == job["key"])
    scenario = with_controller(load_scenario(controller_file(spec, job["controller"])), job["controller"])
    scenario = with_friction(scenario, job["friction"])
    duration = scenario.duration if job["duration"] is None else min(job["duration"], scenario.duration)
    out = Path(job["out"])
    log, claims, info = run_scenario(scenario, out, duration=duration, progress=False, plots=True)
    # Ringing below the claim's hysteresis: the same count with h / 10.
    fine = []
    for entry in scenario.claims:
        if not isinstance(entry, Reversals):
            continue
        joints = entry.joints is not None
        e = dataclasses.replace(
            entry,
            h=0.001 if joints else 0.0001,
            name=(entry.name or f"reversals_{'joints' if joints else 'walls'}") + "_fine",
        )
        (c,) = evaluate_claims(log, log.model, [e])
        fine.append({"name": c.name, "h": e.h, "value": c.value, "detail": c.detail})
    return {
        "key": spec.key,
        "friction": job["friction"],
        "controller": job["controller"],
        "out": str(out),
        "run": info,
        "energy": energy_peaks(log),
        "claims": [{**c.to_dict(), "relation": c.relation} for c in claims],
        "fine_reversals": fine,
        "figures": [FIGURE_FILES[f] for f in scenario.figures if (out / FIGURE_FILES[f]).exists()],
    }


def _run_edge(job: dict) -> dict:
    from drake_energy_ctrl.studies.edge import EdgeCase, measure
    from drake_energy_ctrl.config import load_scenario

    spec = next(s for s in SCENARIOS if s.key == job["key"])
    scenario = with_controller(load_scenario(controller_file(spec, job["controller"])), job["controller"])
    where = job["case"]
    label = (
        f"{where['wall']}, {where['link']}" if "wall" in where else f"joint {where['joint']} ({where['side']} limit)"
    )
    results = measure(EdgeCase(scenario, label, **where), steps=job["steps"])
    return {
        "key": spec.key,
        "controller": job["controller"],
        "case": where,
        "label": label,
        "mode": scenario.controller.mode,
        "results": [r.to_dict() for r in results],
    }


def _job(task: dict) -> dict:
    """One job of :func:`_map` where the runner puts it: the named work item on its job."""
    from drake_energy_ctrl.studies.runner import resolve

    return {"result": resolve(task["fn"])(task["job"])}


def _map(fn, jobs: list[dict], workers: int, progress: bool, what: str) -> list[dict]:
    """``fn`` over ``jobs`` on the runner (drake_energy_ctrl.studies.runner): serial for 1, a local Dask cluster of N."""
    from drake_energy_ctrl.studies.runner import Engine, run_tasks

    tasks = [{"key": f"{i:03d}", "fn": f"{fn.__module__}:{fn.__name__}", "job": job} for i, job in enumerate(jobs)]
    summary = run_tasks(
        f"{__name__}:_job",
        tasks,
        engine=Engine(workers=0 if workers <= 1 else workers),
        progress=progress,
        label=what + "s",
    )
    failed = [(r, jobs[int(r["key"])]) for r in summary.rows if r["error"] is not None]
    if failed:
        row, job = failed[0]
        raise RuntimeError(f"{what} {job}: {row['error']} ({len(failed)} of {len(jobs)} failed)")
    return [r["result"] for r in summary.rows]


def reproduce(
    out_dir,
    *,
    scenarios=None,
    duration: float | None = None,
    edge: bool = True,
    edge_steps: int = 6,
    jobs: int = 1,
    progress: bool = True,
    edge_cases=EDGE_CASES,
) -> dict:
    """Run the paper's scenarios with both controllers, measure the edge, write ``report.md``.

    Args:
        out_dir: output folder (created).
        scenarios: keys of :data:`SCENARIOS` to run ("1".."4"); None: all.
        duration: cap every run at this many seconds (a quick look; claims that
            need the whole run then fail, and the report says so).
        edge: measure the edge (:mod:`drake_energy_ctrl.studies.edge`).
        edge_steps: bisection steps per edge (each a short simulation).
        jobs: worker processes.
        progress: print a line per finished run.
        edge_cases: the (scenario key, constraint) pairs to measure (default
            :data:`EDGE_CASES`).

    Returns the report's data (also written to ``report.json``).
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    keys = [s.key for s in SCENARIOS] if scenarios is None else [str(k) for k in scenarios]
    unknown = [k for k in keys if k not in {s.key for s in SCENARIOS}]
    if unknown:
        raise ValueError(f"scenarios: unknown {unknown}; the paper's scenarios are 1, 2, 3, 4")
    if duration is not None and not duration > 0:
        raise ValueError(f"duration: must be > 0 s, got {duration}")
    if int(edge_steps) != edge_steps or edge_steps < 1:
        raise ValueError(f"edge_steps: must be a positive integer, got {edge_steps}")
    if int(jobs) != jobs or jobs < 1:
        raise ValueError(f"jobs: must be a positive integer, got {jobs}")
    start = time.perf_counter()
    specs = [s for s in SCENARIOS if s.key in keys]
    run_jobs = [
        {
            "key": s.key,
            "friction": f,
            "controller": c,
            "duration": duration,
            "out": str(out / Path(s.file).stem / f / c),
        }
        for s in specs
        for f in FRICTIONS
        for c in CONTROLLERS
    ]
    runs = _map(_run_scenario, run_jobs, jobs, progress, "scenario run")
    edges = []
    if edge:
        edge_jobs = [
            {"key": k, "controller": c, "case": case, "steps": int(edge_steps)}
            for k, case in edge_cases
            if k in keys
            for c in EDGE_CONTROLLERS
        ]
        edges = _map(_run_edge, edge_jobs, jobs, progress, "edge case")
    data = {
        "scenarios": [{"key": s.key, "file": s.file, "title": s.title, "name": Path(s.file).stem} for s in specs],
        "controllers": CONTROLLERS,
        "frictions": FRICTIONS,
        "zone_damping": ZONE_DAMPING,
        "duration_cap_s": duration,
        "edge_steps": edge_steps if edge else None,
        "runs": runs,
        "edges": edges,
        "wall_time_s": time.perf_counter() - start,
    }
    data["body_figure"] = _body_figure(out, runs)
    (out / "report.json").write_text(json.dumps(data, indent=2, default=_json_default) + "\n")
    write_report(data, out / "report.md")
    return data


def _body_figure(out: Path, runs: list[dict]) -> str | None:
    """Scenario 1's origin vs body distance, paper's controller and shipped controller side by side (default plant)."""
    from drake_energy_ctrl.wiring.logs import load_log
    from drake_energy_ctrl.analysis.plots.body_contact import body_vs_origins_figure

    found = {
        r["controller"]: Path(r["out"]) / "log.npz"
        for r in runs
        if r["key"] == "1" and r.get("friction", "published") == "published"
    }
    if not {"paper", "body"} <= set(found) or not all(found[c].exists() for c in ("paper", "body")):
        return None
    logs = {c: load_log(found[c]) for c in ("paper", "body")}
    panels = {
        "paper's controller: the paper's walls on the link origins": (logs["paper"], logs["paper"].model),
        "shipped controller: walls on the link bodies": (logs["body"], logs["body"].model),
    }
    path = body_vs_origins_figure(
        panels,
        out / "scenario1_multi_wall" / "body_vs_origins.png",
        "Scenario 1: distance of the nearest link origin and link body to each wall",
    )
    return str(path)


def _json_default(x):
    if isinstance(x, float) and not math.isfinite(x):
        return None
    raise TypeError(f"not JSON serialisable: {type(x).__name__}")
