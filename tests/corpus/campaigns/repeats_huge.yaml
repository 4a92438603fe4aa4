# expect: field 'repeats'
name: x
repeats: 10000000
arrangements: [bottle]
modes: [robust]
goals: [[0, 0, 0]]
