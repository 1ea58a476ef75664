"""Judging a randomized trial from its log: the checks of ``drake-energy-ctrl trials``, violations and degradations.

:func:`judge` reads a trial's log: no constrained point behind a wall, and in
body contact no link body behind one (in origins contact, eqs. 16-22 on the
link frame origins as the paper has them, a body may cross by design); no joint
past its controller limit; every logged value finite; the commanded torque
within the effort limits and its change per 1 ms tick at most
:data:`MAX_TORQUE_STEP`; and the energy bound with the work the people did,

    E_total(t) <= (1 + ENERGY_SLACK) E_max + W_in(t) + V_fields(0)

with ``W_in`` the time integral of the positive part of ``tau_external . v``
and ``V_fields(0)`` the wall fields' potential at the first sample
(:func:`_field_potential_at_start`), and ``E_total <= (1 + ENERGY_SLACK) E_max``
while nothing external has acted (``|tau_external|`` <= :data:`EXTERNAL_EPS`).
Inside the envelope every failed check is a violation; beyond it only
:data:`HARD_VIOLATIONS` are, the rest are degradations.

``drake_energy_ctrl/studies/trials.py`` runs the trials; ``trials_draw.py`` draws them.
"""

from __future__ import annotations

import math

import numpy as np

#: Largest change of the commanded torque between two 1 ms ticks, N m (the suite's bound for scenarios 1-4).
MAX_TORQUE_STEP = 5.0
#: Energy slack of the claim (as ``!EnergyBound {slack: 0.01}``).
ENERGY_SLACK = 0.01
#: ``|tau_external|`` below this (N m) counts as "nothing external has acted".
EXTERNAL_EPS = 1e-9
#: The failed checks that count as violations beyond the envelope as well.
HARD_VIOLATIONS = ("non_finite", "torque_limit")


def _field_potential_at_start(log, model, scenario) -> float:
    """V_walls(0): the wall fields' potential at the first sample (J)."""
    from drake_energy_ctrl.constraints.potential import wall_potential

    d0 = np.asarray(log["wall_distance"])[0]  # (P, W)
    total = 0.0
    for w, wall in enumerate(model.walls):
        for p in np.flatnonzero(model.acts_on[:, w]):
            total += wall_potential(
                float(d0[p, w]),
                wall.activation_distance,
                wall.stiffness,
                scenario.wall_field.gamma,
                scenario.wall_field.d_min,
            )
    return float(total)


def _crossing(point_distance, body_distance) -> float | None:
    """How far the deepest point or body went behind a wall, m (0: none crossed; None: not measured)."""
    values = [float(v) for v in (point_distance, body_distance) if v is not None and np.isfinite(v)]
    return max([0.0] + [-v for v in values]) if values else None


def judge(log, model, scenario, envelope=None, beyond: bool = False) -> dict:
    """The trial's verdicts from its log (see the module docstring); ``violations`` names those that failed.

    ``envelope``: the scenario's ``control.envelope.Envelope`` (the margin columns; None: not recorded).
    ``beyond``: only :data:`HARD_VIOLATIONS` make the trial violated; the rest are ``degraded``.
    """
    from drake_energy_ctrl.analysis import metrics

    t = np.asarray(log["time"], dtype=float)
    dt = np.diff(t, prepend=t[0])
    bad = []
    # ``body_distance`` is NaN by design where a wall does not act on a body (metrics.body); it is
    # computed from ``q``, which is checked here.
    finite = all(
        np.all(np.isfinite(np.asarray(v, dtype=float)))
        for k, v in log.items()
        if isinstance(v, np.ndarray) and v.dtype.kind in "fiu" and k != "body_distance"
    )
    if not finite:
        bad.append("non_finite")
    d = metrics.min_wall_distance(log, model)
    if not d.passed:
        bad.append("behind_wall")
    # The body is judged against the walls in body contact only: in origins contact (the paper's
    # behaviour, eqs. 16-22 on the link frame origins) a link's body may cross a wall by design.
    body = getattr(metrics, "min_body_distance", None)
    body_walls = [w.name for w in model.walls if w.contact == "body"]
    body_value = None
    if body is not None and body_walls:
        c = body(log, model, walls=body_walls)
        body_value = c.value
        if not c.passed:
            bad.append("body_behind_wall")
    jl = metrics.joint_limits(log, model)
    if not jl.passed:
        bad.append("joint_limit")
    tau = np.asarray(log["tau_commanded"], dtype=float)
    over = float(np.max(np.abs(tau) - model.effort_limits[None, :])) if len(tau) else 0.0
    if over > 1e-9:
        bad.append("torque_limit")
    step = float(np.max(np.abs(np.diff(tau, axis=0)))) if len(tau) > 1 else 0.0
    if step > MAX_TORQUE_STEP:
        bad.append("torque_step")
    v = np.asarray(log["v"], dtype=float)
    tau_ext = np.asarray(log["tau_external"], dtype=float)
    w_in = np.cumsum(np.maximum(0.0, np.sum(tau_ext * v, axis=1)) * dt)
    w_cor = float(np.sum(np.maximum(0.0, np.sum(np.asarray(log["tau_coriolis"]) * v, axis=1)) * dt))
    v0 = _field_potential_at_start(log, model, scenario)
    e = np.asarray(log["E_total"], dtype=float)
    bound = (1 + ENERGY_SLACK) * model.E_max + w_in + v0
    if np.any(e > bound):
        bad.append("energy_with_work")
    acted = np.cumsum(np.any(np.abs(tau_ext) > EXTERNAL_EPS, axis=1)) > 0
    quiet = ~acted
    if np.any(e[quiet] > (1 + ENERGY_SLACK) * model.E_max):
        bad.append("energy_untouched")
    hard = [b for b in bad if b in HARD_VIOLATIONS] if beyond else bad
    w_total = float(w_in[-1]) if len(w_in) else 0.0
    allowed = envelope.W_people_J if envelope is not None else None
    return {
        "violations": ",".join(hard),
        "violated": bool(hard),
        "degraded": ",".join(b for b in bad if b not in hard),
        "beyond": bool(beyond),
        "W_people_J": allowed,
        "envelope_margin_J": None if allowed is None else float(allowed - w_total),
        "outside_ratio": None if not allowed or allowed <= 0 else float(w_total / allowed),
        "max_crossing_m": _crossing(d.value, body_value),
        "min_wall_distance": float(d.value),
        "min_body_distance": body_value,
        "min_joint_margin": float(jl.value),
        "max_torque_over_limit": over,
        "max_torque_step": step,
        "max_E_ratio": float(np.max(e) / model.E_max) if len(e) else math.nan,
        "energy_margin": float(np.min(bound - e)) if len(e) else math.nan,
        "max_E_untouched_ratio": float(np.max(e[quiet]) / model.E_max) if quiet.any() else None,
        "W_in": float(w_in[-1]) if len(w_in) else 0.0,
        "W_coriolis": w_cor,
        "V_fields_0": v0,
        "first_external_s": float(t[np.argmax(acted)]) if acted.any() else None,
    }
