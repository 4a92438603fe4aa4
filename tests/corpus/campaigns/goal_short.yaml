# expect: field 'goals.0'
name: x
arrangements: [bottle]
modes: [robust]
goals: [[0, 0]]
