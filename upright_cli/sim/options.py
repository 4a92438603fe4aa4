"""A run's options: each declared once, with its type, bounds, unit and help text
(docs/design.md §Simulation, §Input files).

:class:`SimOptions` is everything that defines a run and is recorded in its log (the Python
API). :data:`OPTIONS` declares every one of its fields once (:class:`Option`: kind, bounds
[lo, hi] in the option's unit, help text), and everything that checks a run option derives
from that table:

- :func:`option_problems` / :func:`check_options` check a :class:`SimOptions` (the API);
- ``upright_cli.cli`` builds the ``plan`` and ``sim`` options' click types, defaults and help
  from it (:meth:`Option.parse` turns the command line's text into the value checked here);
- ``upright_cli.campaign`` types its grid keys (``goals``, ``duration``, ``seed``, ``mu_noise``)
  with :func:`pydantic_type` and checks every run, overrides included, with
  :func:`option_problems`.

Lengths in [m], times in [s], accelerations in [m/s²].
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import re
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from ..disturbances import NOMINAL, Disturbances
from ..errors import UprightError, short_repr
from ..vocabulary import LONGEST_OFFSET_M, LONGEST_RUN_S, MODES, PHYSICS


@dataclass(frozen=True)
class CampaignTag:
    """The campaign a run belongs to, recorded in its log: the campaign's name, its file, and
    the first 16 hex digits of the SHA-256 of that file's bytes."""

    name: str
    file: str
    digest: str


@dataclass(frozen=True)
class SimOptions:
    """Everything that defines a run (recorded in the log's metadata).

    goal: EE goal offset from its initial position, world frame [m]; duration [s];
    mu_noise: relative standard deviation of seeded perturbations of the simulated friction
    coefficients (0: none); physics_dt, control_period [s]. latency: "none", "measured" or a
    fixed delay [s] between an update's state and its plan taking effect; compensate_latency:
    each update plans from the state predicted for the time its plan will take effect.
    mu_scale, mass_error, com_error [m], pose_error [m], vibration [m/s²], tracking_lag [s],
    com_offset [m] (of com_offset_object, or every object), inertia_scale: the simulator-only
    disturbances of :mod:`upright_cli.disturbances`. campaign: the
    campaign the run is part of (None for a single run); it is provenance, not an option of
    the run's physics (:func:`options_digest` leaves it out). Bounds: :data:`OPTIONS`.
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
    physics: str = PHYSICS[0]  # the simulator: pybullet or mujoco (docs/design.md §Two physics engines)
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
    com_offset: tuple[float, float, float] | None = None
    com_offset_object: str | None = None
    inertia_scale: float = 1.0
    campaign: CampaignTag | None = None
    realtime: bool = False  # robot server and controller as two processes on the wall clock (upright_cli.runtime)
    task: str | None = None  # a task file (upright_cli.tasks): waypoints or a path instead of the goal

    def disturbances(self):
        """The run's :class:`~upright_cli.disturbances.Disturbances`."""
        return Disturbances(**{name: getattr(self, name) for name in NOMINAL})


#: A run name is one file-name component: it can never point outside the output directory.
NAME_PATTERN = re.compile(r"^[A-Za-z0-9_][A-Za-z0-9_.,+=-]{0,99}$")
LATENCIES = ("none", "measured")


def _number(x) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x)


def _solvers() -> tuple[str, ...]:
    from ..mpc.config import SOLVERS  # the controller's list, read when first needed

    return SOLVERS


@dataclass(frozen=True)
class Option:
    """One run option: what values it takes, its help text, and its unit.

    kind: "number" (a finite float in [lo, hi], (lo, hi] when ``lo_open``), "integer" (a whole
    number in [lo, hi]), "goal" (3 finite numbers each within ±hi), "latency" ("none",
    "measured" or a delay in [lo, hi]), "choice" (one of ``choices``), "flag" (true/false),
    "text" (a non-empty string: a file or a shipped name), "path" (a non-empty path), "name"
    (one plain file-name component, :data:`NAME_PATTERN`). nullable: None is allowed (the
    option's "not set"). ``want`` overrides the generated "must be ..." phrase."""

    name: str
    kind: str
    help: str
    lo: float | None = None
    hi: float | None = None
    lo_open: bool = False
    unit: str = ""
    nullable: bool = False
    choices: tuple[str, ...] | Callable[[], tuple[str, ...]] = ()
    want: str = ""

    def options(self) -> tuple[str, ...]:
        """The values of a "choice" (or the words of a "latency")."""
        if self.kind == "latency":
            return LATENCIES
        return self.choices() if callable(self.choices) else self.choices

    def range_text(self) -> str:
        """``[lo, hi] unit`` (or ``(lo, hi]``)."""
        unit = f" {self.unit}" if self.unit else ""
        return f"{'(' if self.lo_open else '['}{self.lo:g}, {self.hi:g}]{unit}"

    def requirement(self) -> str:
        """What a valid value is, as the rest of "must be ..."."""
        if self.want:
            return self.want
        null = "null or " if self.nullable else ""
        if self.kind == "number":
            return f"{null}a finite number in {self.range_text()}"
        if self.kind == "integer":
            return f"{null}a whole number in [{self.lo:g}, {self.hi:.0f}]"
        if self.kind == "goal":
            return f"{null}3 finite numbers within ±{self.hi:g} {self.unit}"
        if self.kind == "latency":
            return f"one of {', '.join(LATENCIES)} or a delay in {self.range_text()}"
        if self.kind == "choice":
            return f"{null}one of {', '.join(self.options())}"
        if self.kind == "flag":
            return "true or false"
        if self.kind == "name":
            return "a plain file name: letters, digits and _ . , + = - (at most 100), no path separators"
        return f"{null}a path" if self.kind == "path" else f"{null}a non-empty text"

    def _in_range(self, x) -> bool:
        return (x > self.lo if self.lo_open else x >= self.lo) and x <= self.hi

    def accepts(self, value) -> bool:
        """Whether ``value`` is valid for this option (its type and bounds)."""
        if value is None:
            return self.nullable
        k = self.kind
        if k == "number":
            return _number(value) and self._in_range(value)
        if k == "integer":
            return isinstance(value, int) and not isinstance(value, bool) and self.lo <= value <= self.hi
        if k == "goal":
            return (isinstance(value, (tuple, list)) and len(value) == 3
                    and all(_number(g) and abs(g) <= self.hi for g in value))
        if k == "latency":
            return (isinstance(value, str) and value in LATENCIES) or (_number(value) and self._in_range(value))
        if k == "choice":
            return isinstance(value, str) and value in self.options()
        if k == "flag":
            return isinstance(value, bool)
        if k == "name":
            return isinstance(value, str) and NAME_PATTERN.match(value) is not None
        return isinstance(value, str) and value.strip() != ""

    def problem(self, value) -> str | None:
        """Why ``value`` is not valid ("must be ... (got ...)"), or None if it is."""
        if self.accepts(value):
            return None
        return f"must be {self.requirement()} (got {short_repr(value)})"

    def text(self, value) -> str:
        """The command-line word for ``value``, :meth:`parse`'s inverse: a goal as ``dx,dy,dz``
        (each number with ``g``), anything else as ``str`` gives it."""
        if self.kind == "goal":
            return ",".join(f"{g:g}" for g in value)
        return str(value)

    def parse(self, text: str):
        """The value a command-line word stands for (a number for numeric kinds, a tuple for
        a goal ``dx,dy,dz``); what cannot be read is returned as is, for :meth:`problem` to
        refuse. Only the parsing lives here: the bounds are :meth:`accepts`'."""
        if not isinstance(text, str):
            return text
        try:
            if self.kind == "number" or (self.kind == "latency" and text not in LATENCIES):
                return float(text)
            if self.kind == "integer":
                return int(text)
            if self.kind == "goal":
                parts = tuple(float(p) for p in text.split(","))
                return parts if len(parts) == 3 else text
        except ValueError:
            return text
        return text


_DISTURBANCE = "Disturbance: "
#: Every run option, declared once (the order of SimOptions' fields).
OPTIONS: dict[str, Option] = {o.name: o for o in (
    Option("arrangement", "text", "Arrangement file, or the name of a shipped one (bottle, arch, cups, dice, box, wedge).",
           want="a file or a shipped name"),
    Option("robot", "text", "Robot file, or the name of a shipped one (thing, ur10, panda) [default: thing, the paper's "
           "Ridgeback + UR10].", nullable=True, want="a robot file or a shipped robot's name"),
    Option("mode", "choice", "Balancing constraints [default: the config's mode, robust].", nullable=True,
           choices=MODES),
    Option("goal", "goal", "Goal offset of the EE from its initial position, world frame [m].", hi=LONGEST_OFFSET_M,
           unit="m"),
    Option("duration", "number", "Simulated time [s] (with --task and no --duration: the task's own).", lo=0.0, hi=LONGEST_RUN_S, lo_open=True, unit="s"),
    Option("solver", "choice", "QP solver [default: the config's, auto: daqp on the condensed QP without "
           "contact-force variables, else piqp]; piqp-ldlt and piqp-multistage fix piqp's KKT solver.",
           nullable=True, choices=_solvers),
    Option("config_path", "path", "Controller configuration YAML overriding the shipped defaults.", nullable=True),
    Option("scenario", "path", "Scenario file: the base's start (base_home), static obstacle spheres, sudden spheres "
           "that appear or jump mid-run (the controller learns of them then), and thrown balls it must dodge.",
           nullable=True),
    Option("out", "path", "Directory for the run's MCAP log.", want="a directory path"),
    Option("name", "name", "Log file name prefix, a plain file name [default: arrangement-mode-goal].", nullable=True),
    Option("seed", "integer", "Seed of the run's random perturbations.", lo=0, hi=2**32 - 1),
    Option("mu_noise", "number", "Relative std. dev. of seeded perturbations of the simulated friction coefficients.",
           lo=0.0, hi=1.0),
    Option("gui", "flag", "Watch in the PyBullet window (needs a display)."),
    Option("physics", "choice", "Physics engine: pybullet, or mujoco (the optional extra upright-cli[mujoco]; "
           "docs/design.md §Two physics engines).", choices=PHYSICS),
    Option("latency", "latency", "none: plans apply at once (as in the paper's simulations); measured: after their "
           "compute time; a number: after that fixed delay [s].", lo=0.0, hi=1.0, unit="s"),
    Option("compensate_latency", "flag", "Plan each update from the state predicted for when its plan takes effect "
           "(the fixed --latency, or the previous update's compute time with measured)."),
    Option("physics_dt", "number", "Physics time step [s].", lo=1e-4, hi=0.01, unit="s"),
    Option("control_period", "number", "Time between MPC updates [s], a whole number of physics_dt.", lo=0.001, hi=0.1,
           unit="s"),
    Option("log_file", "path", "Exact log path (campaigns).", nullable=True),
    Option("mu_scale", "number", _DISTURBANCE + "every simulated friction coefficient is this times the file's mu.",
           lo=0.01, hi=10.0),
    Option("mass_error", "number", _DISTURBANCE + "each object's true mass is nominal x U[1-R, 1+R] (seeded).",
           lo=0.0, hi=0.9),
    Option("com_error", "number", _DISTURBANCE + "each object's true CoM is moved by U[-D, D] per axis [m] (seeded).",
           lo=0.0, hi=0.1, unit="m"),
    Option("pose_error", "number", _DISTURBANCE + "each object starts off its placement by U[-D, D] in x and y [m] "
           "(seeded).", lo=0.0, hi=0.1, unit="m"),
    Option("vibration", "number", _DISTURBANCE + "5-30 Hz base vibration growing with base speed; the RMS EE "
           "acceleration at 1 m/s [m/s^2] (seeded).", lo=0.0, hi=50.0, unit="m/s²"),
    Option("tracking_lag", "number", _DISTURBANCE + "joints follow the velocity command (sent at 125 Hz) through a "
           "first-order lag of this time constant [s] [default: ideal tracking].", lo=0.0, hi=1.0, unit="s",
           nullable=True),
    Option("com_offset", "goal", _DISTURBANCE + "every object's true CoM (or --com-offset-object's) is moved by "
           "exactly DX,DY,DZ in its own frame [m], on top of --com-error.", hi=1.0, unit="m", nullable=True),
    Option("com_offset_object", "text", "The one object --com-offset moves [default: every object].", nullable=True,
           want="an object's name"),
    Option("inertia_scale", "number", _DISTURBANCE + "each object's true inertia about its CoM is this times the "
           "nominal (its mass unchanged).", lo=0.01, hi=10.0),
    Option("realtime", "flag", "Run the robot server (PyBullet on the wall clock) and the controller as two processes "
           "on loopback, as on a robot; the summary adds a realtime block (docs/design.md §Runtime)."),
    Option("task", "path", "Task file instead of --goal: waypoints, a tray path or a joint-space path (tasks/*.yaml, "
           "or the CSV of `upright plan --export`); the summary adds a task block (docs/design.md §Tasks).",
           nullable=True, want="a task file"),
)}

#: Command-line flags of the run options whose flag is not ``--`` + the name with dashes.
_FLAGS = {"arrangement": ("--arrangement", "-a"), "robot": ("--robot", "-r"), "mode": ("--constraints", "-c"),
          "goal": ("--goal", "-g"), "config_path": ("--config",), "duration": ("--duration", "-d"), "out": ("--out", "-o")}


def cli_flags(name: str) -> tuple[str, ...]:
    """The command-line flags of the run option ``name`` (the long one first)."""
    return _FLAGS.get(name, ("--" + name.replace("_", "-"),))


#: Bounds of a run's options, for callers that name one (read from :data:`OPTIONS`).
MAX_DURATION = OPTIONS["duration"].hi  # [s]
MAX_GOAL = OPTIONS["goal"].hi  # |goal offset component| [m]
MAX_SEED = int(OPTIONS["seed"].hi)
MAX_LATENCY = OPTIONS["latency"].hi  # a fixed delay [s]


def option_problems(opt: SimOptions) -> list[tuple[str, str]]:
    """(option, problem) for every option of ``opt`` that is out of its type or bounds (empty if
    none), each checked by its :data:`OPTIONS` entry, and the rules between two options:
    control_period is a whole number of physics_dt; no gui with MuJoCo. Checks values only; the files they name
    are read when the run is set up."""
    bad = [(name, p) for name, o in OPTIONS.items() if (p := o.problem(getattr(opt, name))) is not None]
    c, h = opt.control_period, opt.physics_dt
    if not any(name in ("control_period", "physics_dt") for name, _ in bad):
        ratio = c / h
        if round(ratio) < 1 or abs(ratio - round(ratio)) >= 1e-6:
            bad.append(("control_period", f"must be a whole number of physics_dt ({h:g} s) (got {short_repr(c)})"))
    if opt.gui is True and opt.physics == "mujoco":
        from .mujoco_world import NO_GUI  # no MuJoCo import: the message only

        bad.append(("gui", NO_GUI))
    if opt.campaign is not None and not isinstance(opt.campaign, CampaignTag):
        bad.append(("campaign", f"must be a CampaignTag or None (got {short_repr(opt.campaign)})"))
    return bad


def check_options(opt: SimOptions, source: str = "") -> None:
    """Raise :class:`UprightError` naming the first bad option of ``opt`` (prefixed with
    ``source``)."""
    bad = option_problems(opt)
    if bad:
        name, problem = bad[0]
        raise UprightError(f"{source}option '{name}': {problem}")


def pydantic_type(name: str) -> Any:
    """A pydantic field type for the option ``name`` in another schema (a campaign's grid
    keys): any value, checked by the option's own :meth:`Option.problem`, so the schema's
    bounds are the option's."""
    from typing import Annotated

    from pydantic import BeforeValidator
    from pydantic_core import PydanticCustomError

    def check(value):
        option = OPTIONS[name]  # looked up when used: the table is the one place
        if not option.accepts(value):
            raise PydanticCustomError("run_option", "must be {want}", {"want": option.requirement()})
        return tuple(value) if option.kind == "goal" and value is not None else value

    return Annotated[Any, BeforeValidator(check)]


#: Options that say where a run is written or how it is watched, not what it computes: the
#: digest of a run leaves them out (and leaves out the campaign tag, which changes with any
#: byte of the campaign file).
_NOT_DIGESTED = ("out", "log_file", "name", "gui", "campaign")


def options_digest(opt) -> str:
    """First 16 hex digits of the SHA-256 of the canonical JSON (sorted keys, no spaces) of the
    options that decide a run's result (all but :data:`_NOT_DIGESTED`). ``opt``: a
    :class:`SimOptions`, or the mapping of its fields a log records. Numeric options as
    floats (a goal as a list of them), so 10 and 10.0 give one digest."""
    items = opt.items() if isinstance(opt, dict) else ((f.name, getattr(opt, f.name)) for f in dataclasses.fields(opt))
    d = {k: v for k, v in items if k not in _NOT_DIGESTED}
    for later in ("realtime", "task"):  # logs from before an option existed keep their digest
        if not d.get(later):
            d.pop(later, None)
    if d.get("physics") == PHYSICS[0]:
        d.pop("physics")
    for k, v in d.items():
        kind = OPTIONS[k].kind if k in OPTIONS else ""
        if kind == "goal" and isinstance(v, (list, tuple)):
            d[k] = [float(g) for g in v]
        elif kind in ("number", "latency") and _number(v):
            d[k] = float(v)
    text = json.dumps(d, sort_keys=True, separators=(",", ":"), allow_nan=False)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def log_identity(opt: SimOptions) -> dict:
    """The keys a run adds to its log's ``upright`` metadata record: ``options_digest``
    (:func:`options_digest`) and, for a campaign's run, ``campaign`` = {name, file, digest}."""
    keys: dict = {"options_digest": options_digest(opt)}
    if opt.campaign is not None:
        keys["campaign"] = dataclasses.asdict(opt.campaign)
    return keys
