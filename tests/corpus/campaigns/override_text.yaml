# expect: field 'mu_noise'
name: x
overrides: {mu_noise: abc}
arrangements: [bottle]
modes: [robust]
goals: [[0, 0, 0]]
