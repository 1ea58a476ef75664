"""The paper's claims as measured: passed, failed or not exercised, over a run log.

Each claim answers one question of the paper (did the links stay out of the
walls, did E_total stay below E_max, did the robot stop oscillating...) for one
run, from its log and its ``RunModel``, and returns a :class:`Claim`: what the
paper says, the value measured, the bound, and why it passed or failed.

- ``core``: ``Claim``, ``LogProblem``, reading the log, signal tools;
- ``selection``: (point, wall) pairs, joint zones, the desired point against the walls;
- ``walls``: claims about the walls; ``robot``: energy, joint limits, constraints together, free guiding;
- ``claims``: the claim kinds of a scenario file, ``evaluate_claims``, ``metrics.json``.
"""

from drake_energy_ctrl.analysis.metrics.body import BodyDistance, add_body_distance, min_body_distance
from drake_energy_ctrl.analysis.metrics.claims import (
    CLAIM_KINDS,
    all_passed,
    claim_verdict,
    claims_hold,
    evaluate_claims,
    summary_lines,
    verdict_counts,
    verdict_sentence,
    validate_claim_specs,
    write_metrics_json,
)
from drake_energy_ctrl.analysis.metrics.core import (
    FIRST_JOINT,
    JOINT_HYSTERESIS,
    WALL_HYSTERESIS,
    FAILED,
    NOT_EXERCISED,
    PASSED,
    Claim,
    LogProblem,
    NotExercised,
    desired_still_mask,
    reversal_indices,
    runs,
)
from drake_energy_ctrl.analysis.metrics.robot import (
    energy_bound,
    freely_movable,
    joint_limits,
    simultaneous_activity,
    simultaneous_intervals,
)
from drake_energy_ctrl.analysis.metrics.selection import desired_wall_state, joint_zones, select_pairs
from drake_energy_ctrl.analysis.metrics.walls import (
    min_wall_distance,
    return_to_desired,
    reversals,
    sigma_rises,
    tracking_offset,
)

__all__ = [
    "CLAIM_KINDS",
    "FIRST_JOINT",
    "JOINT_HYSTERESIS",
    "WALL_HYSTERESIS",
    "Claim",
    "FAILED",
    "LogProblem",
    "NOT_EXERCISED",
    "NotExercised",
    "PASSED",
    "all_passed",
    "claim_verdict",
    "claims_hold",
    "desired_still_mask",
    "desired_wall_state",
    "energy_bound",
    "evaluate_claims",
    "freely_movable",
    "joint_limits",
    "joint_zones",
    "min_wall_distance",
    "min_body_distance",
    "BodyDistance",
    "add_body_distance",
    "return_to_desired",
    "reversal_indices",
    "reversals",
    "runs",
    "select_pairs",
    "sigma_rises",
    "simultaneous_activity",
    "simultaneous_intervals",
    "summary_lines",
    "tracking_offset",
    "validate_claim_specs",
    "verdict_counts",
    "verdict_sentence",
    "write_metrics_json",
]
