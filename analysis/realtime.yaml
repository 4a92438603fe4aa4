# The Fig. 5 cells of the two balancing modes the paper relies on (full, robust), each run in
# the synchronous loop and in real time (robot server and controller as two processes on the
# wall clock, `upright sim --realtime`): 3 arrangements x 2 modes x 3 goals, once each way
# (36 runs). The real-time runs go after the synchronous ones, one at a time. `upright report`
# shows the real-time runs as their own series ("default real time") beside the synchronous ones.
name: realtime
description: Fig. 5 cells (full, robust) synchronous and in real time (issue 22)
arrangements: [bottle, arch, cups]
modes: [full, robust]
goals: [[-2, 1, 0], [2, 0, -0.25], [0, -2, 0.25]]
repeats: 1
duration: 10.0
seed: 0
mu_noise: 0.05
sweeps:
  realtime: [true]
