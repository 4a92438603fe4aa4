# A copy of scenarios/throw_*.yaml with 0.5 mm measurement noise (analysis of the authors filter).
# Projectile avoidance (paper §III-B): the same throw (from +x of the tray) with the base at the
# authors' side-on home (-1.5, 2.5, -π/2): the robot faces -y, so the ball comes from its left.
description: Volleyball thrown at the tray from the side (0.5 mm measurement noise, motion-capture grade)
base_home: [-1.5, 2.5, -1.5707963267948966]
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
