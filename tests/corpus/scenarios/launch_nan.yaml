# expect: field 'launch_time'
projectiles:
  - {name: ball, position: [3, 0, 0.5], velocity: [-3, 0, 2.6], launch_time: .nan}
