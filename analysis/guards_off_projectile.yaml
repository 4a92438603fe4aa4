# The 40 throws of projectile_nodes.yaml (same seeds) without the ground and self-collision
# rows: do they still earn their place when the robot dodges?
name: guards_off_projectile
description: 40 throws without the ground and self-collision rows
arrangements: [bottle]
modes: [robust]
goals: [[0, 0, 0]]
scenarios: [../scenarios/throw_front.yaml, ../scenarios/throw_side.yaml]
repeats: 20
duration: 10.0
seed: 200
overrides: {config_path: guards/off.yaml}
