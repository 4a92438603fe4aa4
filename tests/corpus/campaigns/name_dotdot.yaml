# expect: field 'name'
name: ..
arrangements: [bottle]
modes: [robust]
goals: [[0, 0, 0]]
