# analysis/tools/inertial.py: a 60 cm box, the planner's CoM top
description: 15 x 15 x 60 cm box, 1 kg, CoM top
objects:
  - {name: box, shape: cuboid, side_lengths: [0.15, 0.15, 0.6], mass: 1.0, parent: tray, com_offset: [0, 0, 0.24]}
contacts:
  - {between: [tray, box], mu: 0.2}
