# expect: field 'position
projectiles:
  - {name: ball, position: [1e300, 0, 0.5], velocity: [-3, 0, 2.6]}
