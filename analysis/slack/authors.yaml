# The authors' model: every row its own slack, purely quadratic penalty (weight 100), soft
# equalities, contact scaling.
slack: {equalities: soft, grouping: row, linear: 0.0, quadratic: 100.0, contact_scaling: true}
