# A copy of scenarios/throw_*.yaml with 0.5 mm measurement noise (analysis of the authors filter).
# Projectile avoidance (paper §III-B, Fig. 1, 6, 7): a volleyball thrown head-on at the tray.
# The base starts at the authors' head-on home (-2, 1, 0), so the arm reaches toward the
# thrower, who stands 2.5 m in front of the tray (+x). Launched at tray height, the ball rises
# above 1 m about 80 ms later, when the controller first learns of it, and would reach the
# tray's collision sphere about 0.6 s after launch if the robot stood still.
description: Volleyball thrown head-on at the tray (0.5 mm measurement noise, motion-capture grade)
base_home: [-2.0, 1.0, 0.0]
projectiles:
  - name: ball
    radius: 0.1
    mass: 0.27
    launch_time: 0.0
    position: [2.5, 0.0, 0.0]
    velocity: [-3.33, 0.0, 3.7]
    visible_above: 1.0
    measurement_noise: 0.0005
    perturbation: {position: 0.05, velocity: 0.1}
