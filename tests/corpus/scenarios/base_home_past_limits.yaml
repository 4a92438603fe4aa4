# expect: field 'base_home.0'
base_home: [50.0, 0.0, 0.0]
