# expect: field 'modes.0'
name: x
arrangements: [bottle]
modes: [sideways]
goals: [[0, 0, 0]]
