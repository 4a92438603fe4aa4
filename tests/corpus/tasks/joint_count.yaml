# expect: field 'q': 3 joints per point; robot 'thing' has 9
kind: joint_path
points:
  - {t: 0.0, q: [-1, 1, 0]}
  - {t: 1.0, q: [-0.5, 1, 0]}
