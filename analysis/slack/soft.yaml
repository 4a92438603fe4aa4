# Soft balancing equalities (least squares, weight 100) with contact scaling; pyramid rows
# share one slack per node with an exact (linear) penalty. The shipped default.
slack: {equalities: soft, grouping: node, linear: 100.0, quadratic: 100.0, contact_scaling: true}
