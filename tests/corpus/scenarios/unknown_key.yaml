# expect: unknown key
obstacles:
  - {name: p, position: [1, 0, 1], radius: 0.2, colour: red}
