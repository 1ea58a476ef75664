"""How the start poses and hand paths of scenarios 2-4 were picked, on the real model.

Run ``python scripts/design_scenarios.py`` to print, for each scenario, the
configurations found with Drake's ``InverseKinematics`` (on the simulated
plant with its SceneGraph, so that self-collision is checked), the link
positions there, the distance between the closest pair of links, and the hand
waypoints that the scenario files use.  The numbers in ``diagrams/*.yaml``
were copied from this output (rounded).

Scenario 2: with the forearm along the axis of joint 2 (q3 = pi/2,
q4 = -pi/2), links 4, 6 and 7 lie on one line parallel to that axis, so
turning joint 2 lowers all three together: a person pushing the three links
down moves the arm about one joint, and all three reach C3 (z = 0.2 m) at
once.  The elbow height is 0.3405 + 0.3995 cos(q2): the links are at 0.349 m
for q2 = 1.55 and would touch C3 at q2 = 1.94.

Scenario 3: a collision-free configuration q_lim with joints 2, 4 and 6
0.08 rad inside their upper controller limits (about where a 20 N m hand
meets tau_JLA), and the start q0 with those three joints turned 0.42 rad
back (0.5 rad from the limits, outside their 0.2 rad zones): from q0 to
q_lim the end effector moves 0.2 m, mostly down.  The end-effector hand
drags it towards p_E(q_lim) (0.2 m off the desired pose, lambda falls), then
the joint hands turn joints 2, 4, 6 towards their limits, a motion that keeps
the end effector where the end-effector hand holds it.

Scenario 4: scenario 1's start pose; the end-effector hand drags the end
effector 0.2 m along y (no constraint acts: the force needed is what
"freely movable" measures), then 0.15 m along x into C1 (x = 0.5 m, 84 mm
ahead); later a joint hand turns joint 4 towards its lower limit (0.34 rad
away).
"""

from __future__ import annotations

import numpy as np

from pydrake.math import RigidTransform
from pydrake.multibody.inverse_kinematics import InverseKinematics
from pydrake.multibody.plant import AddMultibodyPlant, MultibodyPlantConfig
from pydrake.solvers import Solve
from pydrake.systems.framework import DiagramBuilder

from drake_energy_ctrl.robot.model import LINK_NAMES, add_iiwa, joint_limits

MARGIN = 0.05  # controller limits = model limits - 0.05 rad


def make_plant():
    builder = DiagramBuilder()
    plant, _ = AddMultibodyPlant(MultibodyPlantConfig(time_step=0.001), builder)
    add_iiwa(plant)
    plant.Finalize()
    diagram = builder.Build()
    context = diagram.CreateDefaultContext()
    return diagram, plant, context, plant.GetMyMutableContextFromRoot(context)


def link_positions(plant, plant_context, q) -> np.ndarray:
    plant.SetPositions(plant_context, q)
    return np.array([plant.EvalBodyPoseInWorld(plant_context, plant.GetBodyByName(n)).translation() for n in LINK_NAMES])


def closest_links(plant, plant_context, q) -> tuple[float, str, str]:
    plant.SetPositions(plant_context, q)
    query = plant.get_geometry_query_input_port().Eval(plant_context)
    inspector = query.inspector()
    pairs = query.ComputeSignedDistancePairwiseClosestPoints(1.0)
    best = min(pairs, key=lambda p: p.distance)
    return (best.distance, inspector.GetName(inspector.GetFrameId(best.id_A)),
            inspector.GetName(inspector.GetFrameId(best.id_B)))


def solve_ik(plant, plant_context, q_guess, *, ee_position=None, fixed=None, min_distance=0.03, tol=1e-4):
    """q near ``q_guess`` with the link-7 origin at ``ee_position`` and the joints of ``fixed`` (index: value)."""
    ik = InverseKinematics(plant, plant_context)
    q = ik.q()
    prog = ik.get_mutable_prog()
    world = plant.world_frame()
    if ee_position is not None:
        p = np.asarray(ee_position, dtype=float)
        ik.AddPositionConstraint(plant.GetFrameByName("iiwa_link_7"), np.zeros(3), world, p - tol, p + tol)
    lo, hi = plant.GetPositionLowerLimits() + MARGIN, plant.GetPositionUpperLimits() - MARGIN
    for i in range(7):
        if fixed and i in fixed:
            prog.AddBoundingBoxConstraint(fixed[i], fixed[i], q[i])
        else:
            prog.AddBoundingBoxConstraint(lo[i] + 0.25, hi[i] - 0.25, q[i])  # outside the joint zones
    ik.AddMinimumDistanceLowerBoundConstraint(min_distance)
    prog.AddQuadraticErrorCost(np.eye(7), np.asarray(q_guess, dtype=float), q)
    prog.SetInitialGuess(q, np.asarray(q_guess, dtype=float))
    result = Solve(prog)
    if not result.is_success():
        raise RuntimeError(f"IK failed from {q_guess}")
    return result.GetSolution(q)


def show(name, plant, plant_context, q):
    p = link_positions(plant, plant_context, q)
    d, a, b = closest_links(plant, plant_context, q)
    print(f"{name}: q = {np.round(q, 4).tolist()}")
    for i in (3, 5, 6):
        print(f"    {LINK_NAMES[i]} at {np.round(p[i], 4).tolist()}")
    print(f"    closest links: {a} / {b}, {1000 * d:.1f} mm")
    return p


def scenario2(plant, plant_context):
    print("scenario 2 (C3 at z = 0.2 m on links 4, 6, 7)")
    q0 = np.array([0.0, 1.55, np.pi / 2, -np.pi / 2, 0.0, 0.0, 0.0])
    show("q0 (start)", plant, plant_context, q0)
    q_low = q0.copy()
    q_low[1] = 2.0
    p = show("q2 = 2.0 (links 26 mm behind C3's plane; the hands' targets go 10 cm behind it)", plant, plant_context, q_low)
    for i in (3, 5, 6):
        print(f"    hand path for {LINK_NAMES[i]}: [{p[i][0]:.3f}, {p[i][1]:.3f}, 0.10]")


def scenario3(plant, plant_context):
    print("scenario 3 (joints 2, 4, 6 towards their limits, end effector 0.2 m off)")
    upper = joint_limits(plant).upper - MARGIN
    guess = np.array([0.0, 1.9, 0.5, 1.9, 0.5, 1.9, 0.0])
    fixed = {1: upper[1] - 0.08, 3: upper[3] - 0.08, 5: upper[5] - 0.08}
    q_lim = solve_ik(plant, plant_context, guess, fixed=fixed)  # collision-free, >= 30 mm between links
    p_lim = show("q_lim (joints 2, 4, 6 0.08 rad inside their upper limits)", plant, plant_context, q_lim)
    q0 = q_lim.copy()
    q0[[1, 3, 5]] -= 0.42  # 0.5 rad from the limits, 0.3 rad outside their zones
    p0 = show("q0 (start: joints 2, 4, 6 turned 0.42 rad back)", plant, plant_context, q0)
    print(f"    end effector moves {1000 * np.linalg.norm(p_lim[6] - p0[6]):.0f} mm from q0 to q_lim")
    print(f"    end-effector hand path: [[{p_lim[6][0]:.4f}, {p_lim[6][1]:.4f}, {p_lim[6][2]:.4f}]]")


def scenario4(plant, plant_context):
    print("scenario 4 (manual guidance: end effector into C1, joint 4 towards its lower limit)")
    q0 = np.array([0.0, -0.15, 0.0, -1.7, 0.0, 0.35, 0.0])
    p0 = show("q0 (scenario 1's start)", plant, plant_context, q0)
    print(f"    C1 (x = 0.5 m) is {1000 * (0.5 - p0[6][0]):.0f} mm ahead of the end effector; joint 4 is "
          f"{q0[3] - (joint_limits(plant).lower[3] + MARGIN):.3f} rad from its lower controller limit")
    q_end = q0.copy()
    q_end[3] = joint_limits(plant).lower[3] + MARGIN + 0.09
    show("joint 4 0.09 rad from its limit (where 20 N m meets tau_JLA)", plant, plant_context, q_end)


def main():
    _, plant, _, plant_context = make_plant()
    np.set_printoptions(precision=4, suppress=True)
    scenario2(plant, plant_context)
    print()
    scenario3(plant, plant_context)
    print()
    scenario4(plant, plant_context)


if __name__ == "__main__":
    main()
