# Projectile avoidance (paper §III-B, Fig. 1, 6, 7): a volleyball thrown head-on at the tray,
# from 2.5 m in front of it (-y, away from the robot). It rises above 1 m about 30 ms after
# launch, when the controller first learns of it, and would reach the tray's collision sphere
# about 0.65 s later if the robot stood still.
description: Volleyball thrown head-on at the tray
projectiles:
  - name: ball
    radius: 0.1
    mass: 0.27
    launch_time: 0.0
    position: [0.0, -2.5, 0.5]
    velocity: [0.0, 3.33, 3.1]
    visible_above: 1.0
    measurement_noise: 0.005
    perturbation: {position: 0.05, velocity: 0.1}
