# Source: the paper's "Cups" experiments (Fig. 4 right, Fig. 5): seven plastic cups holding
# bean bags, spread around the tray (28 contact points in all).
description: Seven cups around the tray
objects:
  - name: cup1
    shape: cylinder
    radius: 0.025
    height: 0.08
    mass: 0.2
    parent: tray
    offset: [-0.1075, -0.0925]
  - name: cup2
    shape: cylinder
    radius: 0.025
    height: 0.08
    mass: 0.2
    parent: tray
    offset: [-0.0075, -0.0925]
  - name: cup3
    shape: cylinder
    radius: 0.025
    height: 0.08
    mass: 0.2
    parent: tray
    offset: [0.0925, -0.0925]
  - name: cup4
    shape: cylinder
    radius: 0.025
    height: 0.08
    mass: 0.2
    parent: tray
    offset: [0.0925, 0]
  - name: cup5
    shape: cylinder
    radius: 0.025
    height: 0.08
    mass: 0.2
    parent: tray
    offset: [0.0875, 0.0925]
  - name: cup6
    shape: cylinder
    radius: 0.025
    height: 0.08
    mass: 0.2
    parent: tray
    offset: [-0.0075, 0.0925]
  - name: cup7
    shape: cylinder
    radius: 0.025
    height: 0.08
    mass: 0.2
    parent: tray
    offset: [-0.1075, 0.0925]
contacts:
  - between: [tray, cup1]
    mu: 0.28
    mu_margin: 0.028
    support_inset: 0.005
  - between: [tray, cup2]
    mu: 0.28
    mu_margin: 0.028
    support_inset: 0.005
  - between: [tray, cup3]
    mu: 0.28
    mu_margin: 0.028
    support_inset: 0.005
  - between: [tray, cup4]
    mu: 0.28
    mu_margin: 0.028
    support_inset: 0.005
  - between: [tray, cup5]
    mu: 0.28
    mu_margin: 0.028
    support_inset: 0.005
  - between: [tray, cup6]
    mu: 0.28
    mu_margin: 0.028
    support_inset: 0.005
  - between: [tray, cup7]
    mu: 0.28
    mu_margin: 0.028
    support_inset: 0.005
