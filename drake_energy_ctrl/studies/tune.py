"""``drake-energy-ctrl tune SPEC.yaml --out DIR``: the parameters with the least tracking error that stay safe.

The paper's drawback is that "all relevant constraint parameters have to be
tuned manually".  A tune spec names scenarios, seeds and the parameters with
their bounds (``low``/``high``, optionally ``log``) or a ``grid`` of allowed
values::

    scenarios: [scenario1_multi_wall.yaml]
    duration: 11.0
    seeds: [0, 1]
    q0_noise: 0.02                          # rad: each seed starts elsewhere
    parameters:
      - {path: wall_field.stiffness, low: 2.0, high: 40.0, log: true}
      - {path: wall_field.activation_distance, grid: [0.03, 0.04, 0.05, 0.06]}
    objective: tracking_error               # a metric of sweep_task.METRICS, mean over scenarios x seeds
    search: {samples: 12, seed: 0, refine_rounds: 4, step: 0.25}

A candidate is *feasible* when every safety claim (``sweep_task.safety_specs``:
no constrained point behind a wall, E_total <= 1.01 E_max, no joint past its
limit) holds in every scenario and seed, and no run failed.  The search: a
seeded random search (``samples`` points; a space of grids no larger than
that is enumerated), then a pattern search around the best feasible point
(each parameter one ``step`` up and down in the unit cube of its bounds, a
grid's one value; the step halves when nothing improves).  Every round is a
batch on the runner (:mod:`drake_energy_ctrl.studies.runner`), in ``DIR/rounds/NN/``.

Writes ``DIR/best_<scenario>.yaml`` (the scenario file with the best values),
``DIR/report.md`` and ``DIR/tune.json``: the best values against the
scenario files' own (Table I of the paper) with their metrics.
"""

import json
import math
import typing
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from drake_energy_ctrl.common.validation import ConfigError, within


@dataclass
class TuneParameter:
    """A parameter to tune: a path and either bounds (low, high, log) or a grid of values."""

    path: str = ""
    low: typing.Optional[float] = None
    high: typing.Optional[float] = None
    log: bool = False
    grid: typing.Optional[list[float]] = None

    def validate(self) -> None:
        from drake_energy_ctrl.studies.sweep_task import parse_path

        parse_path(self.path)
        if self.grid is not None:
            if self.low is not None or self.high is not None:
                raise ConfigError(f"path {self.path!r}: give a grid or low/high, not both")
            if not self.grid or not all(math.isfinite(v) for v in self.grid):
                raise ConfigError(f"grid: must list finite values, got {self.grid}")
            return
        if self.low is None or self.high is None:
            raise ConfigError(f"path {self.path!r}: needs low and high, or a grid")
        if not (math.isfinite(self.low) and math.isfinite(self.high) and self.low < self.high):
            raise ConfigError(f"low: needs finite low < high, got {self.low}, {self.high}")
        if self.log and self.low <= 0:
            raise ConfigError(f"low: must be > 0 with log: true, got {self.low}")

    def value(self, u: float) -> float:
        """The value at ``u`` in [0, 1]."""
        u = min(1.0, max(0.0, float(u)))
        if self.grid is not None:
            return float(sorted(self.grid)[int(round(u * (len(self.grid) - 1)))])
        if self.log:
            return float(math.exp(math.log(self.low) + u * (math.log(self.high) - math.log(self.low))))
        return float(self.low + u * (self.high - self.low))

    def unit(self, value: float) -> float:
        """``u`` in [0, 1] of a value (a grid value's index)."""
        if self.grid is not None:
            g = sorted(self.grid)
            return g.index(value) / (len(g) - 1) if len(g) > 1 else 0.0
        if self.log:
            return (math.log(value) - math.log(self.low)) / (math.log(self.high) - math.log(self.low))
        return (value - self.low) / (self.high - self.low)

    def step(self, step: float) -> float:
        """The step in ``u``: ``step``, at least one grid value."""
        if self.grid is not None and len(self.grid) > 1:
            return max(step, 1.0 / (len(self.grid) - 1))
        return step


@dataclass
class Search:
    """Random search then pattern search."""

    samples: int = 12
    seed: int = 0
    refine_rounds: int = 4
    # Initial pattern step, as a fraction of each parameter's range.
    step: float = 0.25

    def validate(self) -> None:
        for key in ("samples", "refine_rounds"):
            v = getattr(self, key)
            if v < (1 if key == "samples" else 0):
                raise ConfigError(f"{key}: must be >= {1 if key == 'samples' else 0}, got {v}")
        if not 0 < self.step <= 1:
            raise ConfigError(f"step: must be in (0, 1], got {self.step}")


@dataclass
class TuneSpec:
    name: str = "tune"
    description: str = ""
    # Scenario files (beside the spec, or shipped in diagrams/); every candidate runs on all of them.
    scenarios: list[str] = field(default_factory=list)
    duration: typing.Optional[float] = None
    seeds: list[int] = field(default_factory=lambda: [0])
    q0_noise: float = 0.0
    parameters: list[TuneParameter] = field(default_factory=list)
    objective: str = "tracking_error"
    search: Search = field(default_factory=Search)

    def validate(self) -> None:
        from drake_energy_ctrl.studies.sweep_task import METRICS

        if not self.scenarios:
            raise ConfigError("scenarios: must list at least one scenario file")
        if not self.parameters:
            raise ConfigError("parameters: must list at least one parameter")
        if self.duration is not None and not 0 < self.duration <= 3600:
            raise ConfigError(f"duration: must be > 0 and at most 3600 s, got {self.duration}")
        if not self.seeds or len(set(self.seeds)) != len(self.seeds):
            raise ConfigError(f"seeds: must list distinct seeds, got {self.seeds}")
        if not (math.isfinite(self.q0_noise) and 0 <= self.q0_noise <= 0.5):
            raise ConfigError(f"q0_noise: must be in [0, 0.5] rad, got {self.q0_noise}")
        if self.objective not in METRICS:
            raise ConfigError(f"objective: unknown metric {self.objective!r} (known: {', '.join(METRICS)})")
        paths = [p.path for p in self.parameters]
        for i, p in enumerate(self.parameters):
            with within(f"parameters[{i}]"):
                p.validate()
                if paths.index(p.path) != i:
                    raise ConfigError(f"path: {p.path!r} is tuned twice")
        with within("search"):
            self.search.validate()


class _Tuner:
    """The search state: every candidate evaluated, by its values."""

    def __init__(self, spec: TuneSpec, scenarios: list[tuple[str, str]], out: Path, engine, progress: bool):
        self.spec, self.scenarios, self.out, self.engine, self.progress = spec, scenarios, out, engine, progress
        self.evaluated: dict[tuple, dict] = {}
        self.round = 0
        self.executed = 0
        self.wall = 0.0

    def values(self, u) -> tuple:
        return tuple(p.value(x) for p, x in zip(self.spec.parameters, u))

    def evaluate(self, candidates: list[tuple], *, resume: bool) -> None:
        """Run the new candidates (values tuples) on every scenario and seed, as one batch."""
        from drake_energy_ctrl.studies.runner import run_tasks
        from drake_energy_ctrl.studies.sweep import TASK, make_tasks

        new = list(dict.fromkeys(c for c in candidates if c not in self.evaluated))
        if not new:
            return
        paths = [p.path for p in self.spec.parameters]
        points = [dict(zip(paths, c)) for c in new]
        metrics = sorted({self.spec.objective, "min_wall_distance", "max_E_ratio", "tracking_error"})
        tasks = []
        for k, (text, source) in enumerate(self.scenarios):
            tasks += make_tasks(
                text,
                source,
                points,
                self.spec.seeds,
                q0_noise=self.spec.q0_noise,
                duration=self.spec.duration,
                metrics=metrics,
                prefix=f"c{k}-",
            )
        for t in tasks:
            t["columns"]["scenario"] = Path(t["source"]).stem
        result = run_tasks(
            TASK,
            tasks,
            self.out / "rounds" / f"{self.round:02d}",
            engine=self.engine,
            resume=resume,
            progress=self.progress,
            label=f"runs (round {self.round})",
        )
        self.executed += result.executed
        self.wall += result.wall_time_s
        for i, c in enumerate(new):
            rows = [r for r in result.rows if r["key"].split("-")[1] == f"p{i:04d}"]
            self.evaluated[c] = score(rows, self.spec.objective, self.round)
        self.round += 1

    def best(self):
        feasible = [(v["objective"], n, c) for n, (c, v) in enumerate(self.evaluated.items()) if v["feasible"]]
        return min(feasible)[2] if feasible else None


def score(rows: list[dict], objective: str, round_: int = 0) -> dict:
    """A candidate's verdict over its runs: feasible (all safe, none failed) and the mean objective."""
    errors = [r["error"] for r in rows if r.get("error")]
    values = [r.get(objective) for r in rows if not r.get("error")]
    finite = [v for v in values if isinstance(v, (int, float)) and math.isfinite(v)]
    feasible = bool(rows) and not errors and all(r.get("safe") for r in rows) and len(finite) == len(rows)
    return {
        "feasible": feasible,
        "objective": float(np.mean(finite)) if finite else math.inf,
        "min_wall_distance": _min(r.get("min_wall_distance") for r in rows),
        "max_E_ratio": _max(r.get("max_E_ratio") for r in rows),
        "safety_failed": sorted({f for r in rows for f in str(r.get("safety_failed") or "").split(",") if f}),
        "errors": errors,
        "runs": len(rows),
        "round": round_,
    }


def _min(xs):
    xs = [x for x in xs if isinstance(x, (int, float)) and math.isfinite(x)]
    return min(xs) if xs else None


def _max(xs):
    xs = [x for x in xs if isinstance(x, (int, float)) and math.isfinite(x)]
    return max(xs) if xs else None


def _initial(spec: TuneSpec) -> list[tuple]:
    """The random search's points in the unit cube (every point when a grid space is no larger)."""
    params = spec.parameters
    if all(p.grid is not None for p in params):
        size = int(np.prod([len(p.grid) for p in params]))
        if size <= spec.search.samples:
            import itertools

            return [
                tuple(p.unit(v) for p, v in zip(params, combo))
                for combo in itertools.product(*[sorted(p.grid) for p in params])
            ]
    rng = np.random.default_rng(spec.search.seed)
    return [tuple(float(x) for x in rng.uniform(0.0, 1.0, len(params))) for _ in range(spec.search.samples)]


def tune(spec_path, out_dir, *, engine=None, resume: bool = False, progress: bool = True) -> dict:
    """Run a tune spec into ``out_dir``; return its result (also ``tune.json``)."""
    from drake_energy_ctrl.studies.runner import Engine
    from drake_energy_ctrl.studies.sweep import SpecError, check_point, load_spec, read_scenario_text

    spec_path = Path(spec_path)
    spec = load_spec(spec_path, TuneSpec)
    try:
        scenarios = [read_scenario_text(s, spec_path.parent, f"scenarios[{i}]") for i, s in enumerate(spec.scenarios)]
        for p in spec.parameters:
            for text, source in scenarios:
                check_point(text, source, {p.path: p.value(0.5)}, "parameters")
    except ConfigError as e:
        raise SpecError(f"{spec_path}: {e}") from None
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    tuner = _Tuner(spec, scenarios, out, engine or Engine(), progress)
    base = _base_values(spec, scenarios)
    tuner.evaluate([tuner.values(u) for u in _initial(spec)], resume=resume)
    step = spec.search.step
    for _ in range(spec.search.refine_rounds):
        best = tuner.best()
        if best is None:
            break
        u = [p.unit(v) for p, v in zip(spec.parameters, best)]
        around = []
        for j, p in enumerate(spec.parameters):
            for sign in (-1.0, 1.0):
                w = list(u)
                w[j] = min(1.0, max(0.0, w[j] + sign * p.step(step)))
                around.append(tuner.values(w))
        fresh = [c for c in dict.fromkeys(around) if c not in tuner.evaluated]
        if not fresh:
            if all(p.grid is not None for p in spec.parameters) or step < 1e-3:
                break
            step /= 2
            continue
        tuner.evaluate(fresh, resume=resume)
        if tuner.best() == best:
            step /= 2
    # The scenario files' own values (Table I), for the report.
    base_rows = _evaluate_base(spec, scenarios, out, tuner.engine, resume, progress)
    best = tuner.best()
    result = {
        "name": spec.name,
        "objective": spec.objective,
        "parameters": [p.path for p in spec.parameters],
        "scenarios": [s for _, s in scenarios],
        "seeds": spec.seeds,
        "base_values": base,
        "base": base_rows,
        "best_values": list(best) if best is not None else None,
        "best": tuner.evaluated.get(best) if best is not None else None,
        "candidates": [{"values": list(c), **v} for c, v in tuner.evaluated.items()],
        "runs_executed": tuner.executed,
        "wall_time_s": tuner.wall,
        "engine": tuner.engine.describe(),
        "best_files": [],
    }
    if best is not None:
        from drake_energy_ctrl.studies.sweep_task import apply_overrides

        point = dict(zip(result["parameters"], best))
        for text, source in scenarios:
            path = out / f"best_{Path(source).stem}.yaml"
            header = (
                f"# {Path(source).name} with the values found by `drake-energy-ctrl tune` ({spec.name}):\n"
                + "".join(f"#   {k}: {v:g}\n" for k, v in point.items())
            )
            path.write_text(header + apply_overrides(text, point))
            result["best_files"].append(str(path))
    (out / "tune.json").write_text(json.dumps(result, indent=2, default=_json) + "\n")
    write_report(result, out / "report.md")
    return result


def _json(x):
    if isinstance(x, float) and not math.isfinite(x):
        return None
    return str(x)


def _base_values(spec: TuneSpec, scenarios) -> list:
    """Each parameter's value in the first scenario file (its default: Table I of the paper)."""
    from drake_energy_ctrl.studies.sweep_task import build_scenario, parse_path

    scenario = build_scenario({"scenario": scenarios[0][0], "source": scenarios[0][1]})
    out = []
    for p in spec.parameters:
        node = scenario
        for step in parse_path(p.path):
            node = node[step] if isinstance(step, int) else getattr(node, step)
        out.append(float(node))
    return out


def _evaluate_base(spec, scenarios, out, engine, resume, progress) -> dict:
    from drake_energy_ctrl.studies.runner import run_tasks
    from drake_energy_ctrl.studies.sweep import TASK, make_tasks

    metrics = sorted({spec.objective, "min_wall_distance", "max_E_ratio", "tracking_error"})
    tasks = []
    for k, (text, source) in enumerate(scenarios):
        tasks += make_tasks(
            text,
            source,
            [{}],
            spec.seeds,
            q0_noise=spec.q0_noise,
            duration=spec.duration,
            metrics=metrics,
            prefix=f"c{k}-",
        )
    result = run_tasks(
        TASK,
        tasks,
        out / "rounds" / "base",
        engine=engine,
        resume=resume,
        progress=progress,
        label="runs (scenario files' values)",
    )
    return score(result.rows, spec.objective, -1)


def write_report(result: dict, path: Path) -> None:
    """``report.md``: the best values against the scenario files' (Table I) and their metrics."""
    best, base = result["best"], result["base"]
    lines = [
        f"# Tuning {result['name']}",
        "",
        f"Objective: mean `{result['objective']}` over {len(result['scenarios'])} scenario(s) x "
        f"{len(result['seeds'])} seed(s), subject to every safety claim holding in every run "
        f"(no constrained point behind a wall, E_total <= 1.01 E_max, no joint past its limit). "
        f"{len(result['candidates'])} candidates, {result['runs_executed']} runs, "
        f"{result['wall_time_s']:.0f} s on {result['engine']}.",
        "",
    ]
    if best is None:
        lines += ["**No candidate was feasible**: every one broke a safety claim in some run.", ""]
    lines += ["| parameter | scenario file (Table I) | tuned |", "|---|---|---|"]
    for k, name in enumerate(result["parameters"]):
        tuned = f"{result['best_values'][k]:.4g}" if best is not None else "-"
        lines.append(f"| `{name}` | {result['base_values'][k]:.4g} | {tuned} |")
    lines += ["", "| | scenario file (Table I) | tuned |", "|---|---|---|"]
    for key, label, fmt in (
        (
            "objective",
            result["objective"],
            lambda v: (
                f"{1e3 * v:.2f} mm"
                if "tracking" in result["objective"] or "distance" in result["objective"]
                else f"{v:.4g}"
            ),
        ),
        ("min_wall_distance", "min wall distance", lambda v: f"{1e3 * v:.1f} mm"),
        ("max_E_ratio", "max E_total / E_max", lambda v: f"{v:.3f}"),
        ("feasible", "every safety claim held", str),
    ):
        cells = []
        for r in (base, best):
            v = None if r is None else r.get(key)
            cells.append("-" if v is None or (isinstance(v, float) and not math.isfinite(v)) else fmt(v))
        lines.append(f"| {label} | {cells[0]} | {cells[1]} |")
    if base and base["safety_failed"]:
        lines.append(f"\nWith the scenario files' values these claims failed: {', '.join(base['safety_failed'])}.")
    lines += [
        "",
        "## Candidates (best first)",
        "",
        "| " + " | ".join(f"`{p}`" for p in result["parameters"]) + " | objective | feasible | round |",
        "|" + "---|" * (len(result["parameters"]) + 3),
    ]
    ranked = sorted(result["candidates"], key=lambda c: (not c["feasible"], c["objective"]))
    for c in ranked:
        lines.append(
            "| "
            + " | ".join(f"{v:.4g}" for v in c["values"])
            + f" | {c['objective']:.5g} | {c['feasible']} | {c['round']} |"
        )
    if result["best_files"]:
        lines += ["", "Best scenario files: " + ", ".join(f"`{Path(f).name}`" for f in result["best_files"])]
    path.write_text("\n".join(lines) + "\n")
