# expect: field 'qp_tolerance'
qp_tolerance: .nan
