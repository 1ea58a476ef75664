# Around a wall's edge: the end effector goes past the edge of a finite wall,
# behind it, and slides into the wall's extent from behind.
name: edge_wrap
description: >
  A vertical rectangle F (x = 0.5 m, y from -0.6 m to -0.05 m) stands in front
  of the start pose. The end effector (the iiwa_link_7 origin) moves sideways
  past F's edge, forward behind F's plane (3 cm behind it, outside its extent),
  and then sideways into F's extent from behind, where F's back face holds it;
  then back the same way. Links 5-7 go around the edge with it. The claims: no
  constrained point crosses F (a point behind F is on its back face, so its
  distance stays positive), and E_total stays below E_max.
duration: 16.0
q0: [0.0, -0.15, 0.0, -1.7, 0.0, 0.35, 0.0]
# The side rule for points (the link origins, the paper's contact): F stands
# 10 mm from the bodies of links 6 and 7 at this start pose, so in body contact
# its field alone would hold more than E_max there.  The same rule for link
# bodies (capsules) is swept around every edge and corner in
# tests/test_capsule_distance.py.
wall_field: {contact: origins}
walls:
  - name: F
    shape: !Rectangle
      corners: [[0.5, -0.6, 0.3], [0.5, -0.6, 1.1], [0.5, -0.05, 1.1], [0.5, -0.05, 0.3]]
      allowed_point: [0.0, 0.0, 0.5]
trajectory:
  waypoints:
    - {time: 0.0, position: [0.416, 0.0, 0.718]}
    - {time: 1.0, position: [0.416, 0.0, 0.718]}
    - {time: 3.0, position: [0.416, 0.1, 0.718]}    # sideways, past F's edge (y = -0.05)
    - {time: 5.0, position: [0.53, 0.1, 0.718]}     # forward: 3 cm behind F's plane, outside its extent
    - {time: 8.0, position: [0.53, -0.2, 0.718]}    # sideways into F's extent from behind
    - {time: 10.0, position: [0.53, -0.2, 0.718]}   # held there
    - {time: 12.0, position: [0.53, 0.1, 0.718]}    # back out past the edge
    - {time: 14.0, position: [0.416, 0.1, 0.718]}   # back in front of F
    - {time: 15.0, position: [0.416, 0.0, 0.718]}
figures: [fig3, fig4, overview]
claims:
  - !MinWallDistance {}
  - !EnergyBound {slack: 0.01}
  # Every link's collision geometry clear of every wall it is subject to (judged from q).
  - !MinBodyDistance {}
