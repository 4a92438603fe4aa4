# expect: field 'path.period': gives a path speed of 9.42 m/s, above 5 m/s
kind: ee_path
path: {shape: circle, radius: 1.5, period: 1.0}
