# The grid of analysis/stacks.yaml (arch and stack3, full and robust, the Fig. 5 goals, same seeds
# and friction perturbations) in the paper's formulation: contact-force variables for every object
# (analysis/bench/forces.yaml), so solver auto takes piqp. The baseline the default is compared
# with in analysis/README.md §Stacks without force variables.
name: stacks_forces
description: Stacks and the arch with contact-force variables (balancing forces, piqp)
arrangements: [arch, stack3]
modes: [full, robust]
goals: [[-2, 1, 0], [2, 0, -0.25], [0, -2, 0.25]]
repeats: 3
duration: 10.0
seed: 0
mu_noise: 0.05
overrides: {config_path: bench/forces.yaml}
