# How much does the soft slack model lean on the objects' real friction? Robust mode plans the
# dice with mu = 0 whatever the file says; here the simulated dice have mu 0.1 on both contacts
# (analysis/arrangements/dice_slippery.yaml). Per goal: repeat 0 the scaled soft model, 1 the
# unscaled one, 2 the exact model (the repeat only labels the model: no noise); 10 s.
name: slippery
description: Slippery dice, robust, soft (scaled, unscaled) and exact slack models
duration: 10.0
runs:
  - {arrangement: analysis/arrangements/dice_slippery.yaml, mode: robust, goal: [-2, 1, 0], repeat: 0, overrides: {config_path: slack/soft.yaml}}
  - {arrangement: analysis/arrangements/dice_slippery.yaml, mode: robust, goal: [-2, 1, 0], repeat: 1, overrides: {config_path: slack/soft_unscaled.yaml}}
  - {arrangement: analysis/arrangements/dice_slippery.yaml, mode: robust, goal: [-2, 1, 0], repeat: 2, overrides: {config_path: slack/exact.yaml}}
  - {arrangement: analysis/arrangements/dice_slippery.yaml, mode: robust, goal: [2, 0, -0.25], repeat: 0, overrides: {config_path: slack/soft.yaml}}
  - {arrangement: analysis/arrangements/dice_slippery.yaml, mode: robust, goal: [2, 0, -0.25], repeat: 1, overrides: {config_path: slack/soft_unscaled.yaml}}
  - {arrangement: analysis/arrangements/dice_slippery.yaml, mode: robust, goal: [2, 0, -0.25], repeat: 2, overrides: {config_path: slack/exact.yaml}}
  - {arrangement: analysis/arrangements/dice_slippery.yaml, mode: robust, goal: [0, -2, 0.25], repeat: 0, overrides: {config_path: slack/soft.yaml}}
  - {arrangement: analysis/arrangements/dice_slippery.yaml, mode: robust, goal: [0, -2, 0.25], repeat: 1, overrides: {config_path: slack/soft_unscaled.yaml}}
  - {arrangement: analysis/arrangements/dice_slippery.yaml, mode: robust, goal: [0, -2, 0.25], repeat: 2, overrides: {config_path: slack/exact.yaml}}
