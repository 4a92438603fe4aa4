# expect: field 'solver'
solver: gurobi
