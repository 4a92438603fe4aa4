"""A run's options and their checks (docs/design.md §Simulation, §Input files).

:class:`SimOptions` is everything that defines a run and is recorded in its log;
:func:`option_problems` checks each value against its type and bounds (lengths in [m], times
in [s], accelerations in [m/s²]) before anything is read or built.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass

from ..disturbances import NOMINAL, Disturbances
from ..errors import UprightError, short_repr
from ..vocabulary import MODES


@dataclass(frozen=True)
class SimOptions:
    """Everything that defines a run (recorded in the log's metadata).

    goal: EE goal offset from its initial position, world frame [m]; duration [s];
    mu_noise: relative standard deviation of seeded perturbations of the simulated friction
    coefficients (0: none); physics_dt, control_period [s]. latency: "none", "measured" or a
    fixed delay [s] between an update's state and its plan taking effect; compensate_latency:
    each update plans from the state predicted for the time its plan will take effect.
    mu_scale, mass_error, com_error [m], pose_error [m], vibration [m/s²], tracking_lag [s]:
    the simulator-only disturbances of :mod:`upright_cli.disturbances`.
    """

    arrangement: str = "bottle"
    robot: str | None = None  # a robot file or shipped robot's name; None: the default (docs/design.md §Robot files)
    mode: str | None = None
    goal: tuple[float, float, float] = (2.0, 0.0, -0.25)
    duration: float = 10.0
    solver: str | None = None
    config_path: str | None = None
    scenario: str | None = None
    out: str = "runs"
    name: str | None = None
    seed: int = 0
    mu_noise: float = 0.0
    gui: bool = False
    latency: str | float = "none"
    compensate_latency: bool = False  # plan from the state predicted for when the plan takes effect
    physics_dt: float = 0.001
    control_period: float = 0.01
    log_file: str | None = None  # exact log path (campaigns); default: a new name in ``out``
    mu_scale: float = 1.0
    mass_error: float = 0.0
    com_error: float = 0.0
    pose_error: float = 0.0
    vibration: float = 0.0
    tracking_lag: float | None = None

    def disturbances(self):
        """The run's :class:`~upright_cli.disturbances.Disturbances`."""
        return Disturbances(**{name: getattr(self, name) for name in NOMINAL})


#: Bounds of a run's options (docs/design.md §Input files).
MAX_DURATION = 3600.0  # [s]
MAX_GOAL = 20.0  # |goal offset component| [m]
MAX_SEED = 2**32 - 1
#: A run name is one file-name component: it can never point outside the output directory.
NAME_PATTERN = re.compile(r"^[A-Za-z0-9_][A-Za-z0-9_.,+=-]{0,99}$")
LATENCIES = ("none", "measured")
MAX_LATENCY = 1.0  # a fixed delay [s]


def _number(x) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x)


def option_problems(opt: SimOptions) -> list[tuple[str, str]]:
    """(option, problem) for every option of ``opt`` that is out of its type or bounds (empty if
    none). Checks values only; the files they name are read when the run is set up."""
    from ..mpc.config import SOLVERS

    bad: list[tuple[str, str]] = []

    def need(ok: bool, name: str, problem: str):
        if not ok:
            bad.append((name, f"{problem} (got {short_repr(getattr(opt, name))})"))

    need(isinstance(opt.arrangement, str) and opt.arrangement.strip() != "", "arrangement", "must be a file or a shipped name")
    need(opt.robot is None or (isinstance(opt.robot, str) and opt.robot.strip() != ""), "robot",
         "must be a robot file or a shipped robot's name")
    need(opt.mode is None or opt.mode in MODES, "mode", f"must be one of {', '.join(MODES)}")
    goal_ok = isinstance(opt.goal, (tuple, list)) and len(opt.goal) == 3 and all(_number(g) for g in opt.goal)
    need(goal_ok and all(abs(g) <= MAX_GOAL for g in opt.goal), "goal", f"must be 3 finite numbers within ±{MAX_GOAL:g} m")
    need(_number(opt.duration) and 0 < opt.duration <= MAX_DURATION, "duration", f"must be in (0, {MAX_DURATION:g}] s")
    need(opt.solver is None or opt.solver in SOLVERS, "solver", f"must be one of {', '.join(SOLVERS)}")
    for name in ("config_path", "scenario", "log_file"):
        need(getattr(opt, name) is None or (isinstance(getattr(opt, name), str) and getattr(opt, name) != ""), name,
             "must be a path")
    need(isinstance(opt.out, str) and opt.out != "", "out", "must be a directory path")
    need(opt.name is None or (isinstance(opt.name, str) and NAME_PATTERN.match(opt.name) is not None), "name",
         "must be a plain file name: letters, digits and _ . , + = - (at most 100), no path separators")
    need(isinstance(opt.seed, int) and not isinstance(opt.seed, bool) and 0 <= opt.seed <= MAX_SEED, "seed",
         f"must be a whole number in [0, {MAX_SEED}]")
    need(_number(opt.mu_noise) and 0 <= opt.mu_noise <= 1, "mu_noise", "must be a number in [0, 1]")
    need(isinstance(opt.gui, bool), "gui", "must be true or false")
    need(opt.latency in LATENCIES or (_number(opt.latency) and 0 <= opt.latency <= MAX_LATENCY), "latency",
         f"must be one of {', '.join(LATENCIES)} or a delay in [0, {MAX_LATENCY:g}] s")
    need(isinstance(opt.compensate_latency, bool), "compensate_latency", "must be true or false")
    need(_number(opt.mu_scale) and 0.01 <= opt.mu_scale <= 10, "mu_scale", "must be a number in [0.01, 10]")
    need(_number(opt.mass_error) and 0 <= opt.mass_error <= 0.9, "mass_error", "must be a number in [0, 0.9]")
    need(_number(opt.com_error) and 0 <= opt.com_error <= 0.1, "com_error", "must be in [0, 0.1] m")
    need(_number(opt.pose_error) and 0 <= opt.pose_error <= 0.1, "pose_error", "must be in [0, 0.1] m")
    need(_number(opt.vibration) and 0 <= opt.vibration <= 50, "vibration", "must be in [0, 50] m/s²")
    need(opt.tracking_lag is None or (_number(opt.tracking_lag) and 0 <= opt.tracking_lag <= 1), "tracking_lag",
         "must be null or in [0, 1] s")
    need(_number(opt.physics_dt) and 1e-4 <= opt.physics_dt <= 0.01, "physics_dt", "must be in [0.0001, 0.01] s")
    period_ok = _number(opt.control_period) and 0.001 <= opt.control_period <= 0.1
    if period_ok and _number(opt.physics_dt) and opt.physics_dt > 0:
        ratio = opt.control_period / opt.physics_dt
        period_ok = round(ratio) >= 1 and abs(ratio - round(ratio)) < 1e-6
    need(period_ok, "control_period", "must be in [0.001, 0.1] s and a whole number of physics_dt")
    return bad


def check_options(opt: SimOptions, source: str = "") -> None:
    """Raise :class:`UprightError` naming the first bad option of ``opt`` (prefixed with
    ``source``, e.g. a campaign file and run)."""
    bad = option_problems(opt)
    if bad:
        name, problem = bad[0]
        raise UprightError(f"{source}option '{name}': {problem}")
