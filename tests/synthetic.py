"""Synthetic runs, for the metric and plot tests: plausible logs with their ``RunModel``, no simulation.

Not part of the package: a test oracle.  The signals follow simple smooth
models (minimum-jerk paths, a soft stop in front of each wall or limit, a
first-order lag), and every metric is tested on them and on versions of them
made to violate each claim.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any, Sequence

import numpy as np

from drake_energy_ctrl.constraints import JointLimitParameters, RectangleWall, WallSet
from drake_energy_ctrl.robot.model import joint_limits, make_controller_plant
from drake_energy_ctrl.wiring.run_model import HandInfo, RunModel, WallInfo

_LIMITS = joint_limits(make_controller_plant())  # the model's hard limits and effort limits
_HARD_UPPER = _LIMITS.upper
_EFFORT = _LIMITS.effort
#: Rough diagonal of the iiwa 7 mass matrix with reflected rotor inertia (kg m^2).
_M_DIAG = np.array([2.3, 5.2, 3.5, 2.3, 1.5, 1.45, 1.4])

#: The walls of the paper's scenarios, corners counter-clockwise seen from the allowed side.
SYNTHETIC_WALLS = {
    "C1": [[0.5, 1, 0], [0.5, -1, 0], [0.5, -1, 0.9], [0.5, 1, 0.9]],
    "C2": [[0.5, 1, 0.9], [0.5, -1, 0.9], [-1, -1, 0.9], [-1, 1, 0.9]],
    "C3": [[-1, -1, 0.2], [1, -1, 0.2], [1, 1, 0.2], [-1, 1, 0.2]],
}


def _min_jerk_path(t: np.ndarray, knots: Sequence[tuple[float, Sequence[float]]]) -> np.ndarray:
    """Positions along minimum-jerk segments between (time, point) knots, held outside them."""
    times = [k[0] for k in knots]
    pts = [np.asarray(k[1], dtype=float) for k in knots]
    out = np.tile(pts[0], (t.size, 1))
    for (t0, p0), (t1, p1) in zip(zip(times, pts), zip(times[1:], pts[1:])):
        s = np.clip((t - t0) / (t1 - t0), 0.0, 1.0)
        blend = 10 * s**3 - 15 * s**4 + 6 * s**5
        sel = t >= t0
        out[sel] = p0 + blend[sel, None] * (p1 - p0)
    return out


def _soft_stop(s: np.ndarray, rest: float, onset: float) -> np.ndarray:
    """A distance that follows s until ``onset`` and then settles smoothly towards ``rest`` > 0."""
    span = onset - rest
    return np.where(s >= onset, s, rest + span * np.exp((np.minimum(s, onset) - onset) / span))


def _lag(x: np.ndarray, dt: float, tau: float) -> np.ndarray:
    """First-order lag along axis 0 (the robot following a moving equilibrium)."""
    a = 1.0 - math.exp(-dt / tau)
    y = np.array(x, dtype=float, copy=True)
    for k in range(1, y.shape[0]):
        y[k] = y[k - 1] + a * (x[k] - y[k - 1])
    return y


def with_changes(model: RunModel, **changes) -> RunModel:
    """A copy of a (frozen) model with some fields changed, for tests that vary one thing."""
    return dataclasses.replace(model, **changes)


def refresh_synthetic_walls(log: dict, model: RunModel, *, d_min: float = 1e-3) -> None:
    """Recompute ``wall_distance``, ``sigma`` and ``tau_walls`` of a synthetic log from ``link_positions``.

    Uses the model's walls and sigma = (1/2)(1/d - 1/x)^2 (gamma = 2), held at
    d_min below it; lets a test move a link and keep the log consistent.
    """
    x = model.activation_distances()
    p = np.asarray(log["link_positions"], dtype=float)
    n_samples, n_links = p.shape[:2]
    d = WallSet([w.shape for w in model.walls]).signed_distance_history(p)
    dc = np.maximum(d, d_min)
    sigma = np.where(d <= x, 0.5 * (1.0 / dc - 1.0 / x) ** 2, 0.0)
    log["wall_distance"] = d
    log["sigma"] = sigma
    tau = np.zeros((n_samples, 7))
    jac = log["_jacobian"]
    for w, wall in enumerate(model.walls):
        for l in range(n_links):
            force = (sigma[:, l, w] * wall.stiffness * np.abs(dc[:, l, w]))[:, None] * wall.shape.normal
            tau += force @ jac[l]
    log["tau_walls"] = tau


def synthetic_run(scenario: str = "corner", *, dt: float = 0.01) -> tuple[dict, RunModel, float | None]:
    """A plausible run log, its model and its release time (s, or None), shaped like the real ones.

    ``"corner"`` (scenario 1): the desired end-effector point runs behind C1
    (x = 0.5 m) at 4 s, into the corner behind C1 and C2 (z = 0.9 m) from 6 to
    9 s, along C2 and back out by 15 s; the end effector settles about 12 mm
    in front of each wall and lags the trajectory by about 0.15 s.

    ``"links"`` (scenario 2): hands push links 4, 6 and 7 down onto C3
    (z = 0.2 m), all three inside its zone together for about 6 s, and let go
    at 12.5 s (the release time returned); the desired pose is fixed.

    ``"joints"`` (scenario 3): a hand drags the end effector 0.2 m off its
    desired pose (lambda falls to about 0.05) while hands push joints 2, 4 and 6
    towards their limits (2 and 6 upper, 4 lower), all three inside their zones
    together for about 8 s; release at 16 s.

    Signals follow simple smooth models (minimum-jerk paths, a soft stop in
    front of each wall or limit, a first-order lag), not a simulation; the
    energy, torque terms and sigma are computed from them with Table I gains.
    The private ``_jacobian`` entry is what :func:`refresh_synthetic_walls` uses.
    """
    link_names = ["iiwa_link_4", "iiwa_link_6", "iiwa_link_7"]
    rest, onset = 0.02, 0.045  # where the wall force (about 90 N at 20 mm) holds the push
    q0 = np.array([0.0, 0.8, 0.0, -1.2, 0.0, 1.0, 0.0])
    hands: dict[str, np.ndarray] = {}
    if scenario == "corner":
        duration, wall_names = 20.0, ["C1", "C2"]
        t = np.arange(0.0, duration + dt / 2, dt)
        p0 = np.array([0.40, -0.10, 0.80])
        pd = _min_jerk_path(
            t,
            [(1.0, p0), (4.0, [0.56, -0.05, 0.80]), (6.0, [0.56, 0.0, 0.96]), (9.0, [0.56, 0.0, 0.96]),
             (12.0, [0.42, 0.08, 0.96]), (15.0, [0.40, 0.10, 0.80])],
        )
        target = pd.copy()
        for wn in wall_names:
            wall = RectangleWall.from_corners(SYNTHETIC_WALLS[wn], wn)
            n = wall.normal
            s = wall.plane_distance(target)
            target += (_soft_stop(s, rest, onset) - s)[:, None] * n
        pe = _lag(target, dt, 0.15)
        p7 = pe
        p6 = pe + np.array([-0.07, 0.0, -0.06])
        p4 = np.array([0.10, 0.0, 0.60]) + 0.3 * (pe - p0)
        release = None
    elif scenario == "links":
        duration, wall_names = 22.0, ["C3"]
        t = np.arange(0.0, duration + dt / 2, dt)
        starts = {"iiwa_link_4": [0.10, 0.0, 0.60], "iiwa_link_6": [0.32, 0.0, 0.50], "iiwa_link_7": [0.40, 0.0, 0.45]}
        pushes = {"iiwa_link_6": (2.0, 6.0), "iiwa_link_4": (3.0, 7.0), "iiwa_link_7": (3.5, 7.5)}
        release = 12.5
        pos = {}
        for ln in link_names:
            a = np.asarray(starts[ln], dtype=float)
            low = a + np.array([0.02, 0.0, 0.17 - a[2]])
            t0, t1 = pushes[ln]
            hand_target = _min_jerk_path(t, [(t0, a), (t1, low), (release, low)])
            # Let go: the robot's own spring brings the link back, at a speed the energy bound allows.
            back = _min_jerk_path(t, [(release, low), (release + 2.0, a)])
            hand_target[t >= release] = back[t >= release]
            s = hand_target[:, 2] - 0.2
            target = hand_target.copy()
            target[:, 2] = 0.2 + _soft_stop(s, rest, onset)
            pos[ln] = _lag(target, dt, 0.3)
            hands[f"hand_{ln.split('_')[-1]}"] = hand_target - pos[ln]  # turned into forces below
        p4, p6, p7 = pos["iiwa_link_4"], pos["iiwa_link_6"], pos["iiwa_link_7"]
        pe = p7
        pd = np.tile(starts["iiwa_link_7"], (t.size, 1))
    elif scenario == "joints":
        duration, wall_names = 22.0, ["C3"]
        t = np.arange(0.0, duration + dt / 2, dt)
        release = 16.0
        pd = np.tile([0.35, 0.0, 0.60], (t.size, 1))
        drag = _min_jerk_path(
            t, [(1.0, [0, 0, 0]), (4.0, [0.0, 0.2, 0.0]), (release, [0.0, 0.2, 0.0]), (release + 3.0, [0, 0, 0])]
        )
        pe = pd + _lag(drag, dt, 0.4)
        hands["hand_ee"] = np.where(t[:, None] < release, np.clip(300.0 * (pd + drag - pe) + [0, 40.0, 0], -60.0, 60.0), 0.0)
        p7 = pe
        p6 = pe + np.array([-0.07, 0.0, 0.05])
        p4 = np.array([0.10, 0.0, 0.60]) + 0.3 * (pe - pd)
    else:
        raise ValueError(f"scenario must be 'corner', 'links' or 'joints', got {scenario!r}")

    n_samples = t.size
    hard_lo, hard_hi = -_HARD_UPPER, _HARD_UPPER.copy()
    lo, hi = hard_lo + 0.05, hard_hi - 0.05
    # Joints follow the end effector through a fixed local map; scenario 3 pushes three of them.
    rng = np.random.default_rng(7)
    jac = rng.normal(0.0, 0.25, size=(3, 3, 7))
    for l, last_joint in enumerate((4, 6, 7)):
        jac[l, :, last_joint:] = 0.0
    q = q0 + (pe - pe[0]) @ np.linalg.pinv(jac[2]).T
    if scenario == "joints":
        qj = 0.2
        pushes = {1: (3.0, 9.0, +1), 3: (4.0, 10.0, -1), 5: (5.0, 11.0, +1)}
        for j, (t0, t1, side) in pushes.items():
            limit = hi[j] if side > 0 else lo[j]
            d0 = abs(limit - q0[j])
            knots = [(t0, [d0]), (t1, [-0.05]), (release, [-0.05]), (release + 4.0, [d0])]
            dist_target = _min_jerk_path(t, knots)[:, 0]
            dist = _lag(_soft_stop(dist_target, 0.035, 0.85 * qj), dt, 0.3)
            q[:, j] = limit - side * dist
            hands[f"hand_joint_{j + 1}"] = np.zeros((n_samples, 3))
            hands[f"hand_joint_{j + 1}"][:, 2] = np.where(t < release, np.clip(200.0 * (dist - dist_target), 0.0, 50.0), 0.0)
    v = np.gradient(q, t, axis=0)

    log: dict[str, Any] = {
        "time": t,
        "q": q,
        "v": v,
        "ee_position": pe,
        "ee_desired_position": pd,
        "link_positions": np.stack([p4, p6, p7], axis=1),
        "link_names": np.array(link_names),
        "wall_names": np.array(wall_names),
        "_jacobian": jac,
    }
    walls = tuple(
        WallInfo(wn, RectangleWall.from_corners(SYNTHETIC_WALLS[wn], wn), tuple(link_names), 10.0, 0.05)
        for wn in wall_names
    )
    model = RunModel(
        name=f"synthetic_{scenario}",
        description=f"synthetic {scenario} run (smooth models, not a simulation)",
        duration=duration,
        point_names=tuple(link_names),
        walls=walls,
        acts_on=np.ones((len(link_names), len(walls)), bool),
        joint_limits=JointLimitParameters(lo, hi, 0.2, 0.2),
        hard_lower=hard_lo,
        hard_upper=hard_hi,
        effort_limits=_EFFORT,
        E_max=2.0,
        hands=tuple(HandInfo(h, None, None, 0.0, release or duration, 0.1, 100.0) for h in hands),
    )
    refresh_synthetic_walls(log, model)
    if scenario == "links":
        # Each hand balances the wall's push on its link, plus a spring towards its target, capped.
        for l, ln in enumerate(link_names):
            key = f"hand_{ln.split('_')[-1]}"
            wall_push = log["sigma"][:, l, 0] * walls[0].stiffness * np.maximum(log["wall_distance"][:, l, 0], 1e-3)
            force = 300.0 * hands[key]
            force[:, 2] -= wall_push
            scale = np.minimum(1.0, 100.0 / np.maximum(np.linalg.norm(force, axis=1), 1e-12))
            hands[key] = np.where(t[:, None] < release, force * scale[:, None], 0.0)

    # Energy scaling (eqs. 10-12), translation only, Table I gains.
    kt, e_max = 2000.0, 2.0
    err = pd - pe
    T = 0.5 * np.sum(_M_DIAG * v**2, axis=1)
    U = 0.5 * kt * np.sum(err**2, axis=1)
    lam = np.where(T + U <= e_max, 1.0, np.clip((e_max - T) / np.maximum(U, 1e-12), 0.0, 1.0))
    tau_motion = np.einsum("ni,ij->nj", lam[:, None] * kt * err, jac[2])
    B = 5.0
    vbv = B * np.sum(v**2, axis=1)
    p_drive = np.sum(tau_motion * v, axis=1)
    beta = np.where(p_drive - vbv <= 0.5, 1.0, (p_drive - 0.5) / np.maximum(vbv, 1e-9))
    dl = np.maximum(q - lo, 1e-3)
    du = np.maximum(hi - q, 1e-3)
    omega, qj = 0.025, 0.2
    tau_jla = np.where(dl <= qj, omega / dl**2 * (1 / dl - 1 / qj), 0.0) - np.where(
        du <= qj, omega / du**2 * (1 / du - 1 / qj), 0.0
    )
    tau_damping = beta[:, None] * B * v
    tau_coriolis = 0.3 * v * np.abs(v)
    total = tau_motion - tau_damping + log["tau_walls"] + tau_jla + tau_coriolis
    log.update(
        {
            "tau_motion": tau_motion,
            "tau_damping": tau_damping,
            "tau_jla": tau_jla,
            "tau_coriolis": tau_coriolis,
            "tau_commanded": np.clip(total, -_EFFORT, _EFFORT),
            "T": T,
            "U": U,
            "lambda": lam,
            "beta": beta,
            "P_motion": p_drive - vbv,
            "E_total": T + lam * U,
            "joint_limit_distance": np.minimum(q - lo, hi - q),
        }
    )
    if hands:
        log["hand_names"] = np.array(list(hands))
        log["hand_force"] = np.stack(list(hands.values()), axis=1)
    return log, model, release

