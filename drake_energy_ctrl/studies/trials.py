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
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path
from typing import Mapping

import numpy as np

TASK = "drake_energy_ctrl.studies.trials:run_trial"

#: Largest change of the commanded torque between two 1 ms ticks, N m (the suite's bound for scenarios 1-4).
MAX_TORQUE_STEP = 5.0
#: Energy slack of the claim (as ``!EnergyBound {slack: 0.01}``).
ENERGY_SLACK = 0.01
#: ``|tau_external|`` below this (N m) counts as "nothing external has acted".
EXTERNAL_EPS = 1e-9
#: A nominal pose the start poses are drawn around (forearm forward, tool down-forward), rad.
Q_NOMINAL = np.array([0.0, 0.35, 0.0, -1.45, 0.0, 0.9, 0.0])
Q_SPREAD = np.array([1.2, 0.5, 1.2, 0.5, 1.5, 0.6, 1.5])
LINKS = [f"iiwa_link_{i}" for i in range(1, 8)]
JOINTS = [f"iiwa_joint_{i}" for i in range(1, 8)]


def contact_modes() -> list[str]:
    """The wall contact modes this version's scenarios know (``wall_field.contact``), or ``["origins"]``."""
    from drake_energy_ctrl.config.scenario import WallFieldConfig

    if "contact" in {f.name for f in dataclasses.fields(WallFieldConfig)}:
        return ["body", "origins"]
    return ["origins"]


class _Model:
    """The controller plant and its limits, built once per worker process."""

    _cached = None

    def __init__(self):
        from drake_energy_ctrl.robot.kinematics import RobotKinematics
        from drake_energy_ctrl.robot.model import joint_limits, make_controller_plant

        plant = make_controller_plant()
        self.limits = joint_limits(plant)
        self.kin = RobotKinematics(plant, LINKS, "iiwa_link_7")

    @classmethod
    def get(cls) -> "_Model":
        if cls._cached is None:
            cls._cached = cls()
        return cls._cached

    def origins(self, q) -> np.ndarray:
        return self.kin.compute(np.asarray(q, dtype=float), np.zeros(7)).p_WL

    def capsules(self, q):
        """``(a, b, radius, link_index)`` of the model's link capsules at ``q`` (``body_geometry.link_capsules``)."""
        from drake_energy_ctrl.robot.body_geometry import link_capsules

        caps = link_capsules()
        kin = self.kin.compute(np.asarray(q, dtype=float), np.zeros(7))
        a, b = caps.in_world(kin.p_WL, kin.R_WL)
        return a, b, caps.radius, caps.link_index


def _unit(v) -> np.ndarray:
    v = np.asarray(v, dtype=float)
    return v / np.linalg.norm(v)


def _basis(n) -> tuple[np.ndarray, np.ndarray]:
    """Two unit tangents t1, t2 with t1 x t2 = n."""
    a = np.array([1.0, 0.0, 0.0]) if abs(n[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    t1 = _unit(np.cross(a, n))
    return t1, np.cross(n, t1)


def _wall(rng, k: int, p_link, u, gap: float, shape: str) -> dict:
    """Wall ``k`` with its nearest point ``gap`` in front of ``p_link`` along ``u`` (allowed side: the link's)."""
    n = -u  # into the allowed side
    c = p_link + gap * u
    if shape == "Plane":
        geometry = {"_tag": "!Plane", "point": c.tolist(), "normal": n.tolist()}
    elif shape == "Sphere":
        r = float(rng.uniform(0.03, 0.12))
        geometry = {"_tag": "!Sphere", "center": (c + r * u).tolist(), "radius": r}
    else:  # a rectangle whose edges lie near the path: offset centre, half sizes 5-30 cm
        t1, t2 = _basis(n)
        a, b = rng.uniform(0.05, 0.3, 2)
        centre = c + rng.uniform(-0.15, 0.15) * t1 + rng.uniform(-0.15, 0.15) * t2
        corners = [
            centre - a * t1 - b * t2,
            centre + a * t1 - b * t2,
            centre + a * t1 + b * t2,
            centre - a * t1 + b * t2,
        ]
        geometry = {
            "_tag": "!Rectangle",
            "corners": [p.tolist() for p in corners],
            "allowed_point": (c + 0.2 * n).tolist(),
        }
    return {"name": f"W{k + 1}", "shape": geometry}


def _trajectory(rng, p_ee, u, reach: float) -> tuple[list[dict], float]:
    """Through the walls along ``u``, sideways (across edges and corners), back; rest to rest segments."""
    t1, t2 = _basis(u)
    side = rng.uniform(-0.25, 0.25) * t1 + rng.uniform(-0.25, 0.25) * t2
    points = [p_ee, p_ee + reach * u, p_ee + reach * u + side, p_ee + 0.5 * side, p_ee]
    speed = float(rng.uniform(0.05, 0.2))  # m/s, peak 1.5 x the mean of a rest-to-rest segment
    t = float(rng.uniform(0.2, 0.8))
    waypoints = [{"time": 0.0, "position": p_ee.tolist()}, {"time": t, "position": p_ee.tolist()}]
    for a, b in zip(points[:-1], points[1:]):
        t += max(0.3, 1.5 * float(np.linalg.norm(b - a)) / speed)
        waypoints.append({"time": round(t, 4), "position": b.tolist()})
        pause = float(rng.uniform(0.0, 0.5))  # the robot at rest against the walls
        if pause > 0.01:
            t += pause
            waypoints.append({"time": round(t, 4), "position": b.tolist()})
    return waypoints, t


def _people(rng, duration: float) -> tuple[list[dict], list[dict]]:
    """Random hands and pushes within the edge of docs/results/paper.md."""
    hands, pushes = [], []
    if rng.random() < 0.5:
        contact = float(rng.uniform(0.2, 0.6 * duration))
        offset = _unit(rng.normal(size=3)) * rng.uniform(0.05, 0.25)
        hands.append(
            {
                "_tag": "!CartesianHand",
                "name": "hand_c",
                "link": LINKS[int(rng.integers(3, 7))],
                "path": [offset.tolist()],
                "relative": True,
                "speed": float(rng.uniform(0.03, 0.25)),
                "max_force": float(rng.uniform(10.0, 60.0)),
                "contact": contact,
                "release": float(min(duration - 0.05, contact + rng.uniform(0.5, 3.0))),
            }
        )
    if rng.random() < 0.3:
        contact = float(rng.uniform(0.2, 0.6 * duration))
        hands.append(
            {
                "_tag": "!JointHand",
                "name": "hand_j",
                "joint": JOINTS[int(rng.integers(0, 7))],
                "path": [float(rng.choice([-1.0, 1.0]) * rng.uniform(0.2, 0.8))],
                "relative": True,
                "speed": float(rng.uniform(0.05, 0.25)),
                "max_force": float(rng.uniform(5.0, 20.0)),
                "contact": contact,
                "release": float(min(duration - 0.05, contact + rng.uniform(0.5, 3.0))),
            }
        )
    if rng.random() < 0.3:
        pushes.append(
            {
                "_tag": "!CartesianPush",
                "name": "push_c",
                "link": LINKS[int(rng.integers(3, 7))],
                "force": (_unit(rng.normal(size=3)) * rng.uniform(5.0, 50.0)).tolist(),
                "start": float(rng.uniform(0.2, 0.6 * duration)),
                "ramp": float(rng.uniform(0.2, 0.5)),
                "hold": float(rng.uniform(0.2, 1.0)),
                "release": float(rng.uniform(0.2, 0.5)),
            }
        )
    if rng.random() < 0.2:
        pushes.append(
            {
                "_tag": "!JointPush",
                "name": "push_j",
                "joint": JOINTS[int(rng.integers(0, 7))],
                "torque": float(rng.choice([-1.0, 1.0]) * rng.uniform(2.0, 15.0)),
                "start": float(rng.uniform(0.2, 0.6 * duration)),
                "ramp": float(rng.uniform(0.2, 0.5)),
                "hold": float(rng.uniform(0.2, 1.0)),
                "release": float(rng.uniform(0.2, 0.5)),
            }
        )
    return hands, pushes


def _start_pose(rng, model: _Model, margin: float) -> np.ndarray:
    """A pose inside the controller limits, ``margin`` rad outside every joint-limit zone, links above z = 0.1 m."""
    lo, hi = model.limits.lower + 0.05 + margin, model.limits.upper - 0.05 - margin
    for _ in range(100):
        q = np.clip(Q_NOMINAL + rng.uniform(-1, 1, 7) * Q_SPREAD, lo, hi)
        p = model.origins(q)
        if p[2:, 2].min() > 0.1 and p[6, 2] > 0.25 and np.linalg.norm(p[6, :2]) > 0.3:
            return q
    raise RuntimeError("no start pose found")


#: Extra distance of a drawn wall from its subject link's origin in body contact, m.
BODY_CLEARANCE = 0.1
#: Inside the envelope the people's work estimate is kept under this share of ``W_people``.
INSIDE_SHARE = 0.8
#: The failed checks that count as violations beyond the envelope as well.
HARD_VIOLATIONS = ("non_finite", "torque_limit")


def people_work_estimate(scenario, model: "_Model") -> float:
    """An estimate of the work the scenario's hands and pushes can do on the arm, J.

    A Cartesian hand: its force cap times its path's length (plus 5 cm of stretch); a joint hand:
    its torque cap times its path (plus 0.05 rad).  A push: the kinetic energy its impulse
    ``F (ramp/2 + hold + release/2)`` gives the link's effective mass along it at the start pose,
    ``J^2 / (2 m)``, as if nothing resisted.
    """
    from drake_energy_ctrl.config.people import CartesianHand, CartesianPush, JointHand

    q0 = np.asarray(scenario.q0, dtype=float)
    kin = model.kin.compute(q0, np.zeros(7))
    Minv = np.linalg.inv(kin.M)
    total = 0.0
    for hand in scenario.hands:
        if isinstance(hand, CartesianHand):
            pts = [np.zeros(3)] + [np.asarray(p, dtype=float) for p in hand.path]
            length = sum(float(np.linalg.norm(b - a)) for a, b in zip(pts[:-1], pts[1:])) if hand.relative else 0.25
            total += float(hand.max_force) * (length + 0.05)
        elif isinstance(hand, JointHand):
            q = q0[JOINTS.index(hand.joint)]
            pts = [0.0 if hand.relative else q] + [float(x) for x in hand.path]
            total += float(hand.max_force) * (sum(abs(b - a) for a, b in zip(pts[:-1], pts[1:])) + 0.05)
    for push in scenario.pushes:
        t = 0.5 * push.ramp + push.hold + 0.5 * push.release
        if isinstance(push, CartesianPush):
            F = np.asarray(push.force, dtype=float)
            if not np.any(F):
                continue
            i = LINKS.index(push.link)
            Jv = kin.translational_jacobians(np.array([i]), kin.p_WL[i][None, :])[0]
            f = F / np.linalg.norm(F)
            inv_m = float(f @ Jv @ Minv @ Jv.T @ f)
            total += 0.5 * (np.linalg.norm(F) * t) ** 2 * inv_m
        else:
            i = JOINTS.index(push.joint)
            total += 0.5 * (abs(push.torque) * t) ** 2 * float(Minv[i, i])
    return float(total)


def _scale_people(raw: dict, k: float) -> None:
    """Scale every hand's force cap and every push's force or torque of a trial mapping by ``k`` (in place)."""
    for hand in raw["hands"]:
        hand["max_force"] = float(hand["max_force"]) * k
    for push in raw["pushes"]:
        if "force" in push:
            push["force"] = [float(c) * k for c in push["force"]]
        else:
            push["torque"] = float(push["torque"]) * k


def make_trial(seed: int, index: int, *, max_duration: float = 8.0, attempts: int = 60, beyond: bool = False) -> dict:
    """The scenario of trial ``index`` of ``seed`` (a mapping for ``yaml_dump``), checked by the scenario loader.

    Its people inside the envelope (``beyond`` False) or outside it (the module docstring).  The same
    draws from the same stream either way: a trial and its ``beyond`` twin share walls, pose and path.
    """
    from pydrake.common.yaml import yaml_dump

    from drake_energy_ctrl.config.model_checks import scenario_envelope

    from drake_energy_ctrl.config import loads_scenario
    from drake_energy_ctrl.common.validation import ConfigError

    rng = np.random.default_rng(np.random.SeedSequence([int(seed), int(index)]))
    model = _Model.get()
    modes = contact_modes()
    # One contact mode per trial, kept over the draws: a body is refused near a wall more often than
    # an origin, and a mode drawn per attempt would leave body contact under-represented.
    contact = str(rng.choice(modes)) if len(modes) > 1 else None
    # With body contact a wall is placed that much further from the subject link's origin: the
    # link's body reaches up to about a capsule radius (<= 0.092 m) beyond its axis.
    clearance = BODY_CLEARANCE if contact == "body" else 0.0
    last = None
    for _ in range(attempts):
        x = float(rng.uniform(0.03, 0.07))  # activation distance, m
        q0 = _start_pose(rng, model, margin=0.25)
        p = model.origins(q0)
        u = _unit(rng.normal(size=3) * [1.0, 1.0, 0.6])
        walls = []
        for k in range(int(rng.integers(1, 4))):
            subject = int(rng.integers(3, 7))  # links 4..7 move the most
            wall = _wall(
                rng,
                k,
                p[subject],
                u,
                float(rng.uniform(x + 0.02, x + 0.12)) + clearance,
                str(rng.choice(["Rectangle", "Rectangle", "Plane", "Sphere"])),
            )
            wall["links"] = LINKS if rng.random() < 0.7 else LINKS[subject:]
            walls.append(wall)
        waypoints, t_end = _trajectory(rng, p[6], u, float(rng.uniform(0.15, 0.3)))
        duration = float(min(max_duration, t_end + rng.uniform(0.5, 1.5)))
        hands, pushes = _people(rng, duration)
        raw = {
            "name": f"trial_{seed}_{index}",
            "description": f"randomized trial {index} of seed {seed} (drake_energy_ctrl.studies.trials)",
            "duration": duration,
            "robot": {"_tag": "!Sim", "friction": {"_tag": str(rng.choice(["!PublishedFriction", "!NoFriction"]))}},
            "q0": q0.tolist(),
            "wall_field": {"activation_distance": x, "stiffness": float(rng.uniform(5.0, 20.0))},
            "walls": walls,
            "trajectory": {"waypoints": waypoints},
            "hands": hands,
            "pushes": pushes,
            "figures": [],
        }
        if contact is not None:
            raw["wall_field"]["contact"] = contact
        text = yaml_dump(raw)
        try:
            scenario = loads_scenario(text, source=raw["name"])
        except ConfigError as e:  # e.g. a wall behind another link's start: draw again
            last = e
            continue
        if _starts_in_a_zone(scenario, p, x, model.capsules(q0)):
            last = "a constrained point or body starts inside an activation zone"
            continue
        allowed = scenario_envelope(scenario).W_people_J
        work = people_work_estimate(scenario, model)
        if not beyond:
            if work > INSIDE_SHARE * allowed:  # W_people - work <= 0 included: the people made to fit
                k = max(0.0, INSIDE_SHARE * allowed) / work
                _scale_people(raw, k)
        else:
            if not raw["hands"] and not raw["pushes"]:
                last = "no people drawn to put outside the envelope"
                continue
            k = float(rng.uniform(1.0, 4.0)) * max(1.0, 1.05 * allowed / max(work, 1e-9))
            _scale_people(raw, k)
        try:
            loads_scenario(yaml_dump(raw), source=raw["name"])
        except ConfigError as e:  # e.g. a force scaled beyond what a push may apply
            last = e
            continue
        return raw
    raise RuntimeError(f"trial {index} of seed {seed}: no valid scenario in {attempts} draws (last: {last})")


def _starts_in_a_zone(scenario, p_WL, x: float, capsules=None) -> bool:
    """Does a constrained link origin, or with body contact a link's capsule, start within 5 mm of an activation zone?

    ``capsules``: ``(a, b, radius, link_index)`` of the link capsules at the start (``_Model.capsules``).
    A body that starts inside a zone starts with the field's potential and its steep force
    (measured: 5-8 N m torque steps in the first ticks, V_fields(0) up to 1.7 J): not the start
    the trials are drawn to test.
    """
    from drake_energy_ctrl.config import wall_shapes

    for (shape, links), wall in zip(wall_shapes(scenario), scenario.walls):
        subject = [LINKS.index(name) for name in links]
        d, _ = shape.distance_and_direction(p_WL[subject])
        if np.min(d) < x + 0.005:
            return True
        if capsules is not None and wall.contact_mode(scenario.wall_field) == "body":
            a, b, r, link = capsules
            rows = np.isin(link, subject)
            if np.min(shape.capsule_distance(a[rows], b[rows], r[rows])[0]) < x + 0.005:
                return True
    return False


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
