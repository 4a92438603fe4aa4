# expect: field 'latency'
name: x
overrides: {latency: bogus}
arrangements: [bottle]
modes: [robust]
goals: [[0, 0, 0]]
