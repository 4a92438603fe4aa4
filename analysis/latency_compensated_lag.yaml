# Latency compensation when the prediction is wrong: a fixed 100 ms latency, compensated, with
# joints that follow their commands through a first-order lag (docs/design.md §Disturbances),
# which the prediction does not model (it carries the present tracking error forward). The
# cells of robustness.yaml; one repeat (neither option draws random numbers).
name: latency_compensated_lag
description: 100 ms latency, compensated, with a 0.02-0.1 s joint tracking lag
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
  latency: 0.1
sweeps:
  tracking_lag: [0.02, 0.05, 0.1]
