"""``drake-energy-ctrl sweep SPEC.yaml --out DIR``: one scenario, many parameter values, one table.

A sweep spec (YAML, read with pydrake's ``yaml_load_typed`` like a scenario;
``diagrams/sweeps/wall_field.yaml`` is the example) names a base scenario, the
parameters to vary, the seeds and the metrics to record::

    scenario: scenario1_multi_wall.yaml     # beside the spec, or a shipped scenario
    duration: 9.0                           # s, optional cut of every run
    parameters:
      - {path: wall_field.stiffness, grid: [5, 10, 20]}
      - {path: wall_field.activation_distance, range: {low: 0.03, high: 0.07, num: 3}}
      - {path: controller.E_max, random: {low: 1.0, high: 3.0, count: 4}}
    seeds: [0]                              # replicates; with q0_noise the start pose moves per seed
    q0_noise: 0.0                           # rad
    sample_seed: 0                          # seeds the random samples
    metrics: [min_wall_distance, max_E_total, tracking_error]   # default: all (sweep_task.METRICS)

Every parameter gives a list of values (a grid, a linear or logarithmic range,
or seeded uniform samples); the sweep runs the Cartesian product of the lists
times the seeds, one task each (:mod:`drake_energy_ctrl.studies.sweep_task`) on the
runner (:mod:`drake_energy_ctrl.studies.runner`), and writes into DIR the table
(``table.parquet`` or ``table.csv``; ``rows.jsonl`` as it goes), ``sweep.png``
(each metric against each parameter), ``pareto.png`` (tracking error against
the safety margin, the minimum wall distance, with the Pareto front) and
``summary.md``.
"""

import itertools
import json
import math
import typing
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from drake_energy_ctrl.common.validation import ConfigError, within

TASK = "drake_energy_ctrl.studies.sweep_task:run_task"


class SpecError(ConfigError):
    """A sweep or tune spec is wrong; the message names the file and the field."""


@dataclass
class Range:
    """``num`` values from ``low`` to ``high`` (ends included), evenly or, with ``log``, geometrically spaced."""

    low: float = 0.0
    high: float = 1.0
    num: int = 3
    log: bool = False


@dataclass
class Samples:
    """``count`` seeded uniform samples in [low, high] (of log(value) with ``log``)."""

    low: float = 0.0
    high: float = 1.0
    count: int = 4
    log: bool = False


@dataclass
class Parameter:
    """One scenario field to vary: its path and exactly one of grid, range, random."""

    # A field of the scenario file: wall_field.stiffness, walls[0].activation_distance, controller.E_max.
    path: str = ""
    grid: typing.Optional[list[float]] = None
    range: typing.Optional[Range] = None
    random: typing.Optional[Samples] = None

    def validate(self) -> None:
        from drake_energy_ctrl.studies.sweep_task import parse_path

        parse_path(self.path)
        given = [k for k in ("grid", "range", "random") if getattr(self, k) is not None]
        if len(given) != 1:
            raise ConfigError(f"path {self.path!r}: give exactly one of grid, range, random, got {given or 'none'}")
        if self.grid is not None and not self.grid:
            raise ConfigError("grid: must list at least one value")
        for key in ("range", "random"):
            r = getattr(self, key)
            if r is None:
                continue
            n = r.num if key == "range" else r.count
            if int(n) != n or n < 1:
                raise ConfigError(f"{key}.{'num' if key == 'range' else 'count'}: must be an integer >= 1, got {n}")
            if not (math.isfinite(r.low) and math.isfinite(r.high) and r.low <= r.high):
                raise ConfigError(f"{key}: needs finite low <= high, got {r.low}, {r.high}")
            if r.log and r.low <= 0:
                raise ConfigError(f"{key}.low: must be > 0 for a logarithmic spacing, got {r.low}")

    def values(self, rng: np.random.Generator) -> list[float]:
        if self.grid is not None:
            return [float(v) for v in self.grid]
        if self.range is not None:
            r = self.range
            v = np.geomspace(r.low, r.high, r.num) if r.log else np.linspace(r.low, r.high, r.num)
            return [float(x) for x in v]
        r = self.random
        if r.log:
            return [float(x) for x in np.exp(rng.uniform(np.log(r.low), np.log(r.high), r.count))]
        return [float(x) for x in rng.uniform(r.low, r.high, r.count)]


@dataclass
class SweepSpec:
    """A sweep: base scenario, parameters, seeds, metrics."""

    name: str = "sweep"
    description: str = ""
    # Scenario file: relative to the spec's folder, else a scenario shipped in diagrams/.
    scenario: str = ""
    # Cut every run at this many seconds (default: the scenario's duration).
    duration: typing.Optional[float] = None
    parameters: list[Parameter] = field(default_factory=list)
    seeds: list[int] = field(default_factory=lambda: [0])
    # Start-pose offset per seed, rad (uniform in [-q0_noise, q0_noise] per joint; 0: replicates).
    q0_noise: float = 0.0
    # Seed of the random samples of the parameters.
    sample_seed: int = 0
    # Metrics to record (drake_energy_ctrl.studies.sweep_task.METRICS); empty: all this version measures.
    metrics: list[str] = field(default_factory=list)
    # Keep each run's log (log.npz, metrics.json) in DIR/runs/<key>/.
    keep_logs: bool = False

    def validate(self) -> None:
        from drake_energy_ctrl.studies.sweep_task import METRICS, body_metric_available

        if not self.scenario:
            raise ConfigError("scenario: must name a scenario file")
        if self.duration is not None and not 0 < self.duration <= 3600:
            raise ConfigError(f"duration: must be > 0 and at most 3600 s, got {self.duration}")
        paths = [p.path for p in self.parameters]
        for i, p in enumerate(self.parameters):
            with within(f"parameters[{i}]"):
                p.validate()
                if paths.index(p.path) != i:
                    raise ConfigError(f"path: {p.path!r} is varied twice")
        if not self.seeds:
            raise ConfigError("seeds: must list at least one seed")
        if len(set(self.seeds)) != len(self.seeds):
            raise ConfigError(f"seeds: must not repeat, got {self.seeds}")
        if not (math.isfinite(self.q0_noise) and 0 <= self.q0_noise <= 0.5):
            raise ConfigError(f"q0_noise: must be in [0, 0.5] rad, got {self.q0_noise}")
        for i, m in enumerate(self.metrics):
            if m not in METRICS:
                raise ConfigError(f"metrics[{i}]: unknown metric {m!r} (known: {', '.join(METRICS)})")
            if m == "min_body_distance" and not body_metric_available():
                raise ConfigError(
                    f"metrics[{i}]: min_body_distance needs the body-distance metric, which this version does not have"
                )


def load_spec(path, schema=SweepSpec):
    """Read and check a spec file; ``SpecError`` naming the file and the field."""
    from pydrake.common.yaml import yaml_load

    from drake_energy_ctrl.config.loading import load_typed

    path = Path(path)
    if not path.is_file():
        raise SpecError(f"{path}: no such spec file")
    try:
        raw = yaml_load(data=path.read_text(encoding="utf-8")) or {}
        if not isinstance(raw, dict):
            raise ConfigError(f"must be a mapping of fields, got {raw!r}")
        spec = load_typed(schema, raw)
        spec.validate()
    except ConfigError as e:
        raise SpecError(f"{path}: {e}") from None
    except Exception as e:  # the YAML parser's own message, first line
        first = str(e).strip().splitlines()[0] if str(e).strip() else type(e).__name__
        raise SpecError(f"{path}: not a valid spec: {first}") from None
    return spec


def scenario_path(name: str, spec_dir: Path) -> Path:
    """A scenario named by a spec: beside the spec, then as given, then shipped with the package."""
    from drake_energy_ctrl.studies.reproduce import scenario_file

    for candidate in (spec_dir / name, Path(name), scenario_file(Path(name).name)):
        if candidate.is_file():
            return candidate
    raise ConfigError(f"no scenario file {name!r} beside the spec or among the shipped scenarios")


def read_scenario_text(name: str, spec_dir: Path, where: str = "scenario") -> tuple[str, str]:
    """(YAML text, source) of a scenario a spec names; the scenario is checked here (``ConfigError``)."""
    from drake_energy_ctrl.config import load_scenario

    try:
        path = scenario_path(name, spec_dir)
        load_scenario(path)
    except ConfigError as e:
        raise ConfigError(f"{where}: {e}") from None
    return path.read_text(encoding="utf-8"), str(path)


def points(spec: SweepSpec) -> list[dict]:
    """The parameter points of the sweep: the Cartesian product of every parameter's values."""
    rng = np.random.default_rng(spec.sample_seed)
    lists = [p.values(rng) for p in spec.parameters]
    return [dict(zip([p.path for p in spec.parameters], combo)) for combo in itertools.product(*lists)]


def make_tasks(
    text: str,
    source: str,
    overrides: list[dict],
    seeds,
    *,
    q0_noise=0.0,
    duration=None,
    metrics=None,
    log_root: Path | None = None,
    prefix: str = "",
) -> list[dict]:
    """One task per (point, seed), keys stable across runs of the same spec (for ``--resume``)."""
    tasks = []
    for i, point in enumerate(overrides):
        for seed in seeds:
            key = f"{prefix}p{i:04d}-s{int(seed)}"
            tasks.append(
                {
                    "key": key,
                    "scenario": text,
                    "source": source,
                    "overrides": dict(point),
                    "seed": int(seed),
                    "q0_noise": float(q0_noise),
                    "duration": duration,
                    "metrics": list(metrics or []),
                    "log_dir": str(log_root / key) if log_root is not None else None,
                    "columns": {**{k: float(v) for k, v in point.items()}, "seed": int(seed)},
                }
            )
    return tasks


def check_point(text: str, source: str, point: dict, where: str) -> None:
    """Does the scenario read with this point's values?  ``ConfigError`` naming the field otherwise."""
    from drake_energy_ctrl.studies.sweep_task import build_scenario

    try:
        build_scenario({"scenario": text, "source": source, "overrides": point})
    except ConfigError as e:
        raise ConfigError(f"{where}: {e}") from None


def run_sweep(spec_path, out_dir, *, engine=None, resume: bool = False, progress: bool = True) -> dict:
    """Run a sweep spec into ``out_dir``; return its summary (also ``summary.json``)."""
    from drake_energy_ctrl.studies.runner import Engine, run_tasks
    from drake_energy_ctrl.studies.sweep_task import default_metrics

    spec_path = Path(spec_path)
    spec = load_spec(spec_path)
    try:
        text, source = read_scenario_text(spec.scenario, spec_path.parent)
        pts = points(spec)
        check_point(text, source, pts[0], "parameters")
    except ConfigError as e:
        raise SpecError(f"{spec_path}: {e}") from None
    out = Path(out_dir)
    metrics = spec.metrics or default_metrics()
    tasks = make_tasks(
        text,
        source,
        pts,
        spec.seeds,
        q0_noise=spec.q0_noise,
        duration=spec.duration,
        metrics=metrics,
        log_root=out / "runs" if spec.keep_logs else None,
    )
    result = run_tasks(TASK, tasks, out, engine=engine or Engine(), resume=resume, progress=progress, label="runs")
    params = [p.path for p in spec.parameters]
    figures = plot_sweep(result.rows, params, metrics, out)
    summary = {
        "name": spec.name,
        "scenario": source,
        "parameters": params,
        "metrics": metrics,
        "tasks": len(tasks),
        "executed": result.executed,
        "resumed": result.resumed,
        "failed": result.failed,
        "wall_time_s": result.wall_time_s,
        "rate_runs_per_s": result.rate,
        "engine": result.engine,
        "table": str(result.table),
        "figures": [str(f) for f in figures],
    }
    (out / "summary.json").write_text(json.dumps(summary, indent=2, default=str) + "\n")
    write_summary_md(summary, result.rows, out / "summary.md")
    return {**summary, "rows": result.rows}


# ----------------------------------------------------------------------------
# Figures and the summary


def pareto_front(rows: list[dict], cost: str = "tracking_error", margin: str = "min_wall_distance") -> list[dict]:
    """The rows no other row beats on both: lower ``cost`` and higher ``margin`` (ties kept)."""
    ok = [r for r in rows if r.get("error") is None and _finite(r.get(cost)) and _finite(r.get(margin))]
    front = []
    for r in ok:
        beaten = any(
            o[cost] <= r[cost] and o[margin] >= r[margin] and (o[cost] < r[cost] or o[margin] > r[margin]) for o in ok
        )
        if not beaten:
            front.append(r)
    return sorted(front, key=lambda r: r[cost])


def _finite(x) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x)


def plot_sweep(rows: list[dict], params: list[str], metrics: list[str], out: Path) -> list[Path]:
    """``sweep.png`` (each metric against each parameter) and ``pareto.png``."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    from drake_energy_ctrl.studies.sweep_task import METRICS

    ok = [r for r in rows if r.get("error") is None]
    written = []
    if params and metrics and ok:
        fig = Figure(figsize=(3.2 * len(params) + 0.8, 2.2 * len(metrics) + 0.6), constrained_layout=True)
        axes = fig.subplots(len(metrics), len(params), squeeze=False)
        for j, p in enumerate(params):
            others = [q for q in params if q != p]
            groups = sorted({tuple(r[q] for q in others) for r in ok})
            for i, m in enumerate(metrics):
                ax = axes[i][j]
                for g in groups:
                    sel = sorted((r for r in ok if tuple(r[q] for q in others) == g), key=lambda r: r[p])
                    label = ", ".join(f"{q.split('.')[-1]}={v:g}" for q, v in zip(others, g)) or None
                    ax.plot([r[p] for r in sel], [_nan(r.get(m)) for r in sel], "o-", ms=3, lw=1, label=label)
                if m in ("min_wall_distance", "min_body_distance"):
                    ax.axhline(0.0, color="tab:red", lw=0.8, ls="--")
                ax.set_ylabel(f"{m} [{METRICS[m][0]}]", fontsize=8)
                ax.tick_params(labelsize=7)
                if i == len(metrics) - 1:
                    ax.set_xlabel(p, fontsize=8)
            if len(groups) > 1:
                axes[0][j].legend(fontsize=6)
        fig.suptitle(f"sweep: {len(ok)} runs", fontsize=10)
        FigureCanvasAgg(fig)
        fig.savefig(out / "sweep.png", dpi=90)
        written.append(out / "sweep.png")
    cost, margin = "tracking_error", "min_wall_distance"
    pts = [r for r in ok if _finite(r.get(cost)) and _finite(r.get(margin))]
    if pts:
        fig = Figure(figsize=(5.5, 4.2), constrained_layout=True)
        ax = fig.subplots()
        ax.scatter([1e3 * r[margin] for r in pts], [1e3 * r[cost] for r in pts], s=14, color="tab:gray", label="runs")
        front = pareto_front(pts, cost, margin)
        ax.plot(
            [1e3 * r[margin] for r in front],
            [1e3 * r[cost] for r in front],
            "o-",
            color="tab:blue",
            label="Pareto front",
        )
        for r in front:
            ax.annotate(
                ", ".join(f"{p.split('.')[-1]}={r[p]:g}" for p in params),
                (1e3 * r[margin], 1e3 * r[cost]),
                fontsize=6,
                xytext=(3, 3),
                textcoords="offset points",
            )
        ax.margins(x=0.3, y=0.08)
        ax.set_xlabel("safety margin: min wall distance [mm]")
        ax.set_ylabel("tracking error (RMS) [mm]")
        ax.legend(fontsize=7)
        FigureCanvasAgg(fig)
        fig.savefig(out / "pareto.png", dpi=90)
        written.append(out / "pareto.png")
    return written


def _nan(x):
    return x if _finite(x) else float("nan")


def write_summary_md(summary: dict, rows: list[dict], path: Path) -> None:
    params, metrics = summary["parameters"], summary["metrics"]
    lines = [
        f"# Sweep {summary['name']}",
        "",
        f"{summary['tasks']} runs of `{summary['scenario']}` ({summary['executed']} run now, "
        f"{summary['resumed']} resumed, {summary['failed']} failed) on {summary['engine']} in "
        f"{summary['wall_time_s']:.1f} s.",
        "",
        "| " + " | ".join(params + ["seed"] + metrics + ["safe", "error"]) + " |",
        "|" + "---|" * (len(params) + len(metrics) + 3),
    ]
    for r in rows:
        cells = [f"{r.get(p):g}" if _finite(r.get(p)) else str(r.get(p)) for p in params + ["seed"]]
        cells += [f"{r.get(m):.4g}" if _finite(r.get(m)) else "-" for m in metrics]
        cells += [str(r.get("safe", "-")), (r.get("error") or "").replace("|", "/")]
        lines.append("| " + " | ".join(cells) + " |")
    path.write_text("\n".join(lines) + "\n")
