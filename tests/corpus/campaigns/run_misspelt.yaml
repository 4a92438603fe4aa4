# expect: run 'box-full-g2_0_-0.25-r0': field 'overrides.mu_nosie': unknown run option (did you mean 'mu_noise'?)
name: x
runs:
  - {arrangement: box, mode: full, goal: [2, 0, -0.25], overrides: {mu_nosie: 0.2}}
