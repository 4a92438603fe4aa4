# expect: field 'duration'
name: x
duration: .inf
arrangements: [bottle]
modes: [robust]
goals: [[0, 0, 0]]
