# expect: field 'goals.0'
name: x
arrangements: [bottle]
modes: [robust]
goals: [[.nan, 0, 0]]
