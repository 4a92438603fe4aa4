# expect: field 'parent'
objects:
  - {name: b, shape: cuboid, side_lengths: [0.1, 0.1, 0.1], mass: 1, parent: table}
