# Scenario 4: manual guidance (the paper's abstract and section V).
#
# The paper's geometry, as the paper ran it: the walls act on the link-frame
# origins (wall_field.contact: origins) and stand where the paper puts them.
# `drake-energy-ctrl reproduce` runs the paper's controller (and the one with
# zone damping) on this file; the shipped scenario of the same name in
# diagrams/ keeps the arm's body out of the walls (contact: body), for which
# its walls stand further out (README, "Body contact vs link origins").
#
# Every field not written here keeps its default (Table I of the paper); see
# drake_energy_ctrl/config/scenario.py for all fields with their units, and
# scripts/design_scenarios.py for how the hand paths were picked on the model.
name: scenario4_manual_guidance
description: >
  Manual guidance: the desired pose follows the robot, so the motion spring
  stores nothing and pulls nowhere, while the walls C1 (x = 0.5 m) and C2
  (z = 0.9 m) of scenario 1, the joint limits, the damping injection and the
  Coriolis compensation stay active. From scenario 1's start pose a person's
  hand grips the end effector at 1.0 s, moves it 0.2 m along y at 0.1 m/s
  (nothing restricts that: the force it needs is what "freely movable"
  measures) and then 0.15 m along x, 66 mm behind C1, pressing with at most
  50 N; it lets go at 6.5 s (over 0.5 s). At 7.5 s a hand turns joint 4
  towards its lower limit (target -2.3 rad, beyond the hard stop) at
  0.25 rad/s with at most 20 N m, and lets go at 12.0 s. The claims
  (the paper's section IV: walls and joint limits hold exactly as in scenarios 1-3
  while the robot is otherwise freely movable): no constrained point crosses
  a wall; the end effector's sigma at C1 rises once it is inside 0.05 m; no
  joint passes its controller limit or touches the hard stop; no oscillation
  at the wall or the joint limit (reversals, counted throughout since the
  desired pose follows the robot); E_total stays below E_max; and where no
  constraint acts the hand moves the robot with at most 20 N and the spring
  stores nothing.
duration: 14.0
robot: !Sim {time_step: 0.001}
q0: [0.0, -0.15, 0.0, -1.7, 0.0, 0.35, 0.0]

controller:
  mode: manual_guidance   # the desired pose follows the robot: no spring
  E_max: 2.0              # J
  P_max: 0.5              # W
  damping_injection: printed   # eq. 15 as the paper prints it (the shipped controller: bounded)

wall_field:
  stiffness: 10.0             # L = 10 I3
  activation_distance: 0.05   # m
  gamma: 2.0
  zone_damping: 0.0           # N s/m; 0 = the paper's controller
  contact: origins            # the paper: the walls act on the link-frame origins
  braking: 0.0                # the speed-aware wall brake off: the paper's field (eqs. 16-22) alone

walls:
  - name: C1          # vertical wall at x = 0.5 m: restricts x
    shape: !Rectangle
      corners: [[0.5, -1.0, 0.0], [0.5, -1.0, 0.9], [0.5, 1.0, 0.9], [0.5, 1.0, 0.0]]
      allowed_point: [0.0, 0.0, 0.5]
  - name: C2          # horizontal wall at z = 0.9 m: restricts z
    shape: !Rectangle
      corners: [[0.5, -1.0, 0.9], [-1.0, -1.0, 0.9], [-1.0, 1.0, 0.9], [0.5, 1.0, 0.9]]
      allowed_point: [0.0, 0.0, 0.5]

joint_limits:
  zone_damping: 0.0       # N m s/rad; 0 = the paper's controller
  braking: 0.0              # the speed-aware brake off: the paper's field (eqs. 23-24) alone

hands:
  - !CartesianHand {name: hand_ee, link: iiwa_link_7, path: [[0.0, 0.2, 0.0], [0.15, 0.2, 0.0]],
     relative: true, speed: 0.1, max_force: 50.0, contact: 1.0, release: 6.5, release_ramp: 0.5}
  - !JointHand {name: hand_joint4, joint: iiwa_joint_4, path: [-2.3], speed: 0.25, max_force: 20.0,
     contact: 7.5, release: 12.0, release_ramp: 0.5}

figures: [fig3, fig4, fig7, overview]

claims:
  - !MinWallDistance {}
  - !SigmaRises {links: [iiwa_link_7], walls: [C1]}
  - !JointLimits {}
  - !Reversals {walls: [C1, C2], max_per_approach: 2, use_desired_mask: false}
  - !Reversals {joints: [4], max_per_approach: 2, use_desired_mask: false}
  - !EnergyBound {slack: 0.01}
  - !FreelyMovable {hands: [hand_ee], max_force: 20.0}
