# expect: field 'side_lengths
objects:
  - {name: b, shape: cuboid, side_lengths: [1e-300, 0.1, 0.1], mass: 1, parent: tray}
contacts:
  - {between: [tray, b], mu: 0.5}
