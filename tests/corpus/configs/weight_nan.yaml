# expect: field 'weights.ee_position'
weights: {ee_position: .nan}
