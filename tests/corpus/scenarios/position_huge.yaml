# expect: field 'position
obstacles:
  - {name: p, position: [1e300, 0, 1], radius: 0.2}
