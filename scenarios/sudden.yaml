# A sudden obstacle (paper §III-B): while the tray moves toward goal (2, 0, -0.25), a sphere
# appears in its path 0.5 s after the start; the controller learns of it only then.
description: A ball appears in the tray's path at t = 0.5 s
sudden:
  - name: ball
    radius: 0.2
    position: null
    moves_to: [1.5, 1.17, 0.9]
    at: 0.5
