# The authors' projectile avoidance (analysis/projectile/authors.yaml) on the same 40 throws
# with 0.5 mm measurement noise instead of 5 mm: is their filter's tuning the cause of the hits?
name: projectile_authors_05mm
description: 40 throws, the authors' avoidance, 0.5 mm measurement noise
arrangements: [bottle]
modes: [robust]
goals: [[0, 0, 0]]
scenarios: [scenarios/throw_front_05mm.yaml, scenarios/throw_side_05mm.yaml]
repeats: 20
duration: 10.0
seed: 200
overrides: {config_path: projectile/authors.yaml}
