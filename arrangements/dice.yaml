# Source: the journal version ("Keep It Upright", RA-L 2023), stacked-object experiments:
# two foam dice, one on the other -- a shared contact between two balanced objects (eq. 5).
description: Two stacked foam dice
objects:
  - name: die1
    shape: cuboid
    side_lengths: [0.065, 0.065, 0.065]
    mass: 0.02
    parent: tray
    offset: [0.0325, 0]
  - name: die2
    shape: cuboid
    side_lengths: [0.065, 0.065, 0.065]
    mass: 0.02
    parent: die1
contacts:
  - between: [tray, die1]
    mu: 0.54
    mu_margin: 0.054
    support_inset: 0.015
  - between: [die1, die2]
    mu: 0.71
    mu_margin: 0.071
    support_inset: 0.015
