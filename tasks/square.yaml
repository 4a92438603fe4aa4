# A square of four waypoints 1.5 m a side, counter-clockwise from the tray's start, at its
# height; each reached once the tray has stayed within 3 cm of it for 1 s.
kind: waypoints
duration: 40.0   # [s]: the run's length when --duration is not given
description: square, 1.5 m a side
waypoints:
  - {position: [1.5, 0.0, 0.0], tolerance: 0.03, dwell: 1.0}
  - {position: [1.5, 1.5, 0.0], tolerance: 0.03, dwell: 1.0}
  - {position: [0.0, 1.5, 0.0], tolerance: 0.03, dwell: 1.0}
  - {position: [0.0, 0.0, 0.0], tolerance: 0.03, dwell: 1.0}
