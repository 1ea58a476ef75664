"""One run of a sweep, a tuning or a trial: (scenario YAML text, overrides, seed) -> a row of metrics.

:func:`run_task` is the function the runner (:mod:`drake_energy_ctrl.studies.runner`)
sends to its workers.  A task is plain data:

- ``scenario``: the scenario file's YAML text;
- ``overrides``: ``{path: value}``, a path naming a field of the scenario
  file as a user writes it: ``wall_field.stiffness``,
  ``walls[0].activation_distance``, ``controller.E_max``, ``controller.Kt[0][0]``;
  applied to the file's data before it is read, so the value is checked like
  a value in the file (``ScenarioError`` naming the field);
- ``seed`` and ``q0_noise`` (rad): the start pose moved by a seeded uniform
  offset in [-q0_noise, q0_noise] per joint (0: the seed is a replicate);
- ``duration`` (s, optional): cut the run;
- ``metrics``: names from :data:`METRICS`;
- ``log_dir`` (optional): keep the run's log and ``metrics.json`` there.

Every row also says whether the safety claims held (``safe``: no constrained
point behind a wall, E_total <= 1.01 E_max, no joint past its controller
limit, and no body behind a wall where that claim exists) and which failed.
"""

from __future__ import annotations

from pathlib import Path
from typing import Mapping

import numpy as np

from drake_energy_ctrl.common.validation import ConfigError

# The field paths of a scenario (``walls[0].stiffness``) are the configuration's, shared with ``--set``.
from drake_energy_ctrl.config.loading import format_path as _fmt, parse_path, set_path  # noqa: F401

#: name -> (unit, what it is).  Computed by :func:`measure` with the metrics of ``drake_energy_ctrl.analysis.metrics``.
METRICS = {
    "min_wall_distance": ("m", "smallest signed distance of a constrained point to a wall (metrics.min_wall_distance)"),
    "min_body_distance": ("m", "smallest signed distance of a link's body to a wall (metrics.min_body_distance)"),
    "max_E_total": ("J", "largest E_total = T + lambda U"),
    "max_E_ratio": ("E/E_max", "largest E_total / E_max (metrics.energy_bound)"),
    "reversals": ("reversals", "most direction reversals in one approach to a wall (metrics.reversals)"),
    "tracking_error": ("m", "RMS of |p_WE - p_WD| over the run"),
    "max_tracking_error": ("m", "largest |p_WE - p_WD|"),
    "return_time": ("s", "time to return within 5 mm after the walls (metrics.return_to_desired)"),
    "peak_torque": ("N m", "largest |tau_commanded| of any joint"),
    "saturation_time": ("s", "time the controller clipped its command to the effort limits"),
}


def body_metric_available() -> bool:
    """Does this version measure the distance of link bodies (``metrics.min_body_distance``)?"""
    from drake_energy_ctrl.analysis import metrics

    return hasattr(metrics, "min_body_distance")


def default_metrics() -> list[str]:
    """Every metric this version can measure."""
    return [m for m in METRICS if m != "min_body_distance" or body_metric_available()]


def apply_overrides(text: str, overrides: Mapping) -> str:
    """The scenario YAML text with ``overrides`` applied (tags kept, comments dropped)."""
    from pydrake.common.yaml import yaml_dump, yaml_load

    raw = yaml_load(data=text) if text.strip() else {}
    for path, value in (overrides or {}).items():
        set_path(raw, path, _plain(value))
    return yaml_dump(raw)


def _plain(value):
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, (list, tuple, np.ndarray)):
        return [_plain(v) for v in value]
    return value


def build_scenario(task: Mapping):
    """The task's scenario: file text, overrides, seeded start-pose offset; validated."""
    from drake_energy_ctrl.config import loads_scenario, validate_scenario

    text = apply_overrides(task["scenario"], task.get("overrides") or {})
    scenario = loads_scenario(text, source=task.get("source", "<scenario>"), validate=False)
    noise = float(task.get("q0_noise") or 0.0)
    if noise > 0:
        rng = np.random.default_rng(int(task.get("seed") or 0))
        scenario.q0 = (np.asarray(scenario.q0, dtype=float) + rng.uniform(-noise, noise, 7)).tolist()
    validate_scenario(scenario)
    return scenario


def safety_specs():
    """The safety claims every row is judged by (the body-distance claim where this version has it)."""
    from drake_energy_ctrl.analysis.metrics.specs import SPEC_OF_KIND, EnergyBound, JointLimits, MinWallDistance

    specs = [MinWallDistance(), EnergyBound(slack=0.01), JointLimits()]
    body = SPEC_OF_KIND.get("min_body_distance")
    if body is not None:
        specs.append(body())
    return specs


def run_task(task: Mapping) -> dict:
    """Run one task (see the module docstring): its row of metrics and safety verdicts."""
    from drake_energy_ctrl.analysis.metrics import evaluate_claims
    from drake_energy_ctrl.studies.run import run_scenario

    scenario = build_scenario(task)
    duration = task.get("duration")
    duration = scenario.duration if duration is None else min(float(duration), scenario.duration)
    log_dir = task.get("log_dir")
    log, _, info = run_scenario(
        scenario, Path(log_dir) if log_dir else None, duration=duration, progress=False, plots=False
    )
    row = measure(log, log.model, task.get("metrics") or default_metrics())
    safety = [c for c in evaluate_claims(log, log.model, [s for s in safety_specs() if _applies(s, log.model)])]
    row["safe"] = all(c.passed for c in safety)
    row["safety_failed"] = ",".join(c.name for c in safety if not c.passed)
    row["simulated_s"] = float(duration)
    row["sim_wall_time_s"] = float(info["wall_time_s"])
    return row


def _applies(spec, model) -> bool:
    """Wall claims need walls."""
    from drake_energy_ctrl.analysis.metrics.specs import MinWallDistance

    return bool(model.walls) or not isinstance(spec, MinWallDistance) and "body" not in type(spec).__name__.lower()


def measure(log, model, names) -> dict:
    """The named metrics (:data:`METRICS`) of one log; NaN where a metric cannot be measured."""
    from drake_energy_ctrl.analysis import metrics

    row = {}
    for name in names:
        if name not in METRICS:
            raise ConfigError(f"metrics: unknown metric {name!r} (known: {', '.join(METRICS)})")
        row[name] = float(_measure_one(metrics, log, model, name))
    return row


def _measure_one(metrics, log, model, name: str) -> float:
    t = np.asarray(log["time"], dtype=float)
    dt = float(np.median(np.diff(t))) if len(t) > 1 else 0.0
    if name == "min_wall_distance":
        return metrics.min_wall_distance(log, model).value if model.walls else np.nan
    if name == "min_body_distance":
        fn = getattr(metrics, "min_body_distance", None)
        return fn(log, model).value if fn is not None and model.walls else np.nan
    if name == "max_E_total":
        return float(np.max(log["E_total"]))
    if name == "max_E_ratio":
        return metrics.energy_bound(log, model).value
    if name == "reversals":
        if not model.walls:
            return np.nan
        return metrics.reversals(log, model, require_approach=False).value
    err = np.linalg.norm(np.asarray(log["ee_position"]) - np.asarray(log["ee_desired_position"]), axis=1)
    if name == "tracking_error":
        return float(np.sqrt(np.mean(err**2)))
    if name == "max_tracking_error":
        return float(np.max(err))
    if name == "return_time":
        return metrics.return_to_desired(log, model).value if model.walls else np.nan
    if name == "peak_torque":
        return float(np.max(np.abs(log["tau_commanded"])))
    if name == "saturation_time":
        return float(np.sum(np.asarray(log["saturated"]) > 0.5) * dt)
    raise AssertionError(name)
