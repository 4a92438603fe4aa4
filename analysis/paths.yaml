name: paths
description: >-
  Balancing versus speed along paths (issue 23): a square of four waypoints 1.5 m a side and a
  circle of radius 0.75 m at periods 12, 8 and 5 s, for the bottle (robust, full), the cups
  (robust) and the arch (robust). Each run lasts its task's own duration.
arrangements: [bottle, cups, arch]
modes: [robust, full]
tasks: [../tasks/square.yaml, ../tasks/circle_12.yaml, ../tasks/circle_8.yaml, ../tasks/circle_5.yaml]
exclude:
  - {arrangement: cups, mode: full}
  - {arrangement: arch, mode: full}
