# expect: field 'horizon'
horizon: .nan
