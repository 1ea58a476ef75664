"""``drake-energy-ctrl trials --runs N --seed S --out DIR``: randomized closed-loop trials, judged from their logs.

Trial ``i`` of seed ``S`` is a scenario drawn from ``numpy.random.SeedSequence([S, i])``
(:func:`make_trial`), on the runner (:mod:`drake_energy_ctrl.studies.runner`):

- a random start pose inside the controller limits and outside every joint-limit zone;
- one to three walls (rectangles with their edges near the path, unbounded
  planes, keep-out spheres) placed in front of a random *subject* link along
  the direction the end effector will move, every constrained point starting
  outside every activation zone;
- a trajectory that drives the end effector through the walls' planes, then
  sideways across a rectangle's edge or corner, and back (at most 0.2 m/s);
- random hands and pushes within the edge docs/results/paper.md states (Cartesian hands at most 60 N and 0.25 m/s, joint
  hands at most 20 N m and 0.25 rad/s, pushes at most 50 N or 15 N m, ramped
  over >= 0.2 s), then fitted *inside the safety envelope* (``control/envelope.py``):
  when the people's work estimate (:func:`people_work_estimate`) exceeds
  :data:`INSIDE_SHARE` of the work the envelope allows (``W_people``, what the
  fields stop beyond E_max), every force is scaled down to fit.  With
  ``beyond=True`` (``trials --beyond``) the forces are instead scaled up, 1-4x,
  until the estimate exceeds ``W_people``: the trials outside the envelope;
- joint friction on (published values) or off;
- ``wall_field.contact: body | origins`` when this version's scenarios have
  that field (:func:`contact_modes`), one per trial; otherwise origins only (the row
  says which).  With body contact the walls stand :data:`BODY_CLEARANCE` further out,
  and every link's capsule, not only its origin, starts outside every activation zone.

Each log is judged (:func:`judge`): no constrained point behind a wall, and no
link body behind a wall in body contact (in origins contact, the paper's rule,
only the link origins are held, so a body may cross by design); no joint past its
controller limit; every logged value finite; the commanded torque within the
effort limits and its change per 1 ms tick at most :data:`MAX_TORQUE_STEP`;
and the energy claim made honest: with ``W_in(t)`` the time integral of the
positive part of the external forces' power ``tau_external . v`` (hands,
pushes, contact: the simulated station's exact external torque),

    E_total(t) <= 1.01 E_max + W_in(t) + V_fields(0)

(``V_fields(0)``: the wall fields' potential at the start, 0 here by
construction, computed all the same), and ``E_total <= 1.01 E_max`` while
nothing external has acted.  The Coriolis compensation's own work
``int max(0, v . tau_coriolis) dt`` is reported per run (``W_coriolis``), not
credited to the bound.  Each row records the envelope (``W_people_J``), the
people's work estimate and the margin ``W_people - W_in`` (``envelope_margin_J``;
``outside_ratio = W_in / W_people``).  Inside the envelope every failed check is a
violation.  Beyond it (``beyond``) only a non-finite value or a torque above the
effort limits is; crossings, joints past their limits, torque steps and energy
breaches are recorded as degradations (``degraded``) beside how far outside the
trial was.  Failing trials are written as scenario files in ``DIR/failures/``;
the last line printed is ``runs=N violations=K``.

The trials are drawn in ``studies/trials_draw.py`` (:func:`make_trial`) and judged
in ``studies/trials_judge.py`` (:func:`judge`); this module runs them
(:func:`run_trial`, :func:`run_trials`), and every name of those two is importable from here.
"""

from __future__ import annotations

from pathlib import Path
from typing import Mapping

from drake_energy_ctrl.studies.trials_draw import (
    BODY_CLEARANCE as BODY_CLEARANCE,
    INSIDE_SHARE as INSIDE_SHARE,
    JOINTS as JOINTS,
    LINKS as LINKS,
    Q_NOMINAL as Q_NOMINAL,
    Q_SPREAD as Q_SPREAD,
    _basis as _basis,
    _Model,
    _people as _people,
    _scale_people as _scale_people,
    _start_pose as _start_pose,
    _starts_in_a_zone as _starts_in_a_zone,
    _trajectory as _trajectory,
    _unit as _unit,
    _wall as _wall,
    contact_modes,
    make_trial,
    people_work_estimate,
)
from drake_energy_ctrl.studies.trials_judge import (
    ENERGY_SLACK as ENERGY_SLACK,
    EXTERNAL_EPS as EXTERNAL_EPS,
    HARD_VIOLATIONS as HARD_VIOLATIONS,
    MAX_TORQUE_STEP as MAX_TORQUE_STEP,
    _crossing as _crossing,
    _field_potential_at_start as _field_potential_at_start,
    judge,
)

TASK = "drake_energy_ctrl.studies.trials:run_trial"


def run_trial(task: Mapping) -> dict:
    """Draw, run and judge one trial; the row has the verdict, the figures and, when violated, the scenario."""
    from pydrake.common.yaml import yaml_dump

    from drake_energy_ctrl.studies.run import run_scenario
    from drake_energy_ctrl.config import loads_scenario

    from drake_energy_ctrl.config.model_checks import scenario_envelope

    beyond = bool(task.get("beyond", False))
    raw = make_trial(task["seed"], task["index"], max_duration=float(task.get("max_duration") or 8.0), beyond=beyond)
    text = yaml_dump(raw)
    scenario = loads_scenario(text, source=raw["name"])
    log, _, info = run_scenario(scenario, None, progress=False, plots=False)
    row = judge(log, log.model, scenario, envelope=scenario_envelope(scenario), beyond=beyond)
    row["people_estimate_J"] = people_work_estimate(scenario, _Model.get())
    row.update(
        {
            "walls": len(scenario.walls),
            "shapes": ",".join(type(w.shape).__name__ for w in scenario.walls),
            "friction": scenario.robot.friction.kind,
            "contact": getattr(scenario.wall_field, "contact", "origins"),
            "hands": len(scenario.hands),
            "pushes": len(scenario.pushes),
            "simulated_s": float(scenario.duration),
            "sim_wall_time_s": float(info["wall_time_s"]),
        }
    )
    if row["violations"]:
        row["scenario_yaml"] = text
    return row


def run_trials(
    runs: int,
    seed: int,
    out_dir,
    *,
    engine=None,
    resume: bool = False,
    progress: bool = True,
    max_duration: float = 8.0,
    beyond: bool = False,
) -> dict:
    """Run ``runs`` trials of ``seed`` into ``out_dir``; failing ones as scenario files in ``failures/``.

    ``beyond``: the people drawn outside the envelope (module docstring); the result's ``degradation``
    lists each degraded trial with how far outside it was.
    """
    from drake_energy_ctrl.studies.runner import Engine, run_tasks

    out = Path(out_dir)
    tasks = [
        {
            "key": f"{seed}-{i:05d}",
            "seed": int(seed),
            "index": i,
            "max_duration": float(max_duration),
            "beyond": bool(beyond),
            "columns": {"trial_seed": int(seed), "index": i},
        }
        for i in range(int(runs))
    ]
    result = run_tasks(TASK, tasks, out, engine=engine or Engine(), resume=resume, progress=progress, label="trials")
    failures = out / "failures"
    violated = [r for r in result.rows if r.get("error") or r.get("violated")]
    for r in violated:
        failures.mkdir(parents=True, exist_ok=True)
        if r.get("scenario_yaml"):
            why = r.get("violations") or ""
            (failures / f"trial_{r['key']}.yaml").write_text(f"# violations: {why}\n" + r["scenario_yaml"])
        else:  # the task itself failed: what it was and why
            (failures / f"trial_{r['key']}.txt").write_text(f"seed {seed} index {r['index']}: {r.get('error')}\n")
    counts = {}
    for r in violated:
        for name in (r.get("violations") or "error").split(","):
            counts[name] = counts.get(name, 0) + 1
    degradation = sorted(
        (
            {
                "key": r["key"],
                "degraded": r.get("degraded") or "",
                "outside_ratio": r.get("outside_ratio"),
                "W_in": r.get("W_in"),
                "max_crossing_m": r.get("max_crossing_m"),
                "max_torque_step": r.get("max_torque_step"),
                "min_joint_margin": r.get("min_joint_margin"),
            }
            for r in result.rows
            if r.get("degraded")
        ),
        key=lambda x: -(x["outside_ratio"] or 0.0),
    )
    margins = [r["envelope_margin_J"] for r in result.rows if r.get("envelope_margin_J") is not None]
    return {
        "runs": len(result.rows),
        "violations": len(violated),
        "by_kind": counts,
        "beyond": bool(beyond),
        "degradation": degradation,
        "min_envelope_margin_J": min(margins) if margins else None,
        "executed": result.executed,
        "wall_time_s": result.wall_time_s,
        "rate_runs_per_s": result.rate,
        "engine": result.engine,
        "table": str(result.table),
        "contact_modes": contact_modes(),
        "rows": result.rows,
    }
