"""Layer 2: the controller of eq. (2).

- ``terms``: one LeafSystem per torque term (motion spring, energy scaler, damping injector,
  wall fields, joint-limit field, compensation, the signed sum) and the term registry;
- ``controller``: the terms wired into one Diagram with the shared kinematics pass;
- ``command_hold``: the controller as a zero-order hold at its own period;
- ``desired_pose``: the desired end-effector pose (waypoints or a hand-held target).
"""
