# expect: field 'projectile.process_noise'
projectile: {process_noise: .nan}
