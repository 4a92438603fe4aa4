# A sudden obstacle: the same ball appears in the path 0.5 s after the start, unknown before.
name: sudden
description: Obstacle appearing in the path at t = 0.5 s
arrangements: [bottle, cups]
modes: [full, robust]
goals: [[2, 0, -0.25]]
scenarios: [scenarios/sudden.yaml]
repeats: 3
duration: 10.0
mu_noise: 0.05
