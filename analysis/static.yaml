# A static obstacle in the straight path to goal (2, 0, -0.25): bottle and cups, full and
# robust constraints, 3 repeats with seeded friction perturbations.
name: static
description: Static obstacle between start and goal
arrangements: [bottle, cups]
modes: [full, robust]
goals: [[2, 0, -0.25]]
scenarios: [scenarios/static.yaml]
repeats: 3
duration: 10.0
mu_noise: 0.05
