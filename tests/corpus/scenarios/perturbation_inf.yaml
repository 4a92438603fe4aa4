# expect: field 'perturbation.velocity'
projectiles:
  - {name: ball, position: [3, 0, 0.5], velocity: [-3, 0, 2.6], perturbation: {velocity: .inf}}
