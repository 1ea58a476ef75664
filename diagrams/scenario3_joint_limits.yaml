# Scenario 3 of the paper: joint-limit avoidance in a compliant state (Fig. 7).
#
# Every field not written here keeps its default (Table I of the paper); see
# drake_energy_ctrl/config/scenario.py for all fields with their units, and
# scripts/design_scenarios.py for how the start pose and the hand paths were
# picked on the model.
name: scenario3_joint_limits
description: >
  The controller holds the start pose (automatic mode, Table I gains, no
  walls). At 1.0 s a person's hand grips the end effector and drags it 0.2 m
  down at 0.1 m/s (force capped at 60 N): the spring stores E_max and
  lambda falls to about 0.05, the compliant state of the paper. At 3.0 s
  three more hands turn joints 2, 4 and 6 towards their upper limits at
  0.25 rad/s, each with at most 20 N m (spring-damper 100 N m/rad,
  5 N m s/rad), while the first hand holds the end effector: from the start
  pose (joints 2, 4, 6 at 1.544 rad, 0.5 rad from their controller limits
  2.044 rad) to where they meet tau_JLA (about 0.09 rad from the limits) the
  end effector moves the 0.2 m the first hand dragged it. All three joints are
  inside their 0.2 rad activation zones together for about 7 s; every hand
  lets go at 11.5 s. The claims (the paper's section IV): no joint passes its
  controller limit (the model's limit less 0.05 rad) and none touches the
  hard stop; all three zones active together for at least 4 s; no
  oscillation (reversals with 0.01 rad hysteresis, at most 2 per approach).
  Also checked: E_total stays below E_max.
duration: 14.0
robot: !Sim {time_step: 0.001}
# Joints 2, 4, 6 0.5 rad from their upper controller limits; the end effector
# at (0.471, -0.158, 0.722) m.
q0: [0.0, 1.5444, 0.5, 1.5444, 0.5, 1.5444, 0.0]

controller:           # Table I
  Kt: [[2000, 0, 0], [0, 2000, 0], [0, 0, 2000]]     # N/m
  Kr: [[100, 0, 0], [0, 100, 0], [0, 0, 100]]        # N m/rad
  E_max: 2.0          # J
  P_max: 0.5          # W

joint_limits:
  margin: 0.05              # controller limits = model limits - 0.05 rad
  activation_lower: 0.2     # rad
  activation_upper: 0.2
  omega: 0.025
  zone_damping: 0.0         # N m s/rad; 0 = the paper's controller

hands:
  # To where the end effector is with joints 2, 4, 6 0.08 rad inside their limits.
  - !CartesianHand {name: hand_ee, link: iiwa_link_7, path: [[0.4236, -0.1439, 0.5304]],
     speed: 0.1, max_force: 60.0, contact: 1.0, release: 11.5}
  # Targets beyond the hard stops (2.094 rad): each hand presses with its cap.
  - !JointHand {name: hand_joint2, joint: iiwa_joint_2, path: [2.25], speed: 0.25, max_force: 20.0,
     contact: 3.0, release: 11.5}
  - !JointHand {name: hand_joint4, joint: iiwa_joint_4, path: [2.25], speed: 0.25, max_force: 20.0,
     contact: 3.0, release: 11.5}
  - !JointHand {name: hand_joint6, joint: iiwa_joint_6, path: [2.25], speed: 0.25, max_force: 20.0,
     contact: 3.0, release: 11.5}

figures: [fig4, fig7, overview]

claims:
  - !JointLimits {}
  - !SimultaneousActivity {joints: [2, 4, 6], min_duration: 4.0}
  - !Reversals {joints: [2, 4, 6], max_per_approach: 2}
  - !EnergyBound {slack: 0.01}
