# expect: field 'name'
name: a/b
arrangements: [bottle]
modes: [robust]
goals: [[0, 0, 0]]
