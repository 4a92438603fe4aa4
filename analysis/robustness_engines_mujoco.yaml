# The robustness study's first-drop table in two engines (issue 25, analysis/README.md §Two
# engines): the sweeps of robustness.yaml that the cross-check needs (friction scale, CoM error,
# placement error, vibration, joint lag), for the bottle, arch, cups and wedge in full and robust
# mode, one seed per point, 6 s runs to goal 1 (shorter than robustness.yaml's 10 s to fit a
# session; the tray is near the goal by then, analysis/README.md §Two engines checks it). This file runs them in MuJoCo, robustness_engines.yaml
# the same runs in PyBullet: the same seeds draw the same disturbances in both.
# Size: 4 arrangements x 2 modes x (1 nominal + 22 swept levels) = 184 runs.
name: robustness_engines_mujoco
description: Disturbance sweeps for the cross-engine first-drop table (MuJoCo)
arrangements: [bottle, arch, cups, wedge]
modes: [full, robust]
goals: [[-2, 1, 0]]
repeats: 1
duration: 6.0
seed: 0
sweeps:
  mu_scale: [0.8, 0.6, 0.5, 0.4, 0.3, 0.2, 0.1]
  com_error: [0.005, 0.01, 0.015, 0.02]
  pose_error: [0.005, 0.01, 0.02, 0.04]
  vibration: [1, 2, 4, 8]
  tracking_lag: [0.02, 0.05, 0.1]
overrides: {physics: mujoco}
