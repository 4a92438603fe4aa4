# expect: field 'position
obstacles:
  - {name: p, position: [.nan, 0, 1], radius: 0.2}
