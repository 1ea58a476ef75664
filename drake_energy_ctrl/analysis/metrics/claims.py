"""Claims from a scenario file: the claim kinds, checking a specification, measuring it, writing the verdicts.

A scenario lists the claims it checks as tagged entries, one dataclass per
kind (``config.claims``)::

    claims:
      - !MinWallDistance {links: [iiwa_link_7], walls: [C1, C2]}
      - !EnergyBound {slack: 0.01}

Code may also pass mappings with a ``kind`` (``{"kind": "energy_bound",
"slack": 0.01}``).  Claim kinds (tag, then snake-case kind), each with its
parameters (every one optional; ``name`` overrides the default name shown first)::

    ``!MinWallDistance`` ``min_wall_distance`` (min_wall_distance) links, walls:
        min signed distance > 0 m.
    ``!MinBodyDistance`` ``min_body_distance`` (min_body_distance) links, walls: min signed
        distance of each link's collision geometry to each wall > 0 m, from ``q`` (``metrics.body``).
    ``!EnergyBound`` ``energy_bound`` (energy_bound) slack=0.01: max E_total / E_max <= 1 + slack.
    ``!Reversals`` ``reversals`` (reversals_walls / reversals_joints) links, walls | joints,
        h (1 mm / 0.01 rad), max_per_approach=2, still_window=0.5 s,
        use_desired_mask=True, require_approach=True.
    ``!ReturnToDesired`` ``return_to_desired`` (return_time) tol=0.005 m, bound=5 s,
        release_time, walls, min_hold=0.5 s.
    ``!TrackingOffset`` ``tracking_offset`` (tracking_offset) walls, max_tangential
        (m, None = reported).
    ``!SigmaRises`` ``sigma_rises`` (sigma_rises) links, walls, rel_tol=1e-6, require_entry=True.
    ``!JointLimits`` ``joint_limits`` (joint_limits) joints, touch_tol=1e-3 rad: margin >= 0,
        no hard stop.
    ``!SimultaneousActivity`` ``simultaneous_activity`` (simultaneous_walls /
        simultaneous_joints) links, walls | joints, min_duration=4 s.
    ``!FreelyMovable`` ``freely_movable`` (freely_movable) hands, max_force=20 N,
        settle=0.3 s, min_duration=1 s, spring_tol=1e-6: manual guidance, the hand
        force needed to move the robot where no constraint acts.

Each claim comes out passed, failed or *not exercised* (``Claim.verdict``):
a run that never tested a claim (a 2 s run and a 5 s return, no approach to a
wall) neither passed nor failed it.  :func:`verdict_counts` counts them,
:func:`summary_lines` prints ``4 passed, 2 not exercised``, and
:func:`claims_hold` is the exit code's question (``strict``: not exercised
counts as failure).

A problem with the *specification* raises ``ValueError``; call
:func:`validate_claim_specs` when the scenario file is loaded to find it before
the simulation runs.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import TYPE_CHECKING, Any, Callable, Iterable, Mapping, Sequence

from drake_energy_ctrl.analysis.metrics.body import min_body_distance
from drake_energy_ctrl.analysis.metrics.core import FAILED, NOT_EXERCISED, PASSED, VERDICTS, Claim
from drake_energy_ctrl.config.claims import claim_entries, validate_claim_specs
from drake_energy_ctrl.analysis.metrics.robot import energy_bound, freely_movable, joint_limits, simultaneous_activity
from drake_energy_ctrl.analysis.metrics.walls import (
    min_wall_distance,
    return_to_desired,
    reversals,
    sigma_rises,
    tracking_offset,
)

if TYPE_CHECKING:  # annotations only: read a run model, never build one here
    from drake_energy_ctrl.wiring.run_model import RunModel


#: The claim kinds a scenario file may list, and the function measuring each.
CLAIM_KINDS: dict[str, Callable[..., Claim]] = {
    "min_wall_distance": min_wall_distance,
    "min_body_distance": min_body_distance,
    "energy_bound": energy_bound,
    "reversals": reversals,
    "return_to_desired": return_to_desired,
    "tracking_offset": tracking_offset,
    "sigma_rises": sigma_rises,
    "joint_limits": joint_limits,
    "simultaneous_activity": simultaneous_activity,
    "freely_movable": freely_movable,
}


def evaluate_claims(log: Mapping, model: RunModel | None, spec: Iterable[Any]) -> list[Claim]:
    """Measure every claim of a scenario's specification on one run.

    ``spec`` is a list of entries, each a mapping with ``kind`` (a key of
    :data:`CLAIM_KINDS`), an optional ``name`` and the keyword parameters of
    that kind's function, either flat or under ``params``::

        - {kind: min_wall_distance, links: [iiwa_link_7], walls: [C1, C2]}
        - {kind: energy_bound, slack: 0.01}
        - {kind: reversals, name: reversals_C3, walls: [C3]}
        - {kind: simultaneous_activity, joints: [2, 4, 6], min_duration: 4.0}

    ``model=None`` takes ``log.model`` (a ``RunLog``).  Returns one
    :class:`Claim` per entry, in order.
    """
    if model is None:
        model = log.model
    validate_claim_specs(spec)
    return [CLAIM_KINDS[kind](log, model, **kwargs) for kind, kwargs in claim_entries(spec)]


def write_metrics_json(claims: Sequence[Claim], path: str | Path, *, run: Mapping | None = None) -> Path:
    """Write ``{"run": ..., "claims": [...], "verdicts": {...}, "all_passed": bool}`` to ``path`` and return it.

    Each claim is ``{name, statement, value, bound, unit, passed, verdict, detail}``
    (``verdict``: passed, failed or not exercised); values that are not finite
    (a return that never happens) are written as null.  ``verdicts`` counts
    each verdict; ``all_passed`` is :func:`all_passed`: false when no claim was
    checked or one was not exercised.  ``run`` (facts of the run: duration,
    real-time factor...) is written when given.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    doc = {"run": dict(run)} if run is not None else {}
    doc.update(
        {"claims": [c.to_dict() for c in claims], "verdicts": verdict_counts(claims), "all_passed": all_passed(claims)}
    )
    path.write_text(json.dumps(doc, indent=2, allow_nan=False) + "\n")
    return path


def all_passed(claims: Sequence[Claim]) -> bool:
    """True when there is at least one claim and every claim passed (was exercised and held)."""
    return bool(claims) and all(c.verdict == PASSED for c in claims)


def verdict_counts(claims: Sequence) -> dict[str, int]:
    """``{"passed": n, "failed": n, "not exercised": n}`` of ``Claim`` objects or their ``metrics.json`` dicts."""
    counts = dict.fromkeys(VERDICTS, 0)
    for c in claims:
        counts[claim_verdict(c)] += 1
    return counts


def claim_verdict(claim) -> str:
    """The verdict of a ``Claim`` or of its ``metrics.json`` dict (one written before verdicts: from ``passed``)."""
    if isinstance(claim, Mapping):
        return claim.get("verdict") or (PASSED if claim["passed"] else FAILED)
    return claim.verdict


def claims_hold(claims: Sequence, *, strict: bool = False) -> bool:
    """No claim failed; with ``strict`` also none was left not exercised (and at least one was checked)."""
    counts = verdict_counts(claims)
    if strict:
        return bool(claims) and counts[FAILED] == 0 and counts[NOT_EXERCISED] == 0
    return counts[FAILED] == 0


def verdict_sentence(counts: Mapping[str, int]) -> str:
    """``"4 passed, 2 not exercised"``: the non-zero counts, failed first."""
    parts = [f"{counts[v]} {v}" for v in (FAILED, PASSED, NOT_EXERCISED) if counts.get(v)]
    return ", ".join(parts) if parts else "no claims were checked"


def _fmt_value(x: float, unit: str) -> str:
    if not math.isfinite(x):
        return str(x)
    if unit == "m":
        return f"{1e3 * x:.2f} mm"
    if unit in ("samples", "reversals"):
        return f"{x:g} {unit}"
    return f"{x:.4g} {unit}"


#: How the console marks each verdict.
MARKS = {PASSED: "PASS", FAILED: "FAIL", NOT_EXERCISED: "NOT EXERCISED"}


def summary_lines(claims: Sequence[Claim]) -> list[str]:
    """Terminal summary: one line per claim, then the verdicts (``4 passed, 2 not exercised``)."""
    lines = []
    for c in claims:
        mark = MARKS[c.verdict]
        need = f"needs {c.relation} {_fmt_value(c.bound, c.unit)}" if math.isfinite(c.bound) else "reported, no bound"
        lines.append(f"{mark}  {c.name}: {_fmt_value(c.value, c.unit)} ({need})  {c.detail}")
    lines.append(verdict_sentence(verdict_counts(claims)))
    return lines
