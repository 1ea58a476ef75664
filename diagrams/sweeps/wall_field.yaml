# Example sweep: wall stiffness x activation distance on scenario 1 of the paper.
#
#   drake-energy-ctrl sweep diagrams/sweeps/wall_field.yaml --out out/sweep_wall_field
#
# Each run is scenario 1 cut at 11 s: up behind C2, along it into the corner
# with C1 and the pause there, where both walls act at once. 3 x 3 = 9 runs.
name: wall_field
description: >
  Scenario 1 (Figs. 2-4) with the wall field's stiffness L and activation
  distance x varied around Table I (L = 10 N/m, x = 0.05 m): how close the
  links come to C1 and C2, the energy, the oscillation and the tracking error.
scenario: scenario1_multi_wall.yaml
duration: 11.0
parameters:
  - {path: wall_field.stiffness, grid: [5.0, 10.0, 20.0]}              # N/m
  - {path: wall_field.activation_distance, grid: [0.03, 0.05, 0.07]}   # m
seeds: [0]
metrics: [min_wall_distance, max_E_total, reversals, tracking_error, peak_torque, saturation_time]
