# expect: field 'velocity
projectiles:
  - {name: ball, position: [3, 0, 0.5], velocity: [-3e8, 0, 2.6]}
