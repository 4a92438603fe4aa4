# Slack-model comparison: arrangements with and without stacks, full and robust
# constraints, the three Fig. 5 goals, 10 s runs, nominal friction. Controller: slack/soft.yaml.
name: slack_soft
description: Slack model 'soft' (analysis/slack/soft.yaml)
arrangements: [bottle, arch, cups, dice, stack3]
modes: [full, robust]
goals: [[-2, 1, 0], [2, 0, -0.25], [0, -2, 0.25]]
repeats: 1
duration: 10.0
seed: 0
overrides: {config_path: slack/soft.yaml}
