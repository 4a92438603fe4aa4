# expect: field 'solver'
name: x
overrides: {solver: osqpp}
arrangements: [bottle]
modes: [robust]
goals: [[0, 0, 0]]
