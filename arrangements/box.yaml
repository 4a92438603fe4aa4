# Source: the journal version ("Keep It Upright", RA-L 2023), simulation studies: a tall,
# low-friction box at the tray centre (tips and slides easily).
description: Tall box at the tray centre
objects:
  - name: box
    shape: cuboid
    side_lengths: [0.06, 0.06, 0.2]
    mass: 0.5
    parent: tray
contacts:
  - between: [tray, box]
    mu: 0.2
    mu_margin: 0.02
    support_inset: 0.005
