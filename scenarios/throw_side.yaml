# Projectile avoidance (paper §III-B): the same throw from the tray's side (+x).
description: Volleyball thrown at the tray from the side
projectiles:
  - name: ball
    radius: 0.1
    mass: 0.27
    launch_time: 0.0
    position: [2.5, 0.0, 0.5]
    velocity: [-3.33, 0.0, 3.1]
    visible_above: 1.0
    measurement_noise: 0.005
    perturbation: {position: 0.05, velocity: 0.1}
