# Source: the paper's "Bottle" experiments (Fig. 4, Fig. 5 left, and the projectile avoidance
# of Fig. 1 / Fig. 7): the pink bottle filled with sugar, off-centre on the tray.
description: Pink bottle near the tray centre
objects:
  - name: bottle
    shape: cylinder
    radius: 0.035
    height: 0.255
    mass: 0.827
    parent: tray
    offset: [0.035, -0.035]
contacts:
  - between: [tray, bottle]
    mu: 0.26
    mu_margin: 0.026
    support_inset: 0.005
