# analysis/projectile.yaml (20 throws at the tray, bottle, robust) with solver piqp, the default
# before auto: the condensed QP's active set against balls that appear mid-run is compared with it.
name: projectile_piqp
description: 20 throws at the tray, bottle, robust, solver piqp
arrangements: [bottle]
modes: [robust]
goals: [[0, 0, 0]]
scenarios: [../scenarios/throw_front.yaml, ../scenarios/throw_side.yaml]
repeats: 10
duration: 10.0
seed: 100
overrides: {solver: piqp}
