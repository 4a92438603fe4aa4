# Projectile avoidance, our formulation: every robot sphere against the ball's predicted centre
# at each node's time; Kalman filter with white-acceleration noise q = 0.1 m²/s³, the
# scenario's measurement noise, gravity always.
projectile: {constraint: nodes, process_noise: 0.1, process_model: acceleration}
