# analysis/sudden.yaml (an obstacle appearing in the path at 0.5 s) with solver piqp, the
# default before auto: failed updates and the largest compute time against the default's.
name: sudden_piqp
description: Obstacle appearing in the path at t = 0.5 s, solver piqp
arrangements: [bottle, cups]
modes: [full, robust]
goals: [[2, 0, -0.25]]
scenarios: [../scenarios/sudden.yaml]
repeats: 3
duration: 10.0
mu_noise: 0.05
overrides: {solver: piqp}
