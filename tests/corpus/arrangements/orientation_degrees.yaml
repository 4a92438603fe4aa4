# expect: field 'orientation': must be a unit quaternion [x, y, z, w], scalar last (got [0, 0, 45], 3 numbers); if these are roll, pitch, yaw in degrees, write [0, 0, 0.3827, 0.9239]
objects:
  - {name: box, shape: cuboid, side_lengths: [0.1, 0.1, 0.1], mass: 1, parent: tray, orientation: [0, 0, 45]}
contacts:
  - {between: [tray, box], mu: 0.5}
