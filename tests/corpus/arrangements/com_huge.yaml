# expect: field 'com_offset
objects:
  - {name: bottle, shape: cylinder, radius: 0.035, height: 0.2, mass: 0.5, com_offset: [1e300, 0, 0], inertia: null, parent: tray, offset: [0, 0]}
contacts:
  - {between: [tray, bottle], mu: 0.5, mu_margin: 0.0, support_inset: 0.0}
