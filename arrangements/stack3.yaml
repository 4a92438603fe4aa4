# Not from the paper: a three-block tower, each block resting on the one below, to check that
# robust mode (frictionless, so scalar normal forces) moves stacks taller than the dice.
description: Tower of three wooden blocks, smaller toward the top
objects:
  - name: base_block
    shape: cuboid
    side_lengths: [0.1, 0.1, 0.05]
    mass: 0.3
    parent: tray
    offset: [0.0, 0.0]
  - name: middle_block
    shape: cuboid
    side_lengths: [0.08, 0.08, 0.05]
    mass: 0.2
    parent: base_block
  - name: top_block
    shape: cuboid
    side_lengths: [0.06, 0.06, 0.05]
    mass: 0.1
    parent: middle_block
contacts:
  - between: [tray, base_block]
    mu: 0.30
    mu_margin: 0.03
    support_inset: 0.005
  - between: [base_block, middle_block]
    mu: 0.40
    mu_margin: 0.04
    support_inset: 0.005
  - between: [middle_block, top_block]
    mu: 0.40
    mu_margin: 0.04
    support_inset: 0.005
