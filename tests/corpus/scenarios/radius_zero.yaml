# expect: field 'radius'
obstacles:
  - {name: p, position: [1, 0, 1], radius: 0}
