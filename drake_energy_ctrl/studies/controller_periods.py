"""Slower robots: the paper's four scenarios with the controller as a zero-order hold of 1, 2, 5 and 10 ms.

FRI allows send periods above 1 ms, and a loaded PC may fall back to one.
:func:`run_study` runs each shipped scenario file of ``reproduce.SCENARIOS``
(``diagrams/``, published joint friction, walls on the links' bodies, as the files
say) with ``robot.controller_period`` set to each period of :data:`PERIODS`: the
plant steps at 1 ms and the station holds each command for the period
(``command_hold.py``).  The runs go through the project's runner
(``runner.run_tasks``, serial or on Dask, as the sweeps do), one task per
(scenario, period), the override applied as a sweep applies it
(``sweep_task.build_scenario``), so the period is checked like a value in the
file.  Every row holds the scenario's own claims (value, bound, verdict) and a
few figures that say how the loop behaves (peak and tick-to-tick step of the
held command, drive clipping, controller saturation).

:func:`claim_table` writes the result as markdown: one row per claim, one column
per period, each cell the claim's figure and PASS or FAIL, and for each scenario
what breaks first (the shortest period at which a claim that held at 1 ms
fails).  ``scripts/controller_periods.py`` is the command line.
"""

from __future__ import annotations

import json
import math
import time
from pathlib import Path

import numpy as np

#: The controller periods of the study, s.
PERIODS = (0.001, 0.002, 0.005, 0.010)

#: The log signals a run keeps with ``signals_dir`` (``logs`` module table).
SIGNALS = (
    "time",
    "q",
    "v",
    "tau_held",
    "tau_commanded",
    "E_total",
    "lambda",
    "beta",
    "beta_printed",
    "beta_max",
    "P_excess",
    "wall_distance",
    "sigma",
    "joint_limit_distance",
    "torque_clipped",
    "body_distance",
    "wall_names",
    "link_names",
)

#: The override that sets the period (a path of the scenario file, ``sweep_task.set_path``).
PERIOD_FIELD = "robot.controller_period"
#: The override that chooses eq. (15) as printed or bounded (``terms/damping_injector.py``).
DAMPING_FIELD = "controller.damping_injection"
#: A tick-to-tick change of the held command counts towards chatter above this size, N m.
CHATTER_STEP = 1.0


def tasks(
    periods=PERIODS,
    scenarios=None,
    duration: float | None = None,
    signals_dir=None,
    damping_injection: str | None = None,
) -> list[dict]:
    """One runner task per (scenario key of ``reproduce.SCENARIOS``, period); plain data.

    ``signals_dir``: each run keeps the log signals of :data:`SIGNALS` there (``<key>.npz``).
    ``damping_injection``: ``printed`` or ``bounded`` for every run (None: as the files say).
    """
    from drake_energy_ctrl.studies.reproduce import SCENARIOS, scenario_file

    out = []
    for spec in SCENARIOS:
        if scenarios is not None and spec.key not in scenarios:
            continue
        text = scenario_file(spec.file).read_text(encoding="utf-8")
        for period in periods:
            out.append(
                {
                    "key": f"s{spec.key}_{1000 * period:g}ms",
                    "scenario": text,
                    "source": spec.file,
                    "overrides": {
                        PERIOD_FIELD: float(period),
                        **({} if damping_injection is None else {DAMPING_FIELD: damping_injection}),
                    },
                    "duration": duration,
                    "signals_dir": None if signals_dir is None else str(signals_dir),
                    "columns": {"scenario_key": spec.key, "scenario_title": spec.title, "period_s": float(period)},
                }
            )
    return out


def run_period(task: dict) -> dict:
    """One task (see :func:`tasks`): run the scenario behind the hold; its claims and loop figures."""
    from drake_energy_ctrl.studies.run import run_scenario
    from drake_energy_ctrl.studies.sweep_task import build_scenario

    scenario = build_scenario(task)
    duration = scenario.duration if task.get("duration") is None else min(float(task["duration"]), scenario.duration)
    log, claims, info = run_scenario(scenario, None, duration=duration, progress=False, plots=False)
    if task.get("signals_dir"):  # the signals the table's figures come from, for a closer look
        folder = Path(task["signals_dir"])
        folder.mkdir(parents=True, exist_ok=True)
        np.savez_compressed(folder / f"{task['key']}.npz", **{k: np.asarray(log[k]) for k in SIGNALS if k in log})
    return {
        "scenario": scenario.name,
        "claims": [{**c.to_dict(), "relation": c.relation} for c in claims],
        "loop": loop_figures(log, scenario.robot.controller_steps),
        "run": {
            k: info[k]
            for k in (
                "status",
                "failure",
                "simulated_time_s",
                "wall_time_s",
                "min_wall_distance_m",
                "min_body_distance_m",
                "max_E_total_J",
                "controller_saturated_samples",
                "drive_clipped_samples",
                "fault_samples",
            )
        },
    }


def loop_figures(log, steps: int) -> dict:
    """How the sampled loop behaves: the held command's peak and its largest step from one tick to the next (N m),
    its chatter (:func:`chatter`), the largest beta, the energy the bounded damping injection let above P_max (J),
    the time the drives clipped and the controller saturated (s)."""
    from drake_energy_ctrl.control.terms.damping_injector import power_excess_energy

    t = np.asarray(log["time"], dtype=float)
    dt = float(np.median(np.diff(t))) if len(t) > 1 else 0.0
    held = np.asarray(log["tau_held"] if "tau_held" in log else log["tau_commanded"], dtype=float)
    at_ticks = held[::steps]
    step = np.abs(np.diff(at_ticks, axis=0)).max() if len(at_ticks) > 1 else 0.0
    amplitude, ticks = chatter(at_ticks)
    return {
        "peak_torque_Nm": float(np.abs(held).max()) if held.size else math.nan,
        "max_tick_step_Nm": float(step),
        "chatter_Nm": amplitude,
        "chatter_ticks": ticks,
        "max_beta": float(np.max(log["beta"])) if "beta" in log and len(log["beta"]) else math.nan,
        "power_excess_J": power_excess_energy(t, log["P_excess"]) if "P_excess" in log else 0.0,
        "drive_clipped_s": float(np.sum(np.asarray(log["torque_clipped"]) > 0.5) * dt),
        "saturated_s": float(np.sum(np.asarray(log["saturated"]) > 0.5) * dt),
    }


def chatter(at_ticks, threshold: float = CHATTER_STEP) -> tuple[float, int]:
    """The held command's chatter: (largest alternating step, N m; ticks in alternation).

    On each joint, two successive tick-to-tick changes of opposite sign, both above ``threshold``,
    are one alternation; its size is the smaller of the two.  A smooth motion (its changes keep
    their sign from tick to tick) has none.
    """
    d = np.diff(np.asarray(at_ticks, dtype=float), axis=0)
    if len(d) < 2:
        return 0.0, 0
    a, b = d[:-1], d[1:]
    alternating = (a * b < 0) & (np.abs(a) > threshold) & (np.abs(b) > threshold)
    if not alternating.any():
        return 0.0, 0
    size = np.minimum(np.abs(a), np.abs(b))[alternating]
    return float(size.max()), int(np.any(alternating, axis=1).sum())


def run_study(
    out_dir,
    *,
    periods=PERIODS,
    scenarios=None,
    duration: float | None = None,
    workers: int = 0,
    progress: bool = True,
    keep_signals: bool = False,
    damping_injection: str | None = None,
) -> dict:
    """Run every task on the runner (``workers`` 0: serial); write ``report.md`` and ``report.json`` into ``out_dir``
    (``keep_signals``: and each run's main signals into ``out_dir/signals/``)."""
    from drake_energy_ctrl.studies.runner import Engine, run_tasks

    out = Path(out_dir)
    start = time.perf_counter()
    signals = out / "signals" if keep_signals else None
    summary = run_tasks(
        f"{__name__}:run_period",
        tasks(periods, scenarios, duration, signals, damping_injection),
        out,
        engine=Engine(workers=workers),
        progress=progress,
        label="runs",
    )
    failed = [r for r in summary.rows if r["error"] is not None]
    if failed:
        raise RuntimeError(
            f"run {failed[0]['key']}: {failed[0]['error']} ({len(failed)} of {len(summary.rows)} failed)"
        )
    data = {
        "periods_s": list(periods),
        "rows": summary.rows,
        "engine": summary.engine,
        "damping_injection": damping_injection or "as the files say",
        "wall_time_s": time.perf_counter() - start,
    }
    (out / "report.json").write_text(json.dumps(data, indent=1, default=_plain) + "\n", encoding="utf-8")
    (out / "report.md").write_text("\n".join(claim_table(data)) + "\n", encoding="utf-8")
    return data


def _plain(x):
    if isinstance(x, (np.generic,)):
        return x.item()
    raise TypeError(f"not JSON serialisable: {type(x).__name__}")


def _cell(claim: dict | None) -> str:
    from drake_energy_ctrl.studies.reproduce import fmt_value

    if claim is None:
        return "-"
    verdict = "PASS" if claim["passed"] else "**FAIL**"
    return f"{verdict} {fmt_value(claim['value'], claim['unit'])}"


def breaks_first(rows: list[dict], periods) -> dict:
    """Per scenario key: (period, [claim names]) of the shortest period at which a claim that held at the
    shortest period fails; None where every such claim holds at every period."""
    out = {}
    for key in sorted({r["scenario_key"] for r in rows}):
        by_period = {r["period_s"]: {c["name"]: c for c in r["claims"]} for r in rows if r["scenario_key"] == key}
        base = by_period.get(min(periods), {})
        held = [n for n, c in base.items() if c["passed"]]
        out[key] = None
        for p in sorted(periods):
            broken = [n for n in held if n in by_period.get(p, {}) and not by_period[p][n]["passed"]]
            if broken:
                out[key] = (p, broken)
                break
    return out


def claim_table(data: dict) -> list[str]:
    """The study as markdown lines: a claims x periods table per scenario, loop figures, what breaks first."""
    from drake_energy_ctrl.studies.reproduce import fmt_bound

    periods = sorted(data["periods_s"])
    rows = data["rows"]
    head = "| scenario | claim | bound | " + " | ".join(f"{1000 * p:g} ms" for p in periods) + " |"
    lines = [head, "|" + "---|" * (3 + len(periods))]
    first = breaks_first(rows, periods)
    keys = sorted({r["scenario_key"] for r in rows})
    for key in keys:
        by_period = {r["period_s"]: r for r in rows if r["scenario_key"] == key}
        names = []
        for r in by_period.values():
            names += [c["name"] for c in r["claims"] if c["name"] not in names]
        for name in names:
            cells, bound = [], "reported"
            for p in periods:
                claim = next((c for c in by_period[p]["claims"] if c["name"] == name), None) if p in by_period else None
                cells.append(_cell(claim))
                if claim is not None:
                    bound = fmt_bound(claim)
            lines.append(f"| {key} | {name} | {bound} | " + " | ".join(cells) + " |")
        for label, fig, unit in (
            ("peak held torque", "peak_torque_Nm", "N m"),
            ("largest step between ticks", "max_tick_step_Nm", "N m"),
            ("chatter (largest alternating step)", "chatter_Nm", "N m"),
            ("largest beta", "max_beta", ""),
            ("energy above P_max", "power_excess_J", "J"),
            ("drives clipped", "drive_clipped_s", "s"),
        ):
            cells = [
                f"{by_period[p]['loop'].get(fig, math.nan):.3g} {unit}".rstrip() if p in by_period else "-"
                for p in periods
            ]
            lines.append(f"| {key} | *{label}* | - | " + " | ".join(cells) + " |")
    lines.append("")
    for key in keys:
        title = next(r["scenario_title"] for r in rows if r["scenario_key"] == key)
        broken = first[key]
        if broken is None:
            lines.append(
                f"- Scenario {key} ({title}): every claim that holds at {1000 * periods[0]:g} ms holds "
                f"at every period up to {1000 * periods[-1]:g} ms."
            )
        else:
            p, names = broken
            lines.append(f"- Scenario {key} ({title}): first to break at {1000 * p:g} ms: {', '.join(names)}.")
    wall = data.get("wall_time_s")
    if wall is not None:
        lines.append("")
        lines.append(f"{len(rows)} runs in {wall / 60:.1f} min wall time ({data.get('engine', '')}).")
    return lines
