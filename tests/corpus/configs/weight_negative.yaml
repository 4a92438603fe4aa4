# expect: field 'weights.force'
weights: {force: -1}
