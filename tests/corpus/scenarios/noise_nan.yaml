# expect: field 'measurement_noise'
projectiles:
  - {name: ball, position: [3, 0, 0.5], velocity: [-3, 0, 2.6], measurement_noise: .nan}
