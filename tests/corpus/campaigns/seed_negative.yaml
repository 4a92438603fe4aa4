# expect: field 'seed'
name: x
seed: -1
arrangements: [bottle]
modes: [robust]
goals: [[0, 0, 0]]
