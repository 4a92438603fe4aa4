# Source: the journal version ("Keep It Upright", RA-L 2023), non-parallel support planes
# (the paper's Fig. 3, right): a block on a 15 degree wedge always needs some friction.
description: Block lying on a 15 degree wedge
objects:
  - name: wedge
    shape: wedge
    side_lengths: [0.15, 0.15, 0.0401924]   # lz = 0.15 tan 15 deg
    mass: 0.09
    parent: tray
  - name: block
    shape: cuboid
    side_lengths: [0.103, 0.09, 0.038]
    mass: 0.18
    parent: wedge
    orientation: [0, 0.1305262, 0, 0.9914449]   # 15 degrees about y: flat on the slope
contacts:
  - between: [tray, wedge]
    mu: 0.3
  - between: [wedge, block]
    mu: 0.3
