# expect: field 'at'
sudden:
  - {name: s, radius: 0.2, moves_to: [1, 0, 1], at: .inf}
