# expect: object 'bottle': field 'radius': must be at most 100 m (got 350); lengths are in metres
objects:
  - {name: bottle, shape: cylinder, radius: 350, height: 0.2, mass: 0.5, parent: tray}
contacts:
  - {between: [tray, bottle], mu: 0.5}
