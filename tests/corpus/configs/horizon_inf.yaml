# expect: field 'horizon'
horizon: .inf
