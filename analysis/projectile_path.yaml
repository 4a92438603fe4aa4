# Projectile formulations compared: the same 40 throws, 20 head-on and 20 from the
# side, from the authors' two homes (scenarios/throw_*.yaml), bottle, robust constraints, 10 s
# runs. Controller: projectile/path.yaml.
name: projectile_path
description: 40 throws at the tray, projectile avoidance 'path' (analysis/projectile/path.yaml)
arrangements: [bottle]
modes: [robust]
goals: [[0, 0, 0]]
scenarios: [../scenarios/throw_front.yaml, ../scenarios/throw_side.yaml]
repeats: 20
duration: 10.0
seed: 200
overrides: {config_path: projectile/path.yaml}
