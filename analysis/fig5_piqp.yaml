# The Fig. 5 grid of analysis/fig5.yaml (same arrangements, modes, goals, seeds and friction
# perturbations; its first 3 repeats of 10) with solver piqp on every problem: the default
# before the condensed QP (auto: daqp wherever the QP has no contact-force variables). The
# closed-loop check that the faster backend changes nothing a reader of Fig. 5 sees
# (analysis/README.md §Compute).
name: fig5_piqp
description: Fig. 5 with solver piqp everywhere (the default before auto)
arrangements: [bottle, arch, cups]
modes: [none, upward, full, robust]
goals: [[-2, 1, 0], [2, 0, -0.25], [0, -2, 0.25]]
repeats: 3
duration: 10.0
seed: 0
mu_noise: 0.05
overrides: {solver: piqp}
