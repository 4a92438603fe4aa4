# Projectile avoidance as the authors did it: the objects' sphere against the nearest point of
# the ball's whole predicted flight; their filter (per-step process variance 1000, measurement
# variance 1e-4, velocity measured by differencing consecutive positions, gravity once the ball
# is above 0.8 m, NIS gate 14.156).
projectile: {constraint: path, process_noise: 1000.0, process_model: per_step, measurement_std: 0.01,
             gravity_above: 0.8, nis_gate: 14.156, measure_velocity: true}
