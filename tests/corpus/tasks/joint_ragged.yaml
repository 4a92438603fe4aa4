# expect: point #2: field 'q': 8 numbers where point #1 has 9
kind: joint_path
points:
  - {t: 0.0, q: [-1, 1, 0, 1.5708, -0.7854, 1.5708, -0.7854, 1.5708, 1.3100]}
  - {t: 1.0, q: [-1, 1, 0, 1.5708, -0.7854, 1.5708, -0.7854, 1.5708]}
