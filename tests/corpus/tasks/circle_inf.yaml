# expect: field 'path.period': must be a finite number
kind: ee_path
path: {shape: circle, radius: 0.75, period: .inf}
