# As soft.yaml, without the 1/(m sqrt(n_c)) scaling of the balancing residual.
slack: {equalities: soft, grouping: node, linear: 100.0, quadratic: 100.0, contact_scaling: false}
