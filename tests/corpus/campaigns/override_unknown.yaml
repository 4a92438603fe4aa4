# expect: overrides.warp
name: x
overrides: {warp: 9}
arrangements: [bottle]
modes: [robust]
goals: [[0, 0, 0]]
