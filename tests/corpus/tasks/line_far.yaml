# expect: field 'path.to.2': must be within
kind: ee_path
path: {shape: line, to: [0, 0, 30], period: 6}
