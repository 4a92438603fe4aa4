# Fig. 5 in MuJoCo (issue 25, analysis/README.md §Two engines): the grid, seeds and friction
# noise of fig5.yaml, the physics MuJoCo's (docs/design.md §Two physics engines).
# The paper's Fig. 5 (free space): three arrangements x four constraint modes x three goals,
# three repeats each (108 runs). Goals are offsets of the tray from its initial position, as
# in the authors' configuration files (the paper's text prints goal 3 as (0, 2, 0.25)); runs
# last 10 s; the report takes object error over the whole run and compute time over the first
# 6 s (the Fig. 5 caption). Repeats differ by a seeded 5% perturbation of the simulated
# friction coefficients (the planner keeps the nominal values), as real objects would.
name: fig5_mujoco
description: Object error and compute time in free space (paper Fig. 5), in MuJoCo
arrangements: [bottle, arch, cups]
modes: [none, upward, full, robust]
goals: [[-2, 1, 0], [2, 0, -0.25], [0, -2, 0.25]]
repeats: 3
duration: 10.0
seed: 0
mu_noise: 0.05
overrides: {physics: mujoco}
