# Scenario 1 of the paper (Figs. 2-4) on a robot over FRI: the run of
# scenario1_multi_wall.yaml, with the station changed and nothing else.
#
# An overlay: every field not written here is the base file's (and there,
# every field not written keeps its default; see
# drake_energy_ctrl/config/scenario.py for all fields with their units).
# One field of it on the command line: --set robot.port=30251.
base: scenario1_multi_wall.yaml
name: scenario1_multi_wall_fri
description: >
  Scenario 1 over FRI: the walls, trajectory, gains and claims of
  scenario1_multi_wall.yaml, on a real iiwa or on the robot-side simulator.
# A real iiwa (set robot.host to the robot controller's address, KONI:
# 192.170.10.2) or the robot-side simulator:
# `drake-energy-ctrl fri-sim --scenario THIS_FILE`.
# A real robot starts where it stands: move it to q0 first (the trajectory
# is in world coordinates and starts at the q0 pose).
robot: !Fri
  host: 127.0.0.1     # the robot controller's IP address (fri-sim: loopback)
  port: 30200         # UDP port of the Sunrise app's FRIConfiguration
  send_period: 0.001  # s: the app's setSendPeriod(1), receive multiplier 1; fri-sim's plant step
