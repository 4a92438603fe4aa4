# Source: the paper's "Arch" experiments (Fig. 4 middle, Fig. 5): three loose wooden blocks,
# two standing and one laid across them -- non-coplanar support for the top block.
description: Arch of three blocks, the top one bridging two standing supports
objects:
  - name: block1
    shape: cuboid
    side_lengths: [0.038, 0.09, 0.103]
    mass: 0.18
    parent: tray
    offset: [0.019, 0]
  - name: block2
    shape: cuboid
    side_lengths: [0.038, 0.09, 0.103]
    mass: 0.18
    parent: tray
    offset: [0.084, 0]
  - name: top
    shape: cuboid
    side_lengths: [0.103, 0.09, 0.038]
    mass: 0.18
    parent: block2
    offset: [-0.0325, 0]
contacts:
  - between: [tray, block1]
    mu: 0.30
    mu_margin: 0.03
    support_inset: 0.005
  - between: [tray, block2]
    mu: 0.30
    mu_margin: 0.03
    support_inset: 0.005
  - between: [block1, top]
    mu: 0.42
    mu_margin: 0.042
  - between: [block2, top]
    mu: 0.42
    mu_margin: 0.042
