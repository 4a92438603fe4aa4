# expect: field 'mu_noise'
name: x
mu_noise: .nan
arrangements: [bottle]
modes: [robust]
goals: [[0, 0, 0]]
