# The Fig. 5 grid of analysis/fig5.yaml (same arrangements, modes, goals, repeats, seeds and
# friction perturbations) with solver auto: the condensed QP solved by daqp wherever the QP
# has no contact-force variables (bottle and cups in every mode, arch in none and upward), the
# sparse QP by piqp elsewhere (arch full and robust). The closed-loop check that the faster
# backend changes nothing a reader of Fig. 5 sees.
name: fig5_daqp
description: Fig. 5 with solver auto (daqp on the condensed QP where there are no contact-force variables, piqp elsewhere)
arrangements: [bottle, arch, cups]
modes: [none, upward, full, robust]
goals: [[-2, 1, 0], [2, 0, -0.25], [0, -2, 0.25]]
repeats: 3
duration: 10.0
seed: 0
mu_noise: 0.05
overrides: {solver: auto}
