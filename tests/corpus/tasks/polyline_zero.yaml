# expect: field 'path': has no length
kind: ee_path
path: {shape: polyline, points: [[0, 0, 0]], speed: 0.5}
