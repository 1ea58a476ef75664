# Scenario 1 of the paper: multi Cartesian constraints (Figs. 2-4).
#
# The paper's geometry, as the paper ran it: the walls act on the link-frame
# origins (wall_field.contact: origins) and stand where the paper puts them.
# `drake-energy-ctrl reproduce` runs the paper's controller (and the one with
# zone damping) on this file; the shipped scenario of the same name in
# diagrams/ keeps the arm's body out of the walls (contact: body), for which
# its walls stand further out (README, "Body contact vs link origins").
#
# Every field not written here keeps its default (Table I of the paper); see
# drake_energy_ctrl/config/scenario.py for all fields with their units.
name: scenario1_multi_wall
description: >
  The end effector (the iiwa_link_7 origin) tracks a 20 s pose trajectory that
  rises behind the horizontal wall C2 (z = 0.9 m), runs along it into the
  corner it forms with the vertical wall C1 (x = 0.5 m), where both walls act
  at once, goes down out of C2 while still behind C1, and returns to the start,
  pausing against each wall. Peak speed 0.13 m/s. Both walls act on all seven links. The claims:
  no constrained point crosses a wall, E_total stays below E_max, the end
  effector returns to the trajectory within 5 mm once it has left the walls,
  and the oscillation count (reported; the paper's controller rings at the
  walls in this model without joint friction, see docs/theory.md).
duration: 20.0
robot: !Sim           # or !Fri {...}, !Lcm {...}: the same controller on another station
  time_step: 0.001    # s, plant step = control period (FRI cycle)
# Start posture: forearm level, tool pointing forward; every link is outside
# the activation zones and every joint outside its limit zone.
q0: [0.0, -0.15, 0.0, -1.7, 0.0, 0.35, 0.0]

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

walls:
  # A rectangle's corners counter-clockwise seen from the allowed side (normal points
  # into it); allowed_point double-checks the side.
  - name: C1          # vertical wall at x = 0.5 m: restricts x
    shape: !Rectangle
      corners: [[0.5, -1.0, 0.0], [0.5, -1.0, 0.9], [0.5, 1.0, 0.9], [0.5, 1.0, 0.0]]
      allowed_point: [0.0, 0.0, 0.5]
  - name: C2          # horizontal wall at z = 0.9 m: restricts z
    shape: !Rectangle
      corners: [[0.5, -1.0, 0.9], [-1.0, -1.0, 0.9], [-1.0, 1.0, 0.9], [0.5, 1.0, 0.9]]
      allowed_point: [0.0, 0.0, 0.5]

joint_limits:
  margin: 0.05              # controller limits = model limits - 0.05 rad
  activation_lower: 0.2     # rad
  activation_upper: 0.2
  omega: 0.025
  braking: 0.0              # the speed-aware brake off: the paper's field (eqs. 23-24) alone

trajectory:           # positions of the iiwa_link_7 origin in W, m; orientation: the start one
  # Rest to rest between waypoints (peak speed 1.5 x the mean, at most 0.13 m/s);
  # the pauses let the oscillation count see the robot at rest against the walls.
  waypoints:
    - {time: 0.0, position: [0.416, 0.0, 0.718]}
    - {time: 1.0, position: [0.416, 0.0, 0.718]}
    - {time: 4.0, position: [0.416, 0.0, 0.98]}    # up, 8 cm behind C2
    - {time: 5.5, position: [0.416, 0.0, 0.98]}    # pause against C2
    - {time: 8.5, position: [0.60, 0.0, 0.98]}     # along C2 into the corner, 10 cm behind C1
    - {time: 10.5, position: [0.60, 0.0, 0.98]}    # pause in the corner: both walls act
    - {time: 13.5, position: [0.60, 0.0, 0.718]}   # down, out of C2, still behind C1
    - {time: 14.5, position: [0.60, 0.0, 0.718]}   # pause against C1
    - {time: 17.0, position: [0.416, 0.0, 0.718]}  # back out of C1; then hold until 20 s

figures: [fig3, fig4, overview]

logging:
  period: 0.0         # s; 0 = every control step

claims:
  - !MinWallDistance {}
  - !EnergyBound {slack: 0.01}
  - !TrackingOffset {walls: [C1, C2]}
  - !ReturnToDesired {walls: [C1, C2], tol: 0.005, bound: 5.0}
  - !Reversals {walls: [C1, C2], max_per_approach: 2}
