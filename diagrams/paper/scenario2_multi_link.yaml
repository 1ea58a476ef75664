# Scenario 2 of the paper: multiple link restriction (Figs. 5-6).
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
# scripts/design_scenarios.py for how the start pose and the hand paths were
# picked on the model.
name: scenario2_multi_link
description: >
  Three people's hands push links 4, 6 and 7 of the iiwa down onto the
  horizontal wall C3 (z = 0.2 m, acting on links 4, 6 and 7 only; the paper's
  0.1 m is out of link 4's reach, see docs/theory.md) at the same
  time, while the controller holds the start pose (automatic mode, Table I).
  The arm starts with its forearm along the axis of joint 2 (q3 = pi/2,
  q4 = -pi/2), so links 4, 6 and 7 lie on one line 0.35 m above the floor
  and go down together as joint 2 turns. The hands grip at 1.0, 1.2 and
  1.4 s and lower their targets at 0.05 m/s to 10 cm behind C3, each pressing
  with at most 50 N (spring-damper 1000 N/m, 50 N s/m); the motion spring
  gives way once it stores E_max, the links enter C3's 50 mm activation zone
  and the wall field holds them about 25-30 mm in front of it. All three are
  inside the zone together for about 5.5 s; the hands let go at 9.0 s and the
  robot returns to its desired pose. The claims (the paper's section IV): none of
  links 4, 6, 7 crosses C3; each link's sigma rises once it is inside 0.05 m;
  after the release the end effector returns to within 5 mm of the desired
  pose within 5 s; E_total stays below E_max. Also checked: the setup itself
  (all three inside the zone together for at least 5 s) and the paper's
  "no oscillation" (section V; reversals with 1 mm hysteresis).
duration: 15.0
robot: !Sim {time_step: 0.001}
# Forearm along joint 2's axis: links 4, 6, 7 at (0.399, 0, 0.349),
# (0.399, 0.399, 0.349), (0.399, 0.48, 0.349) m; joint 2 is 0.49 rad from its
# controller limit, outside its zone (it enters it once the links are below
# z = 0.23 m: joint 2's limit field helps to hold link 4 up).
q0: [0.0, 1.55, 1.5708, -1.5708, 0.0, 0.0, 0.0]

controller:           # Table I
  Kt: [[2000, 0, 0], [0, 2000, 0], [0, 0, 2000]]     # N/m
  Kr: [[100, 0, 0], [0, 100, 0], [0, 0, 100]]        # N m/rad
  E_max: 2.0          # J
  P_max: 0.5          # W
  damping_injection: printed   # eq. 15 as the paper prints it (the shipped controller: bounded)

wall_field:
  stiffness: 10.0             # L = 10 I3
  activation_distance: 0.05   # m
  gamma: 2.0
  zone_damping: 0.0           # N s/m; 0 = the paper's controller
  contact: origins            # the paper: the walls act on the link-frame origins
  braking: 0.0                # the speed-aware wall brake off: the paper's field (eqs. 16-22) alone

joint_limits:
  braking: 0.0              # the speed-aware brake off: the paper's field (eqs. 23-24) alone

walls:
  - name: C3          # horizontal wall at z = 0.2 m: restricts z of links 4, 6, 7
    shape: !Rectangle
      corners: [[-1.0, -1.0, 0.2], [1.0, -1.0, 0.2], [1.0, 1.0, 0.2], [-1.0, 1.0, 0.2]]
      allowed_point: [0.0, 0.0, 0.5]
    links: [iiwa_link_4, iiwa_link_6, iiwa_link_7]

hands:
  # Each target runs from the link's position at contact to where the link
  # would be at q2 = 2.0 (x = 0.363 m), 10 cm behind C3; the hand presses with
  # its force cap once the wall holds the link.
  - !CartesianHand {name: hand_link4, link: iiwa_link_4, path: [[0.363, 0.0, 0.10]],
     speed: 0.05, max_force: 50.0, contact: 1.0, release: 9.0}
  - !CartesianHand {name: hand_link6, link: iiwa_link_6, path: [[0.363, 0.399, 0.10]],
     speed: 0.05, max_force: 50.0, contact: 1.2, release: 9.0}
  - !CartesianHand {name: hand_link7, link: iiwa_link_7, path: [[0.363, 0.48, 0.10]],
     speed: 0.05, max_force: 50.0, contact: 1.4, release: 9.0}

figures: [fig3, fig4, fig6, overview]

claims:
  - !MinWallDistance {links: [iiwa_link_4, iiwa_link_6, iiwa_link_7], walls: [C3]}
  - !SigmaRises {links: [iiwa_link_4, iiwa_link_6, iiwa_link_7], walls: [C3]}
  - !ReturnToDesired {release_time: 9.0, tol: 0.005, bound: 5.0}
  - !EnergyBound {slack: 0.01}
  # The setup: all three links inside C3's zone together (the paper: 5.5 s).
  - !SimultaneousActivity {links: [iiwa_link_4, iiwa_link_6, iiwa_link_7], walls: [C3], min_duration: 5.0}
  # The paper's conclusion (section V): no oscillation at the wall.
  - !Reversals {links: [iiwa_link_4, iiwa_link_6, iiwa_link_7], walls: [C3], max_per_approach: 2}
