# Scenario 1's walls and trajectory with a gripper on the flange, its TCP as the end effector.
#
# Every field not written here keeps its default (Table I of the paper); see
# drake_energy_ctrl/config/scenario.py and drake_energy_ctrl/config/tool.py for
# all fields with their units.
name: scenario5_tool
description: >
  A two-finger gripper (1.0 kg, 0.15 m from the flange to the fingertips) on the
  flange; its tool centre point tool_tcp, between the fingertips, is the end
  effector. The TCP follows scenario 1's 20 s trajectory: up behind the
  horizontal wall C2 (z = 0.96 m), along it into the corner with the vertical
  wall C1 (x = 0.58 m), down out of C2 while still behind C1, and back, pausing
  against each wall. The gripper points forward at C1, so the TCP (a
  constrained point of link 7) is what reaches C1 first. The claims of
  scenario 1: no constrained point crosses a wall, E_total stays below E_max,
  the TCP returns to the trajectory within 5 mm once it has left the walls, and
  at most 2 reversals per approach.
duration: 20.0
robot: !Sim
  time_step: 0.001    # s
# Start posture: the TCP at scenario 1's start point [0.416, 0, 0.718] with the
# orientation scenario 1's link 7 starts with (the gripper pointing forward,
# 19 degrees down); found with Drake's InverseKinematics (q1 = q3 = q5 = q7 = 0).
q0: [0.0, -0.5865, 0.0, -1.8157, 0.0, 0.6708, 0.0]

tool:
  name: gripper
  mass: 1.0                                    # kg
  com: [0.0, 0.0, 0.055]                       # m, in the flange frame
  inertia: [0.00173, 0.00186, 0.00078, 0, 0, 0]  # kg m^2 about the com: Ixx, Iyy, Izz, Ixy, Ixz, Iyz
  collision:                                   # poses in the flange frame (z out of the flange)
    - !Cylinder {radius: 0.04, length: 0.08, xyz: [0, 0, 0.04]}          # housing, 0.8 kg
    - !Box {size: [0.02, 0.015, 0.07], xyz: [0.025, 0, 0.115]}          # finger, 0.1 kg
    - !Box {size: [0.02, 0.015, 0.07], xyz: [-0.025, 0, 0.115]}         # finger, 0.1 kg
  tcp: {name: tool_tcp, xyz: [0, 0, 0.15], rpy: [0, 0, 0]}             # between the fingertips

controller:           # Table I
  end_effector_frame: tool_tcp
  Kt: [[2000, 0, 0], [0, 2000, 0], [0, 0, 2000]]     # N/m
  Kr: [[100, 0, 0], [0, 100, 0], [0, 0, 100]]        # N m/rad
  E_max: 2.0          # J
  P_max: 0.5          # W

wall_field:
  stiffness: 10.0
  activation_distance: 0.05   # m
  gamma: 2.0
  # Zone damping (README, "Choices and where the physics disagrees with the paper"):
  # the gripper's three shapes and links 5-7 rub along C1 together; without it the
  # fingers ring at C1 (5 reversals, bound 2).
  zone_damping: 400.0         # N s/m

walls:                # scenario 1's, acting on all seven links and the TCP
  - name: C1
    shape: !Rectangle
      corners: [[0.58, -1.0, 0.0], [0.58, -1.0, 0.96], [0.58, 1.0, 0.96], [0.58, 1.0, 0.0]]
      allowed_point: [0.0, 0.0, 0.5]
  - name: C2
    shape: !Rectangle
      corners: [[0.58, -1.0, 0.96], [-1.0, -1.0, 0.96], [-1.0, 1.0, 0.96], [0.58, 1.0, 0.96]]
      allowed_point: [0.0, 0.0, 0.5]

joint_limits:
  margin: 0.05
  activation_lower: 0.2
  activation_upper: 0.2
  omega: 0.025

trajectory:           # positions of the TCP in W, m; orientation: the start one
  waypoints:
    - {time: 0.0, position: [0.416, 0.0, 0.718]}
    - {time: 1.0, position: [0.416, 0.0, 0.718]}
    - {time: 4.0, position: [0.416, 0.0, 1.02]}    # up, 6 cm behind C2
    - {time: 5.5, position: [0.416, 0.0, 1.02]}
    - {time: 8.5, position: [0.66, 0.0, 1.02]}     # along C2 into the corner, 8 cm behind C1
    - {time: 10.5, position: [0.66, 0.0, 1.02]}
    - {time: 13.5, position: [0.66, 0.0, 0.718]}   # down, out of C2, still behind C1
    - {time: 14.5, position: [0.66, 0.0, 0.718]}
    - {time: 17.0, position: [0.416, 0.0, 0.718]}  # back out of C1; then hold until 20 s

figures: [fig3, fig4, overview]

logging:
  period: 0.0

claims:
  - !MinWallDistance {}
  - !EnergyBound {slack: 0.01}
  - !TrackingOffset {walls: [C1, C2]}
  - !ReturnToDesired {walls: [C1, C2], tol: 0.005, bound: 5.0}
  - !Reversals {walls: [C1, C2], max_per_approach: 2}
  # Every link's collision geometry (and the tool's) clear of every wall it is subject to (judged from q).
  - !MinBodyDistance {}
