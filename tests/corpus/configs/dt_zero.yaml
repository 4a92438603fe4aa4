# expect: field 'dt'
dt: 0
