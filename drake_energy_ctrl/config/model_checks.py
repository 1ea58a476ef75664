"""The scenario checks that need the robot model, in one place.

A section's ``validate()`` checks its values alone; here they are checked
against the iiwa model (``drake_energy_ctrl.robot.model``): every link, joint and
frame named exists, the joint limits lie within the model's, the start pose
``q0`` lies within the joint range (and, simulated, within the controller's
limits), and no constrained point of the start pose is behind a wall.
Each failure raises ``ConfigError`` naming the field.

Then the settings that cannot hold even at rest (``control/envelope.py``): an
E_max above what a wall's or joint limit's field stops before the limit, a wall
stiffness whose force reaches the drives' limit in the outer half of its
activation zone, a waypoint beyond the arm's reach (by more than
``REACH_TOLERANCE``), a hand that pulls harder
than a scripted push may.  ``scenario_envelope`` gives the envelope itself.
"""

import numpy as np

from drake_energy_ctrl.config.people import MAX_PUSH_FORCE, MAX_PUSH_TORQUE, CartesianHand, CartesianPush
from drake_energy_ctrl.robot.model import JOINT_NAMES, LINK_NAMES, joint_limits, make_controller_plant
from drake_energy_ctrl.common.validation import ConfigError, check_choice, within


def check_with_model(s, plant=None) -> None:
    """Raise ``ConfigError`` naming the first field of scenario ``s`` the model contradicts.

    Args:
        s: a ``Scenario`` whose ``validate()`` passed.
        plant: the controller plant (default: ``model.make_controller_plant(s.tool)``).
    """
    plant = plant if plant is not None else make_controller_plant(s.tool)
    frame = s.controller.end_effector_frame
    if not plant.HasFrameNamed(frame):
        raise ConfigError(f"controller.end_effector_frame: unknown frame {frame!r}")
    body = plant.GetFrameByName(frame).body()
    if body.index() == plant.world_body().index() or plant.IsAnchored(body):
        raise ConfigError(
            f"controller.end_effector_frame: {frame!r} does not move with the arm (it is fixed to the world); "
            f"name a frame on a moving link, e.g. 'iiwa_link_7'"
        )
    for i, hand in enumerate(s.hands):
        if hand.contact >= s.duration:
            raise ConfigError(
                f"hands[{i}].contact: {hand.contact!r} s is not before the end of the run "
                f"(duration {s.duration!r} s), so the hand never acts"
            )

    limits = joint_limits(plant)
    q0 = np.asarray(s.q0, dtype=float)
    for i, (lo, hi) in enumerate(zip(limits.lower, limits.upper)):
        if not lo <= q0[i] <= hi:
            raise ConfigError(f"q0[{i}]: {q0[i]!r} rad is outside the joint range [{lo}, {hi}]")

    for link in s.wall_field.extra_points:
        check_choice(f"wall_field.extra_points.{link}", link, LINK_NAMES, "link")
    for i, wall in enumerate(s.walls):
        for k, link in enumerate(wall.links):
            check_choice(f"walls[{i}].links[{k}]", link, LINK_NAMES, "link")

    jl = s.joint_limits
    lower, upper = jl.bounds(limits.lower, limits.upper)
    for i in range(7):
        if not lower[i] < upper[i]:
            raise ConfigError(f"joint_limits: lower limit {lower[i]} of joint {i + 1} is not below upper {upper[i]}")
        if lower[i] < limits.lower[i] or upper[i] > limits.upper[i]:
            raise ConfigError(
                f"joint_limits: limits of joint {i + 1} [{lower[i]}, {upper[i]}] exceed the model's range "
                f"[{limits.lower[i]}, {limits.upper[i]}]"
            )
    if s.simulated and jl.enabled:
        for i in range(7):
            if not lower[i] <= q0[i] <= upper[i]:
                raise ConfigError(
                    f"q0[{i}]: {q0[i]!r} rad is beyond the controller limits [{lower[i]:.4f}, {upper[i]:.4f}]"
                )

    for key, cartesian in (("pushes", CartesianPush), ("hands", CartesianHand)):
        for i, entry in enumerate(getattr(s, key)):
            if isinstance(entry, cartesian):
                check_choice(f"{key}[{i}].link", entry.link, LINK_NAMES, "link")
            else:
                check_choice(f"{key}[{i}].joint", entry.joint, JOINT_NAMES, "joint")

    for i, hand in enumerate(s.hands):  # a hand pulls no harder than a scripted push may push
        cap, unit = (MAX_PUSH_FORCE, "N") if isinstance(hand, CartesianHand) else (MAX_PUSH_TORQUE, "N m")
        if hand.max_force > cap:
            raise ConfigError(
                f"hands[{i}].max_force: {float(hand.max_force):.6g} {unit} is more than a push may "
                f"apply ({cap:g} {unit})"
            )

    from drake_energy_ctrl.robot.kinematics import RobotKinematics

    kin = RobotKinematics(plant, LINK_NAMES, frame).compute(q0, np.zeros(7))
    _check_reach(s, kin)
    _check_envelope(s, plant, kin)

    # A start pose with a constrained point behind a wall would be pushed
    # through the robot's own links: refuse it.
    if s.simulated and s.walls:
        shapes = wall_shapes(s)
        for wall, links in shapes:
            idx = np.array([LINK_NAMES.index(name) for name in links])
            d, _ = wall.distance_and_direction(kin.p_WL[idx])
            for name, dist in zip(links, d):
                if dist <= 0:
                    raise ConfigError(
                        f"q0: the origin of {name} starts {-dist:.3f} m behind wall {wall.name!r}; "
                        "choose a start pose on the allowed side"
                    )
        if s.tool is not None:  # the TCP first: its message names the tool's own frame
            _check_tcp_start(s, plant, q0, shapes)
        body = _start_body_distances(s, kin, shapes)
        for (w, name), dist in body.items():
            if dist <= 0:
                raise ConfigError(
                    f"q0: the body of {name} starts {-1e3 * dist:.1f} mm into wall {shapes[w][0].name!r} "
                    "(contact: body); choose a start pose with every link clear of it"
                )
        _check_start_energy(s, kin, shapes, body)


def _check_tcp_start(s, plant, q0, shapes) -> None:
    """A tool's TCP is a constrained point of link 7: refuse a start pose with it behind a wall acting on link 7."""
    context = plant.CreateDefaultContext()
    plant.SetPositions(context, q0)
    p_WT = plant.GetFrameByName(s.tool.tcp.name).CalcPoseInWorld(context).translation()
    for wall, links in shapes:
        if LINK_NAMES[-1] in links:
            (dist,), _ = wall.distance_and_direction(p_WT[None, :])
            if dist <= 0:
                raise ConfigError(
                    f"q0: the tool's TCP {s.tool.tcp.name!r} starts {-dist:.3f} m behind wall {wall.name!r}; "
                    "choose a start pose on the allowed side"
                )


def _start_body_distances(s, kin, shapes) -> dict:
    """{(wall index, link name): signed distance of the link's capsule, m} for the walls in body contact."""
    out = {}
    body = [w.contact_mode(s.wall_field) == "body" for w in s.walls]
    if not any(body):
        return out
    from drake_energy_ctrl.robot.body_geometry import link_capsules

    capsules = link_capsules(s.tool)
    a, b = capsules.in_world(kin.p_WL, kin.R_WL)
    for w, ((shape, links), on) in enumerate(zip(shapes, body)):
        if not on:
            continue
        d = shape.capsule_distance(a, b, capsules.radius)[0]
        for k, c in enumerate(capsules.capsules):
            if LINK_NAMES[c.link_index] in links:
                key = (w, c.name)
                out[key] = min(out.get(key, np.inf), float(d[k]))
    return out


def _check_start_energy(s, kin, shapes, body=None) -> None:
    """Refuse a start pose so close to walls that their fields alone would hand the robot more than E_max.

    The fields are outside the energy bound (eq. 10 scales the spring only): a
    link that starts 5 mm from a Table I wall is kicked out with about 5 J,
    2.5 x E_max.  The message says how far each link must start.
    """
    from drake_energy_ctrl.constraints.potential import wall_potential

    f, e_max = s.wall_field, s.controller.E_max
    total, worst = 0.0, None
    for w, (wall, (shape, links)) in enumerate(zip(s.walls, shapes)):
        l = wall.stiffness if wall.stiffness is not None else f.stiffness
        x = wall.activation_distance if wall.activation_distance is not None else f.activation_distance
        if body and any(key[0] == w for key in body):
            pairs = [(name, dist) for (i, name), dist in body.items() if i == w]
        else:
            idx = np.array([LINK_NAMES.index(name) for name in links])
            pairs = zip(links, shape.distance_and_direction(kin.p_WL[idx])[0])
        for name, dist in pairs:
            v = wall_potential(dist, x, l, f.gamma, f.d_min)
            total += v
            if v > 0 and (worst is None or v > worst[0]):
                worst = (v, name, shape.name, float(dist), l, x)
    if total > e_max:
        v, name, wall_name, dist, l, x = worst
        lo, hi = dist, x  # the distance where this pair alone holds E_max, by bisection
        for _ in range(60):
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if wall_potential(mid, x, l, f.gamma, f.d_min) > e_max else (lo, mid)
        raise ConfigError(
            f"q0: the wall fields hold {total:.3g} J at the start pose, more than E_max = {e_max:g} J "
            f"({name} starts {1e3 * dist:.1f} mm from wall {wall_name!r}); start it at least {1e3 * hi:.1f} mm away"
        )


def wall_shapes(s) -> list:
    """The scenario's walls as ``(Wall, link names)`` pairs, built by each wall's shape.

    Raises ``ConfigError`` naming ``walls[i].shape.<field>`` for a shape that
    does not validate (e.g. corners that are not a planar rectangle).
    """
    out = []
    for i, w in enumerate(s.walls):
        with within(f"walls[{i}].shape"):
            w.shape.validate(w.name)
        out.append((w.shape.build(w.name), list(w.links)))
    return out


#: How far beyond the arm's stretched length a waypoint may lie, m: a desired pose just out of reach is a
#: spring pulling a stretched arm (shipped scenario 1 goes 67 mm beyond, behind its walls); farther is a typo.
REACH_TOLERANCE = 0.1


def _check_reach(s, kin) -> None:
    """Refuse a waypoint farther from the shoulder than the arm's stretched length (the sum of its link
    lengths from link 2's origin to E: an upper bound of the reach) plus :data:`REACH_TOLERANCE`."""
    p = kin.p_WL
    shoulder = p[1]  # link 2's origin lies on joint 1's axis: it does not move
    reach = float(sum(np.linalg.norm(p[k + 1] - p[k]) for k in range(1, len(p) - 1)))
    reach += float(np.linalg.norm(kin.X_WE.translation() - p[-1]))
    for i, wp in enumerate(s.trajectory.waypoints):
        far = float(np.linalg.norm(np.asarray(wp.position, dtype=float) - shoulder))
        if far > reach + REACH_TOLERANCE:
            raise ConfigError(
                f"trajectory.waypoints[{i}].position: {far:.3f} m from the shoulder (link 2's origin), "
                f"beyond the arm's reach of {reach:.3f} m (by more than {REACH_TOLERANCE:g} m)"
            )


def scenario_envelope(s, plant=None, kin=None):
    """The envelope (``control.envelope.Envelope``) of scenario ``s`` at its start pose."""
    from drake_energy_ctrl.constraints import JointLimitParameters
    from drake_energy_ctrl.control.envelope import Envelope, joint_envelope, wall_envelope

    plant = plant if plant is not None else make_controller_plant(s.tool)
    if kin is None:
        from drake_energy_ctrl.robot.kinematics import RobotKinematics

        kin = RobotKinematics(plant, LINK_NAMES, s.controller.end_effector_frame).compute(
            np.asarray(s.q0, dtype=float), np.zeros(7)
        )
    model = joint_limits(plant)
    jl, f = s.joint_limits, s.wall_field
    braking = jl.braking if jl.enabled else 0.0
    env = Envelope(E_max_J=float(s.controller.E_max), braking=float(braking), wall_braking=float(f.braking))
    for (shape, links), wall in zip(wall_shapes(s), s.walls):
        x = wall.activation_distance if wall.activation_distance is not None else f.activation_distance
        l = wall.stiffness if wall.stiffness is not None else f.stiffness
        if l == 0.0:
            continue
        env.walls.append(
            wall_envelope(
                shape,
                [LINK_NAMES.index(n) for n in links],
                kin,
                model.effort,
                float(x),
                float(l),
                float(f.gamma),
                float(f.d_min),
                LINK_NAMES,
                braking=float(f.braking),
            )
        )
    if jl.enabled and jl.omega > 0.0:
        lower, upper = jl.bounds(model.lower, model.upper)
        limits = JointLimitParameters(lower, upper, jl.activation_lower, jl.activation_upper, jl.omega, jl.dq_min)
        env.joints = joint_envelope(limits, model.effort, kin.M, braking)
    return env


def _check_envelope(s, plant, kin) -> None:
    """Refuse the settings no field can hold even at rest (module docstring)."""
    env = scenario_envelope(s, plant, kin)
    for i, (wall, w) in enumerate(zip([w for w in s.walls], env.walls)):
        field = "stiffness" if wall.stiffness is not None else None
        where = f"walls[{i}].stiffness" if field else "wall_field.stiffness"
        if w.d_sat_m > 0.5 * w.activation_m:
            raise ConfigError(
                f"{where}: wall {w.name!r}'s force reaches the drives' {w.F_drive_N:.0f} N at {w.link} already "
                f"{1e3 * w.d_sat_m:.1f} mm from it, in the outer half of its {1e3 * w.activation_m:.0f} mm zone; "
                f"lower the stiffness"
            )
    for w in sorted(env.walls, key=lambda w: w.E_stop_J):  # the weakest wall named first
        if s.controller.E_max > w.E_stop_J:
            raise ConfigError(
                f"controller.E_max: {s.controller.E_max:g} J is more than wall {w.name!r} can stop "
                f"({w.E_stop_J:.3g} J at {w.link}, the drives saturating at {1e3 * w.d_sat_m:.1f} mm); lower E_max, "
                f"widen the wall's activation distance or raise wall_field.braking"
            )
    for j in env.joints:
        if s.controller.E_max > j.E_stop_J:
            raise ConfigError(
                f"controller.E_max: {s.controller.E_max:g} J is more than the limits of joint {j.joint} can stop "
                f"({j.E_stop_J:.3g} J); lower E_max or raise joint_limits.braking"
            )
