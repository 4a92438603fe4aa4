# Default controller configuration: the paper's values (Heins & Schoellig, §III).
# Every key is optional in a user's --config file; unknown keys are errors.
horizon: 2.0            # T [s]
dt: 0.1                 # node spacing [s]  (N = horizon / dt = 20)
mode: robust            # none | upward | full | robust | aligned
solver: auto            # auto (daqp on the condensed QP without force variables, else piqp) | daqp | piqp | piqp-ldlt | piqp-multistage | clarabel | proxqp | osqp
tracking_saturation: 2.25  # [m] EE tracking is Huber beyond this error (the paper's goals are 2.02-2.24 m away): a far goal pulls as one 2.25 m away (null: quadratic)
line_search: far        # each update's SQP step halved until the L1 merit does not increase once the EE has been farther from its goal than tracking_saturation (true: always; false: never, the full step)
balancing: auto         # forces | cone | auto: force variables, or forces eliminated by wrench cones
weights:
  ee_position: 1.0      # Wr = 1.0 I3
  joint_position: 0.0   # Wx = diag(0 I9, 0.1 I9, 0.01 I9)
  joint_velocity: 0.1
  joint_acceleration: 0.01
  jerk: 0.001           # Wu
  force: 0.001          # Wf
slack:
  quadratic: 100.0      # the authors' softening weight
  linear: 100.0         # exact-penalty term: slack stays zero while the constraints can hold
  initial_balance: 100.0  # weight on the balancing residual at the measured (fixed) node 0
qp_tolerance: 1.0e-7    # solver primal/dual tolerance
min_tray_height: 0.05   # the tray stays this high above the ground [m] (soft; null: no ground)
self_collision: true    # keep the objects' sphere clear of forearm, shoulder and base (soft)
