# expect: nodes; at most
horizon: 10.0
dt: 0.01
