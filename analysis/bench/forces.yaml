# The paper's formulation: contact-force variables for every object (no wrench-cone elimination).
balancing: forces
