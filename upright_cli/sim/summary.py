"""What a run measured: :class:`SimSummary`, the ``--json`` output and the log's
``/run/summary`` (docs/design.md §One control step and the metrics), written by the simulator
and read back, by the report among others, through :meth:`SimSummary.from_dict`: one model for
both sides, so the reader cannot drift from the writer.

Compute time is the wall time of the whole policy update call, summarised as mean, p95, max
and min in [ms] over the updates of the first :data:`COMPUTE_WINDOW_S` (``compute_ms``) and
over every update (``compute_ms_all``).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field

import numpy as np

from ..errors import UprightError, short_repr

#: Compute time is summarised over the updates of the first 6 s, as in the paper's Fig. 5
#: (runs last 10 s; later updates hold a robot that has arrived) [s].
COMPUTE_WINDOW_S = 6.0


def _compute_stats(walls) -> dict[str, float]:
    """mean, p95, max, min of update wall times given in [s], in [ms] (NaN when there are none)."""
    ms = np.array(walls) * 1e3 if len(walls) else np.array([math.nan])
    return {"mean": float(ms.mean()), "p95": float(np.percentile(ms, 95)), "max": float(ms.max()), "min": float(ms.min())}


def compute_summaries(updates) -> tuple[dict[str, float], dict[str, float]]:
    """(compute_ms, compute_ms_all) of ``updates``, (update time [s], wall time [s]) pairs: the
    stats of those before :data:`COMPUTE_WINDOW_S`, and of all."""
    return (_compute_stats([w for tu, w in updates if tu < COMPUTE_WINDOW_S]),
            _compute_stats([w for _, w in updates]))


# ------------------------------------------------------------------------------------------------
# Reading a log's JSON records back, field by field
# ------------------------------------------------------------------------------------------------


class MalformedRecord(UprightError):
    """A log's record (its configuration or summary) lacks a field or has one of the wrong
    type; the message names the field: ``summary field 'compute_ms.max': required but missing``."""


_REQUIRED = object()


class Fields:
    """Typed reads of one JSON object of a log record. ``record`` names the record
    (``summary``, ``config``), ``path`` the object's place in it (dotted, "" at the top); every
    read raises :class:`MalformedRecord` naming the field. JSON null and a missing key are
    told apart: ``default`` applies only to a missing key."""

    def __init__(self, record: str, d, path: str = ""):
        self.record, self.path = record, path
        if not isinstance(d, dict):
            raise MalformedRecord(f"{self.name()}: expected a mapping (got {type(d).__name__} {short_repr(d, 40)})")
        self.d = d

    def name(self, key: str | None = None) -> str:
        """How a message names the field ``key`` (this object itself when None)."""
        p = ".".join(x for x in (self.path, key) if x)
        return f"{self.record} field '{p}'" if p else self.record

    def bad(self, key: str | None, expected: str, value) -> MalformedRecord:
        return MalformedRecord(f"{self.name(key)}: expected {expected} (got {short_repr(value, 40)})")

    def get(self, key: str, default=_REQUIRED):
        if key not in self.d:
            if default is _REQUIRED:
                raise MalformedRecord(f"{self.name(key)}: required but missing")
            return default
        return self.d[key]

    def num(self, key: str, *, minimum: float | None = None, null: bool = False, default=_REQUIRED) -> float:
        """A finite number (null: NaN when ``null``); at least ``minimum`` when given."""
        return number(self.get(key, default), self, key, minimum=minimum, null=null)

    def count(self, key: str, default=_REQUIRED) -> int:
        v = self.get(key, default)
        if not isinstance(v, int) or isinstance(v, bool) or v < 0:
            raise self.bad(key, "a count", v)
        return v

    def flag(self, key: str, default=_REQUIRED) -> bool:
        v = self.get(key, default)
        if not isinstance(v, bool):
            raise self.bad(key, "true or false", v)
        return v

    def text(self, key: str, default=_REQUIRED, what: str = "a name") -> str:
        """A non-empty string (``what`` it is, for the message)."""
        v = self.get(key, default)
        if not isinstance(v, str) or not v:
            raise self.bad(key, what, v)
        return v

    def opt(self, key: str, *types: type):
        """The value if it is null (or missing) or one of ``types`` (a JSON true is no int)."""
        v = self.d.get(key)
        if v is not None and (not isinstance(v, types) or isinstance(v, bool) and bool not in types):
            raise self.bad(key, " or ".join(t.__name__ for t in types) + " or null", v)
        return v

    def names(self, key: str, default=_REQUIRED) -> list[str]:
        v = self.get(key, default)
        if not isinstance(v, list) or not all(isinstance(x, str) for x in v):
            raise self.bad(key, "a list of names", v)
        return list(v)

    def vector(self, key: str, n: int) -> list[float]:
        """n finite numbers."""
        v = self.get(key)
        if not isinstance(v, list) or len(v) != n:
            raise self.bad(key, f"{n} numbers", v)
        return [number(x, self, f"{key}.{i}") for i, x in enumerate(v)]

    def sub(self, key: str, default=_REQUIRED) -> Fields:
        """The JSON object at ``key``; ``default`` (a dict) for a missing key."""
        return Fields(self.record, self.get(key, default), ".".join(x for x in (self.path, key) if x))


def number(v, where: Fields, key: str | None, *, minimum: float | None = None, null: bool = False) -> float:
    """``v`` as a float: finite (null is NaN when ``null``), at least ``minimum`` when given."""
    if v is None and null:
        return math.nan
    if not isinstance(v, (int, float)) or isinstance(v, bool) or not math.isfinite(v):
        raise where.bad(key, "a finite number", v)
    if minimum is not None and v < minimum:
        raise where.bad(key, f"a number >= {minimum:g}", v)
    return float(v)


def _compute(f: Fields) -> dict[str, float]:
    """Compute-time stats [ms]: mean, p95, max (and min, absent in older logs); null (NaN) when
    no update fell in the window (a run shorter than one control period)."""
    out = {k: f.num(k, null=True, minimum=0) for k in ("mean", "p95", "max")}
    out["min"] = f.num("min", null=True, minimum=0, default=None)
    return out


def _scenario(f: Fields) -> dict:
    """The scenario metrics (:meth:`ScenarioTracker.summary`): obstacle clearances [m] (null:
    the obstacle never appeared) and per projectile its collision and reaction times [s] (null:
    the ball would never have hit the standing robot), penetrations [m] and whether it hit."""
    clear = f.sub("obstacle_clearance_m", {})
    out = {"obstacle_clearance_m": {n: _none(clear.num(n, null=True)) for n in clear.d}, "projectiles": {}}
    projectiles = f.sub("projectiles", {})
    for name in projectiles.d:
        p = projectiles.sub(name)
        out["projectiles"][name] = p.d | {
            "collision_after_launch_s": _none(p.num("collision_after_launch_s", null=True)),
            "reaction_time_s": _none(p.num("reaction_time_s", null=True)),
            "penetration_initial_m": p.num("penetration_initial_m", minimum=0),
            "penetration_actual_m": p.num("penetration_actual_m", minimum=0),
            "hit_tray_or_objects": p.flag("hit_tray_or_objects")}
    return f.d | out


def _disturbances(f: Fields) -> dict:
    """The disturbance settings and what was measured; only the measured vibration level is
    read by number (null when the run had no vibration)."""
    measured = f.sub("measured", {})
    if "ee_hp_accel_rms_per_base_speed" in measured.d:
        measured.num("ee_hp_accel_rms_per_base_speed", null=True, minimum=0)
    return dict(f.d)


def _realtime(f: Fields) -> dict:
    """A real-time run's timing block: its spreads [ms] and counts checked, the rest as written."""
    out = dict(f.d)
    for key in ("period_ms", "state_age_ms", "command_gaps_ms"):
        g = f.sub(key)
        out[key] = {s: g.num(s, minimum=0, null=True) for s in ("median", "p99", "max")}
    for key in ("deadline_misses", "updates", "watchdog_stops"):
        out[key] = f.count(key)
    return out


def _task(f: Fields) -> dict:
    """A task's block (:meth:`upright_cli.tasks.TaskRun.summary`): its kind, the tracking-error
    spreads [m, rad] (null: nothing measured) and counts checked, the rest as written."""
    out = dict(f.d) | {"kind": f.text("kind")}
    for key in ("tracking_error_m", "tracking_error_rad"):
        if f.d.get(key) is not None:
            g = f.sub(key)
            out[key] = {s: g.num(s, minimum=0) for s in ("mean", "p95", "max")}
    for key in ("waypoints_reached", "waypoints"):
        if key in f.d:
            out[key] = f.count(key)
    done = f.num("time_to_complete_s", minimum=0, null=True, default=None)
    out["time_to_complete_s"] = _none(done)
    return out


def _none(x: float):
    return None if math.isnan(x) else x


@dataclass(frozen=True)
class SimSummary:
    """What a run measured; ``as_dict`` is the ``--json`` output and the log's ``/run/summary``,
    :meth:`from_dict` reads it back."""

    log: str
    max_error_m: dict[str, float]
    dropped: list[str]
    goal_distance_m: float
    compute_ms: dict[str, float]  # updates in the first COMPUTE_WINDOW_S of the run (the paper's Fig. 5)
    sim_s: float
    wall_s: float
    updates: int = 0
    failed_updates: int = 0
    interrupted: bool = False
    warnings: list[str] = field(default_factory=list)
    scenario: dict | None = None  # clearances and projectile metrics (see ScenarioTracker)
    compute_ms_all: dict[str, float] | None = None  # every update of the run
    disturbances: dict | None = None  # settings, the drawn true bodies, the measured vibration
    fallback_updates: int = 0  # solver daqp: updates piqp solved instead (see /mpc/stats)
    commands_limited_s: float = 0.0  # time a command guard held a command at the robot's limits [s]
    braking_s: float = 0.0  # time the commands braked because the plan in force had run out [s]
    realtime: dict | None = None  # a real-time run's timing (upright_cli.runtime.realtime)
    task: dict | None = None  # a task's progress and tracking errors (upright_cli.tasks.run)

    def as_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_dict(cls, d) -> SimSummary:
        """The summary a log recorded (JSON: NaN was written as null and reads as NaN here),
        validated field by field: errors [m], distances [m] and times [s] finite and >= 0,
        counts whole. Fields added after a log was written take their defaults; keys this
        version does not know (``dropped_at``, written beside the summary) are ignored.
        Raises :class:`MalformedRecord` naming the field."""
        f = Fields("summary", d)
        if not f.d:
            raise MalformedRecord("summary is empty")
        errors = f.sub("max_error_m")
        if not errors.d:
            raise MalformedRecord(f"{errors.name()}: no objects")
        opt = {k: f.d[k] for k in ("scenario", "compute_ms_all", "disturbances", "realtime", "task") if f.d.get(k) is not None}
        log = f.get("log", "")
        if not isinstance(log, str):
            raise f.bad("log", "a file name", log)
        warnings = f.get("warnings", [])
        if not isinstance(warnings, list) or not all(isinstance(w, str) for w in warnings):
            raise f.bad("warnings", "a list of messages", warnings)
        return cls(
            log=log, max_error_m={str(n): errors.num(n, minimum=0) for n in errors.d},
            dropped=f.names("dropped"), goal_distance_m=f.num("goal_distance_m", minimum=0),
            compute_ms=_compute(f.sub("compute_ms")), sim_s=f.num("sim_s", minimum=0), wall_s=f.num("wall_s", minimum=0),
            updates=f.count("updates", 0), failed_updates=f.count("failed_updates", 0),
            interrupted=f.flag("interrupted", False), warnings=list(warnings),
            scenario=_scenario(f.sub("scenario")) if "scenario" in opt else None,
            compute_ms_all=_compute(f.sub("compute_ms_all")) if "compute_ms_all" in opt else None,
            disturbances=_disturbances(f.sub("disturbances")) if "disturbances" in opt else None,
            fallback_updates=f.count("fallback_updates", 0),
            commands_limited_s=f.num("commands_limited_s", minimum=0, default=0.0),
            braking_s=f.num("braking_s", minimum=0, default=0.0),
            realtime=_realtime(f.sub("realtime")) if "realtime" in opt else None,
            task=_task(f.sub("task")) if "task" in opt else None)
