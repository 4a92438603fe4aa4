"""Closed-loop simulation: the balancing MPC driving the robot in PyBullet (docs/design.md §Simulation).

One concept per module, depending one way (options, summary, metrics, naming, world and
tracker know nothing of the others; the loop uses summary, metrics, naming and tracker;
the set-up uses options, world and the loop):

- :mod:`.options`: :class:`SimOptions`, everything that defines a run, and :data:`OPTIONS`, each
  option's type, bounds and help declared once (the API, the CLI and campaigns check through it).
- :mod:`.world`: the PyBullet scene at 1 kHz (robot, objects, markers, balls) and the
  per-body friction that makes PyBullet's products match every contact's mu.
- :mod:`.metrics`: the object error ‖r(t) - r(0)‖ [m] of the CoM in the tray frame, and the
  dropped test.
- :mod:`.tracker`: a scenario's events in the run (jumps, throws, ball estimates) and their
  clearances.
- :mod:`.summary`: :class:`SimSummary` and the compute-time statistics [ms].
- :mod:`.naming`: run names and new log file names.
- :mod:`.loop`: the run loop (MPC every control period, the plan's jerk integrated at every
  physics step, latency, lag and vibration, logging, Ctrl-C and SIGTERM).
- :mod:`.simulation`: :class:`Simulation`, one run set up and ready to run, and
  :func:`run_simulation`.
"""

from .metrics import HALF_TRAY, ObjectMetrics, is_dropped
from .naming import goal_text, log_path
from .options import (LATENCIES, MAX_DURATION, MAX_GOAL, MAX_LATENCY, MAX_SEED, NAME_PATTERN, OPTIONS, CampaignTag, Option,
                      SimOptions, check_options, log_identity, option_problems, options_digest, pydantic_type)
from .simulation import Simulation, run_simulation
from .summary import COMPUTE_WINDOW_S, SimSummary
from .tracker import ScenarioTracker
from .world import FAR_MARKER, World, friction_assignment

__all__ = ["COMPUTE_WINDOW_S", "OPTIONS", "CampaignTag", "Option", "log_identity", "options_digest", "pydantic_type", "FAR_MARKER", "HALF_TRAY", "LATENCIES", "MAX_DURATION", "MAX_GOAL", "MAX_LATENCY", "MAX_SEED",
           "NAME_PATTERN", "ScenarioTracker", "SimOptions", "SimSummary", "Simulation", "World", "check_options",
           "friction_assignment", "goal_text", "is_dropped", "log_path", "ObjectMetrics", "option_problems",
           "run_simulation"]
