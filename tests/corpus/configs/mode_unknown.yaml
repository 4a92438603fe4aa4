# expect: field 'mode'
mode: sideways
