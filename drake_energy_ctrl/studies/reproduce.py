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

#: What the paper says, per (scenario, claim name); the metric's own statement otherwise.
PAPER_STATEMENTS = {
    ("1", "min_wall_distance"): '"the robot respects all Cartesian constraints" (IV-A1)',
    ("1", "energy_bound"): '"the energy E_total never exceeding the threshold E_max" (IV-A1, Fig. 4)',
    ("1", "tracking_offset"): '"the end-effector is only able to track the trajectory with an offset, until the '
    'trajectory no longer violates the constraint C1" (IV-A1)',
    ("1", "return_time"): '"the end-effector moves back on the z-component of the trajectory" once it leaves '
    "C2, and tracks again once it leaves C1 (IV-A1)",
    ("1", "reversals_walls"): '"thanks to energy scaling, no oscillations occur while moving along the '
    'constraints of C1 and C2, nor in the transition phase between C1 and C2" (IV-A1)',
    ("2", "min_wall_distance"): '"even when multiple joints are pulled/pushed against the virtual wall for a '
    'period of 5.5s, none of the respective links violate the constraint C3" (IV-A2)',
    ("2", "sigma_rises"): '"When all the respective links have crossed their respective activation distance '
    '[...] the respective scaling factor sigma of the spring is increased and a repulsive force is generated" (IV-A2)',
    ("2", "return_time"): '"Once the robot is released, it automatically approaches back on the desired '
    'trajectory" (IV-A2)',
    ("2", "energy_bound"): '"[...] while complying with the specified safe energy threshold" (IV-A2)',
    ("2", "simultaneous_walls"): 'setup: links 4, 6, 7 pushed against C3 together "for a period of 5.5s" (IV-A2)',
    ("2", "reversals_walls"): '"multiple links encountered Cartesian constraints. No oscillatory behaviour could '
    'be monitored" (V)',
    ("3", "joint_limits"): '"None of these joints violated these limits" (IV-B)',
    ("3", "simultaneous_joints"): '"all axes where manually pushed into the limit simultaneously over a period '
    'of 7s" (IV-B)',
    ("3", "reversals_joints"): '"None of these joints show an oscillatory behaviour" (IV-B)',
    ("3", "energy_bound"): '"By exceeding the maximal specified energy threshold, the manipulator was brought '
    'into compliant state" (IV-B): E_total stays at E_max',
    ("4", "min_wall_distance"): '"avoidance of restricted workspace areas [...] in automatic mode and manual '
    'guidance" (abstract)',
    ("4", "sigma_rises"): "the wall's field acts under manual guidance as in automatic mode (abstract)",
    ("4", "joint_limits"): '"During pHRI, the robot can manually be guided by the human. The presented '
    'controller keeps the robot from violating its joint limits" (V)',
    ("4", "reversals_walls"): '"No oscillatory behaviour could be monitored, when approaching the activation '
    'zone of the potential field" (V)',
    ("4", "reversals_joints"): '"No oscillatory behaviour could be monitored, when approaching the activation '
    'zone of the potential field" (V)',
    ("4", "energy_bound"): '"the presented controller reacts in a compliant manner, without exceeding '
    'predefined energy thresholds" (V)',
    ("4", "freely_movable"): '"the stiffness of the spatial spring is decreased and the robot can be freely '
    'moved" (IV-A2); "the robot can manually be guided by the human" (V)',
}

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


# ----------------------------------------------------------------------------
# The report


def fmt_value(value, unit: str) -> str:
    """A measured value as the report shows it."""
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return "not measured" if value is None else str(value)
    if unit == "m":
        return f"{1e3 * value:.1f} mm"
    if unit == "E/E_max":
        return f"{value:.3f} E_max"
    if unit == "s":
        return f"{value:.2f} s"
    if unit == "rad":
        return f"{value:.4f} rad"
    if unit in ("samples", "reversals"):
        return f"{value:g}"
    if unit == "N":
        return f"{value:.1f} N"
    return f"{value:.4g} {unit}"


def fmt_bound(claim: dict) -> str:
    bound = claim.get("bound")
    if bound is None:
        return "reported"
    rel = claim.get("relation", "<=")
    return f"{rel} {fmt_value(bound, claim['unit'])}"


def _claims_by_run(data: dict) -> dict:
    return {
        (r["key"], r.get("friction", "published"), r["controller"]): {c["name"]: c for c in r["claims"]}
        for r in data["runs"]
    }


def _columns(data: dict) -> list[tuple[str, str]]:
    """(friction, controller) of every run, in the report's column order."""
    return [(f, c) for f in data.get("frictions", {"published": ""}) for c in data["controllers"]]


def _column_name(friction: str, controller: str) -> str:
    return f"{friction} friction, {controller.replace('_', ' ')}"


#: Words of a claim's detail that say the run did not exercise it (a cut run, a missed setup).
_NOT_EXERCISED = ("not measured", "not exercised", "never inside", "never all inside", "no approach")


def not_exercised(claim: dict) -> bool:
    """Did the run never get to test the claim (its verdict; a record written before verdicts: its detail)?"""
    if "verdict" in claim:
        return claim["verdict"] == "not exercised"
    return not claim["passed"] and any(w in claim["detail"] for w in _NOT_EXERCISED)


def disagreements(data: dict) -> list[str]:
    """Sentences on where the runs disagree with the paper (claims the paper's controller fails, and more), per plant.

    Claims that failed because the run did not exercise them are left out
    (:func:`unexercised` lists them).
    """
    lines = []
    by_run = _claims_by_run(data)
    titles = {s["key"]: s["title"] for s in data["scenarios"]}
    for friction in data.get("frictions", {"published": ""}):
        plant = f"{friction} friction"
        for s in data["scenarios"]:
            k = s["key"]
            paper, zone = by_run.get((k, friction, "paper"), {}), by_run.get((k, friction, "zone_damping"), {})
            for name, c in paper.items():
                if not c["passed"] and not not_exercised(c):
                    z = zone.get(name)
                    fix = " With zone damping it holds" if z and z["passed"] else " It fails with zone damping too"
                    fix += f" ({fmt_value(z['value'], z['unit'])})." if z else "."
                    lines.append(
                        f"Scenario {k} ({titles[k]}), {plant}, `{name}`: the paper's controller measures "
                        f"{fmt_value(c['value'], c['unit'])} against {fmt_bound(c)}: {c['detail']}.{fix}"
                    )
            for name, c in zone.items():
                if not c["passed"] and not not_exercised(c) and paper.get(name, {}).get("passed", False):
                    lines.append(
                        f"Scenario {k}, {plant}, `{name}`: fails with zone damping only "
                        f"({fmt_value(c['value'], c['unit'])}): {c['detail']}."
                    )
    for r in data["runs"]:
        if r["controller"] != "paper":
            continue
        friction = r.get("friction", "published")
        for f in r["fine_reversals"]:
            z = next(
                (
                    x
                    for x in data["runs"]
                    if x["key"] == r["key"]
                    and x.get("friction", "published") == friction
                    and x["controller"] == "zone_damping"
                ),
                None,
            )
            zf = next((x for x in (z or {}).get("fine_reversals", []) if x["name"] == f["name"]), None)
            if f["value"] is not None and math.isfinite(f["value"]) and f["value"] > 2:
                lines.append(
                    f"Scenario {r['key']}, {friction} friction: below the claim's hysteresis the paper's controller "
                    f"still rings: with h = {f['h']:g} {'rad' if 'joints' in f['name'] else 'm'} the most reversals "
                    f"of one approach are {f['value']:g}" + (f" (zone damping: {zf['value']:g})" if zf else "") + "."
                )
    return lines


def unexercised(data: dict) -> list[str]:
    """The claims a run failed without testing them (cut short, or a setup that missed)."""
    return [
        f"scenario {r['key']} ({_column_name(r.get('friction', 'published'), r['controller'])}), "
        f"`{c['name']}`: {c['detail']}"
        for r in data["runs"]
        for c in r["claims"]
        if not_exercised(c)
    ]


def _verdict_cell(claim: dict) -> str:
    """A claim's verdict in the report's table: pass, **FAIL** or not exercised."""
    if not_exercised(claim):
        return "not exercised"
    return "pass" if claim["passed"] else "**FAIL**"


def write_report(data: dict, path) -> Path:
    """``report.md`` from the data of :func:`reproduce`."""
    path = Path(path)
    by_run = _claims_by_run(data)
    lines = ["# The paper's experiments, reproduced", ""]
    cap = data.get("duration_cap_s")
    columns = _columns(data)
    lines.append(
        "Every scenario of the paper (`diagrams/`) run in simulation (Drake, iiwa 7 R800 with reflected rotor "
        "inertia, 1 ms) on two plants, "
        + "; ".join(f"**{f} friction** = {what}" for f, what in data.get("frictions", {}).items())
        + ", each with the controllers "
        + "; ".join(f"**{c.replace('_', ' ')}** = {what}" for c, what in data["controllers"].items())
        + "."
        + (
            f" Runs were cut at {cap:g} s: claims that need the whole run are not exercised for that reason alone."
            if cap
            else ""
        )
    )
    lines += [
        "",
        "## Claims",
        "",
        "| scenario | claim | the paper's statement | bound | "
        + " | ".join(f"{_column_name(f, c)}: measured | verdict" for f, c in columns)
        + " |",
        "|---|---|---|---|" + "---|---|" * len(columns),
    ]
    for s in data["scenarios"]:
        k = s["key"]
        runs = [by_run.get((k, f, c), {}) for f, c in columns]
        names = list(dict.fromkeys(n for r in runs for n in r))
        for name in names:
            c = next(r[name] for r in runs if name in r)
            statement = PAPER_STATEMENTS.get((k, name), c["statement"])
            row = [f"{k}: {s['title']}", f"`{name}`", statement, fmt_bound(c)]
            for cc in (r.get(name) for r in runs):
                row += ["-", "-"] if cc is None else [fmt_value(cc["value"], cc["unit"]), _verdict_cell(cc)]
            lines.append("| " + " | ".join(r.replace("|", "/") for r in row) + " |")
    lines += ["", "Details of every claim (where, when, per link or joint) are in each run's `metrics.json`.", ""]
    lines += energy_table(data)

    if data.get("body_figure"):
        rel = Path(data["body_figure"])
        rel = rel.relative_to(path.parent) if rel.is_relative_to(path.parent) else rel
        lines += [
            "## Body contact vs link origins",
            "",
            f"![Scenario 1: origin and body distance to each wall]({rel})",
            "",
            "With the walls on the link origins (the paper) the origins stay in front while the links' "
            "bodies (their collision geometry as capsules) may reach through the walls; with body contact "
            "the bodies stay in front.",
            "",
        ]
    lines += ["## Where the physics disagreed with the paper", ""]
    found = disagreements(data)
    lines += [f"- {x}" for x in found] or ["- Every claim that was exercised held with the paper's controller."]
    lines += [
        "- Wall C3 is at z = 0.2 m, not 0.1 m: link 4's origin cannot go below 0.14 m on the iiwa 7 "
        '(docs/theory.md, "Choices and where the physics disagrees with the paper").',
        "- The motion spring holds at most sqrt(2 E_max Kt) = 89 N: beyond that it gives way at once and the "
        "robot is compliant (lambda about 0.05 in scenarios 2 and 3). The people in scenarios 2-4 are hands "
        "that move at 0.05-0.25 m/s (rad/s) and press with at most 20-60 N (N m), as a person "
        "does; constant forces are used only for the edge below.",
        "",
    ]

    missed = unexercised(data)
    if missed:
        lines += [
            "## Claims these runs did not exercise",
            "",
            "Neither passed nor failed (a claim that was not tested cannot pass), they say nothing about the paper:",
            "",
        ]
        lines += [f"- {x}" for x in missed] + [""]

    lines += ["## The measured edge", ""]
    if not data.get("edges"):
        lines += ["Not measured in this run (`--no-edge`).", ""]
    else:
        lines += [
            "For each scenario's wall (and scenario 3's joint limits), with the scenario's own gains (Table I) and "
            "mode, by bisection over short simulations: the largest constant force (torque) on the link's origin "
            "(the joint) towards the constraint that it holds, from rest 5 mm (0.005 rad) outside the activation "
            "zone with the start pose held, (a) leaning in: ramped over 1 s, so that what gives way is the spring's "
            "static limit (89 N) and the wall then holds what the drives can; (b) shoved: applied at once, the "
            "spring overshoots and gives way early; and (c) the largest speed at which the link (joint) enters the "
            "zone, coasting, that is still stopped within 1 s. "
            f"{data['edge_steps']} bisection steps below the top of the range (400 N, 200 N m, 3 m/s, 3 rad/s); each "
            "cell is the largest value that held and, in brackets, the smallest that crossed.",
            "",
            "| scenario | constraint, point | mode | leaning in: paper | zone damping | shoved: paper | zone damping "
            "| entry speed: paper | zone damping |",
            "|---|---|---|---|---|---|---|---|---|",
        ]
        groups = {}
        for e in data["edges"]:
            groups.setdefault((e["key"], e["label"]), {})[e["controller"]] = e
        for (k, label), both in groups.items():
            mode = next(iter(both.values()))["mode"]
            row = [k, label, mode.replace("_", " ")]
            for i in range(len(next(iter(both.values()))["results"])):
                for c in ("paper", "zone_damping"):
                    e = both.get(c)
                    row.append(_edge_text(e["results"][i]) if e else "-")
            lines.append("| " + " | ".join(row) + " |")
        lines.append("")

    lines += ["## Runs and figures", ""]
    for r in data["runs"]:
        info = r["run"]
        rel = Path(r["out"]).relative_to(path.parent) if Path(r["out"]).is_relative_to(path.parent) else Path(r["out"])
        figs = ", ".join(f"[{f}]({rel / f})" for f in r["figures"]) or "none"
        lines.append(
            f"- scenario {r['key']}, {_column_name(r.get('friction', 'published'), r['controller'])}: "
            f"{info['simulated_time_s']:.1f} s simulated "
            f"in {info['wall_time_s']:.0f} s; `{rel}/`: {figs}, [metrics.json]({rel / 'metrics.json'})"
        )
    lines.append("")
    path.write_text("\n".join(lines))
    return path


def energy_table(data: dict) -> list[str]:
    """The report's energy section: per scenario, plant and controller, the peaks of E_total and E_fields."""
    lines = [
        "## Energy: what the bound counts",
        "",
        "`E_total = T + lambda U` (eq. 10, what the energy scaler bounds by default) leaves out what the wall "
        "and joint-limit fields store; `E_fields = T + lambda U + V_walls + V_jla` counts it "
        "(`terms/field_energy.py`). Peaks over each run, J (`V_walls`, `V_jla`: their own peaks):",
        "",
        "| scenario | plant | controller | E_max | peak E_total | peak E_fields (at) | peak E_fields / E_max "
        "| peak V_walls | peak V_jla |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for r in data["runs"]:
        e = r.get("energy")
        if not e:
            continue
        lines.append(
            f"| {r['key']} | {r.get('friction', 'published')} friction | {r['controller'].replace('_', ' ')} | "
            f"{e['E_max']:g} | {e['E_total']:.3f} | {e['E_fields']:.3f} ({e['t_E_fields']:.2f} s) | "
            f"{e['E_fields'] / e['E_max']:.3f} | {e['V_walls']:.3f} | {e['V_jla']:.3f} |"
        )
    return lines + [""]


def _edge_text(result: dict) -> str:
    held, failed, unit = result["held"], result["failed"], result["unit"]
    if failed is None:
        return f">= {held:.3g} {unit}"
    return f"{held:.3g} {unit} ({failed:.3g} crossed)"
