# expect: field 'mu'
objects:
  - {name: bottle, shape: cylinder, radius: 0.035, height: 0.2, mass: 0.5, com_offset: [0, 0, 0], inertia: null, parent: tray, offset: [0, 0]}
contacts:
  - {between: [tray, bottle], mu: -0.1, mu_margin: 0.0, support_inset: 0.0}
