"""``report.md`` of ``drake-energy-ctrl reproduce``: the paper's statements beside what the runs measured.

:func:`write_report` writes the report from the data :func:`reproduce` collects
(the same data as ``report.json``, ``drake_energy_ctrl/studies/reproduce.py``):
for every claim of every scenario the paper's statement
(:data:`PAPER_STATEMENTS`, quoted with its section of the paper), the bound,
and the measured value and verdict of every plant and controller; where the
physics disagreed with the paper (:func:`disagreements`); the claims a run did
not exercise (:func:`unexercised`); the energy table, the peaks of
``E_total = T + lambda U`` (eq. 10) and of ``E_fields``, which adds what the wall
and joint-limit fields store (:func:`energy_table`); the measured edge
(``drake_energy_ctrl/studies/edge.py``); links to each run's figures.
:func:`fmt_value` and :func:`fmt_bound` format a value and a bound as the
report shows them (``studies/controller_periods.py`` uses them too).
"""

from __future__ import annotations

import math
from pathlib import Path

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
