# expect: used twice
obstacles:
  - {name: p, position: [1, 0, 1], radius: 0.2}
  - {name: p, position: [2, 0, 1], radius: 0.2}
