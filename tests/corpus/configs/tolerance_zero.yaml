# expect: field 'qp_tolerance'
qp_tolerance: 0
