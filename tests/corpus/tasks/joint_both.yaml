# expect: field 'file': a joint path needs exactly one of
kind: joint_path
file: plan.csv
points:
  - {t: 0.0, q: [-1, 1, 0, 1.5708, -0.7854, 1.5708, -0.7854, 1.5708, 1.3100]}
  - {t: 1.0, q: [-1, 1, 0, 1.5708, -0.7854, 1.5708, -0.7854, 1.5708, 1.3100]}
