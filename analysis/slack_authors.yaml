# Slack-model comparison: arrangements with and without stacks, full and robust
# constraints, the three Fig. 5 goals, 10 s runs, nominal friction. Controller: slack/authors.yaml.
name: slack_authors
description: Slack model 'authors' (analysis/slack/authors.yaml)
arrangements: [bottle, arch, cups, dice, stack3]
modes: [full, robust]
goals: [[-2, 1, 0], [2, 0, -0.25], [0, -2, 0.25]]
repeats: 1
duration: 10.0
seed: 0
overrides: {config_path: slack/authors.yaml}
