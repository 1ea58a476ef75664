# Example tuning: the wall field of scenario 1 for the least tracking error with every
# safety claim held (no point behind a wall, E_total <= 1.01 E_max, no joint past its limit).
#
#   drake-energy-ctrl tune diagrams/sweeps/tune_wall_field.yaml --out out/tune_wall_field
#
# 2 seeds x (8 random candidates + up to 3 pattern-search rounds of 4): at most 42 runs of 11 s.
name: tune_wall_field
description: >
  Wall stiffness L and activation distance x of scenario 1 (cut at 11 s, the
  approach to C2 and the corner with C1), each seed starting from a start pose
  moved by up to 0.02 rad per joint.
scenarios: [scenario1_multi_wall.yaml]
duration: 11.0
seeds: [0, 1]
q0_noise: 0.02
parameters:
  - {path: wall_field.stiffness, low: 2.0, high: 40.0, log: true}      # N/m
  - {path: wall_field.activation_distance, low: 0.02, high: 0.08}      # m
objective: tracking_error
search: {samples: 8, seed: 0, refine_rounds: 3, step: 0.25}
