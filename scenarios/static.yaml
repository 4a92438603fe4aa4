# A static spherical obstacle in the tray's straight path toward goal (2, 0, -0.25):
# `upright plan --scenario scenarios/static.yaml --goal 2,0,-0.25` must plan around it.
description: One ball between the home tray position and the goal
obstacles:
  - name: ball
    position: [1.5, 1.17, 0.9]    # world frame [m]; the tray starts at (0.51, 1.17, 0.73)
    radius: 0.2
