# Projectile avoidance (paper §III-B, Fig. 7): 20 throws of a volleyball at the tray while the
# robot holds the bottle (robust constraints) still, half head-on and half from the side, from
# the authors' two homes. Each repeat's seed perturbs the launch point (5 cm) and velocity
# (0.1 m/s). 10 s runs; the shipped controller configuration.
name: projectile
description: 20 throws at the tray, bottle, robust (paper Fig. 7)
arrangements: [bottle]
modes: [robust]
goals: [[0, 0, 0]]
scenarios: [../scenarios/throw_front.yaml, ../scenarios/throw_side.yaml]
repeats: 10
duration: 10.0
seed: 100
