# A horizontal circle of radius 0.75 m through the tray's start (its centre to the left, +y),
# once around counter-clockwise in 12 s; the speed rises from rest over the first second and
# falls over the last.
kind: ee_path
description: circle, radius 0.75 m, period 12 s
path: {shape: circle, radius: 0.75, period: 12, laps: 1}
ramp: 1.0
