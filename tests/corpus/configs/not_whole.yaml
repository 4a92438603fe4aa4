# expect: whole number
horizon: 2.05
