# expect: field 'weights.jerk'
weights: {jerk: .inf}
