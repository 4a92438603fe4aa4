# expect: field 'radius'
objects:
  - {name: b, shape: cylinder, radius: .inf, height: 0.2, mass: 1, parent: tray}
contacts:
  - {between: [tray, b], mu: 0.5}
