# expect: field 'orientation'
objects:
  - {name: b, shape: cuboid, side_lengths: [0.1, 0.1, 0.1], mass: 1, parent: tray, orientation: [0, 0, 0, 2]}
contacts:
  - {between: [tray, b], mu: 0.5}
