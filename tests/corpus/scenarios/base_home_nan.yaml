# expect: field 'base_home
base_home: [.nan, 0, 0]
