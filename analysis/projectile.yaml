# Projectile avoidance (paper §III-B, Fig. 7): 20 throws of a volleyball at the tray while the
# robot holds the bottle (robust constraints) at its initial position, half head-on and half
# from the side. Each repeat's seed perturbs the launch point (5 cm) and velocity (0.1 m/s).
name: projectile
description: 20 throws at the tray, bottle, robust (paper Fig. 7)
arrangements: [bottle]
modes: [robust]
goals: [[0, 0, 0]]
scenarios: [scenarios/throw_front.yaml, scenarios/throw_side.yaml]
repeats: 10
duration: 3.0
seed: 100
