# expect: field 'path.shape'
kind: ee_path
path: {shape: spiral, radius: 0.75, period: 8}
