# Fig. 5's grid for the objects that rest on each other (issue 24, docs/design.md DR6): the arch
# (a loop of contacts) and stack3 (a tree), full and robust, the three Fig. 5 goals, three repeats
# with the 5 % friction perturbation of analysis/fig5.yaml (same seeds). The default controller:
# forces eliminated through the contact graph's wrench cones, the arch's loop wrenches as
# variables, daqp on the condensed QP. analysis/stacks_forces.yaml is the same grid in the
# paper's force formulation; analysis/README.md §Stacks without force variables compares them.
name: stacks
description: Stacks and the arch with the forces eliminated (the default, balancing auto)
arrangements: [arch, stack3]
modes: [full, robust]
goals: [[-2, 1, 0], [2, 0, -0.25], [0, -2, 0.25]]
repeats: 3
duration: 10.0
seed: 0
mu_noise: 0.05
