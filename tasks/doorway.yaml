# Through a doorway: 1.5 m ahead, 1 m to the left, then 1.5 m on, at 0.5 m/s.
kind: ee_path
description: polyline through a doorway
path: {shape: polyline, points: [[1.5, 0.0, 0.0], [1.5, 1.0, 0.0], [3.0, 1.0, 0.0]], speed: 0.5}
