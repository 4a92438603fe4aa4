# Fixed latencies with the controller's latency compensation on (docs/design.md §Commands and
# their guard): each update plans from the state predicted for when its plan takes effect.
# The robustness study's cells (goal 1, full, robust, and aligned for the bottle), the study's
# largest latency and beyond it, until compensation gives out. One repeat per cell: latency
# draws no random numbers, so repeats are identical.
name: latency_compensated
description: Fixed latency 0.05-0.3 s with latency compensation
arrangements: [bottle, arch, cups, wedge]
modes: [full, robust, aligned]
exclude:
  - {arrangement: arch, mode: aligned}
  - {arrangement: cups, mode: aligned}
  - {arrangement: wedge, mode: aligned}
goals: [[-2, 1, 0]]
repeats: 1
duration: 10.0
seed: 0
overrides:
  compensate_latency: true
sweeps:
  latency: [0.05, 0.1, 0.2, 0.3]
