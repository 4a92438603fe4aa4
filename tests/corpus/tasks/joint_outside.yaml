# expect: field 'q:elbow_joint': 9 is outside the joint's limits
kind: joint_path
points:
  - {t: 0.0, q: [-1, 1, 0, 1.5708, -0.7854, 1.5708, -0.7854, 1.5708, 1.3100]}
  - {t: 1.0, q: [-1, 1, 0, 1.5708, -0.7854, 9.0, -0.7854, 1.5708, 1.3100]}
