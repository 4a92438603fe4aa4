# analysis/projectile.yaml (20 throws at the tray, bottle, robust) with solver daqp: the condensed
# QP's active set against balls that appear mid-run, compared in analysis/README.md.
name: projectile_daqp
description: 20 throws at the tray, bottle, robust, solver daqp
arrangements: [bottle]
modes: [robust]
goals: [[0, 0, 0]]
scenarios: [../scenarios/throw_front.yaml, ../scenarios/throw_side.yaml]
repeats: 10
duration: 10.0
seed: 100
overrides: {solver: auto}
