# expect: field 'physics_dt'
name: x
overrides: {physics_dt: -0.001}
arrangements: [bottle]
modes: [robust]
goals: [[0, 0, 0]]
