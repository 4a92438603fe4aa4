# The earlier slack model (before the current defaults): force-free balancing rows exact (|T h| <= s, an exact
# penalty), one slack per node, no contact scaling.
slack: {equalities: exact, grouping: node, linear: 100.0, quadratic: 100.0, contact_scaling: false}
