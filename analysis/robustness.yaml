# The robustness study: each simulator-only disturbance swept alone, from nominal to
# where objects fall, for the paper's arrangements and the wedge (whose minimum friction is not
# zero), full and robust constraints, three seeds per point; and aligned where it applies: the
# bottle, one object on the tray. Aligned holds the tray normal along the EE's gravito-inertial
# acceleration and ignores the tray's rotation terms, which grow with an object's distance from
# the EE (the arch's top block, the cups at the rim), and a wedge's inclined contact needs
# friction whatever the tray does. The controller always plans with the arrangement file's
# values. 10 s runs to goal 1 (-2, 1, 0), the hardest of Fig. 5.
# Size: (4 arrangements x 2 modes + bottle aligned) x (1 nominal + 31 swept levels) x 3 seeds
# = 864 runs.
name: robustness
description: Disturbance sweeps (mu scale, mass, CoM, placement, vibration, lag, latency)
arrangements: [bottle, arch, cups, wedge]
modes: [full, robust, aligned]
exclude:
  - {arrangement: arch, mode: aligned}
  - {arrangement: cups, mode: aligned}
  - {arrangement: wedge, mode: aligned}
goals: [[-2, 1, 0]]
repeats: 3
duration: 10.0
seed: 0
sweeps:
  mu_scale: [0.8, 0.6, 0.5, 0.4, 0.3, 0.2, 0.1]
  mass_error: [0.1, 0.2, 0.3, 0.5]
  com_error: [0.005, 0.01, 0.015, 0.02]
  pose_error: [0.005, 0.01, 0.02, 0.04]
  vibration: [1, 2, 4, 8]
  tracking_lag: [0.0, 0.02, 0.05, 0.1]
  latency: [0.01, 0.02, 0.05, 0.1]
