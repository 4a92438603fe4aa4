# The dice of arrangements/dice.yaml with mu 0.1 on both contacts (analysis only): how much
# of the soft model's residual does real friction have to absorb?
description: The two stacked foam dice on a slippery tray and with a slippery top face (mu 0.1), to see how much the soft model leans on real friction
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
    mu: 0.10
    mu_margin: 0.01
    support_inset: 0.015
  - between: [die1, die2]
    mu: 0.10
    mu_margin: 0.01
    support_inset: 0.015
