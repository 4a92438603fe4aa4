# Along a counter and back twice: 1 m in x, a cosine in time with a 6 s period.
kind: ee_path
description: 1 m out and back, twice
path: {shape: line, to: [1.0, 0.0, 0.0], period: 6.0, laps: 2}
