# expect: field 'horizon'
horizon: 1e300
