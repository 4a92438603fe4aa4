# Do the ground and self-collision rows still earn their place on the corrected robot? The
# slack-comparison grid for bottle, arch and cups (full and robust, the three Fig. 5 goals,
# nominal friction, 10 s) with both switched off; compare with runs/slack_soft.
name: guards_off
description: Free-space runs without the ground and self-collision rows
arrangements: [bottle, arch, cups]
modes: [full, robust]
goals: [[-2, 1, 0], [2, 0, -0.25], [0, -2, 0.25]]
repeats: 1
duration: 10.0
seed: 0
overrides: {config_path: guards/off.yaml}
