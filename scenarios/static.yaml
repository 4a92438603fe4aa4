# A static spherical obstacle in the tray's straight path toward goal (2, 0, -0.25):
# `upright plan --scenario scenarios/static.yaml --goal 2,0,-0.25` must plan around it.
description: One ball between the home tray position and the goal
obstacles:
  - name: ball
    position: [0.2, -0.5, 0.5]   # world frame [m]; the tray starts near (-0.83, -0.50, 0.41)
    radius: 0.2
