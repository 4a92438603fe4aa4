# The robustness study's largest fixed latency (100 ms), rerun once the commands were guarded
# (docs/design.md §Commands and their guard): before, the bare integral of late plans drove the
# joints past their limits and, once updates failed for a horizon, coasted on at constant
# acceleration, leaving the base 13-16 m from the goal. One repeat per cell: latency draws no
# random numbers, so the study's three repeats of a cell were identical.
name: latency_guard
description: 100 ms latency with the command guard (robustness.yaml's latency 0.1 cells)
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
  latency: 0.1
