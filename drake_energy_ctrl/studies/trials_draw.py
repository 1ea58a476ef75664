"""Drawing a randomized trial: trial ``i`` of seed ``S`` as a scenario mapping, from ``SeedSequence([S, i])``.

:func:`make_trial` draws, from ``numpy.random.default_rng(SeedSequence([S, i]))``
alone (a trial is a pure function of its seed and index), a start pose inside
the controller limits and outside every joint-limit zone (:func:`_start_pose`),
one to three walls in front of a random subject link (:func:`_wall`: rectangles
whose edges lie near the path, planes, spheres), a trajectory through their
planes, sideways and back (:func:`_trajectory`), hands and pushes within the
edge docs/results/paper.md states (:func:`_people`) and the joint friction, and
checks the result with the scenario loader.  The people are then fitted inside
the safety envelope (``control/envelope.py``): when :func:`people_work_estimate`
exceeds :data:`INSIDE_SHARE` of ``W_people``, every force is scaled down; with
``beyond`` they are scaled up until it exceeds ``W_people``.  With body contact
(:func:`contact_modes`) the walls stand :data:`BODY_CLEARANCE` further out and every
link's capsule starts outside every activation zone (:func:`_starts_in_a_zone`).

``drake_energy_ctrl/studies/trials.py`` runs the trials; ``trials_judge.py`` judges their logs.
"""

from __future__ import annotations

import dataclasses

import numpy as np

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
