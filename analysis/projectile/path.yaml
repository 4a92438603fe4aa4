# The authors' path constraint with our filter: the objects' sphere against the nearest point
# of the ball's whole predicted flight; Kalman filter as in nodes.yaml.
projectile: {constraint: path, process_noise: 0.1, process_model: acceleration}
