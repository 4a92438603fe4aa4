# analysis/tools/inertial.py: a 30 cm box, the planner's CoM centre
description: 15 x 15 x 30 cm box, 1 kg, CoM centre
objects:
  - {name: box, shape: cuboid, side_lengths: [0.15, 0.15, 0.3], mass: 1.0, parent: tray, com_offset: [0, 0, 0]}
contacts:
  - {between: [tray, box], mu: 0.2}
