"""Reading runs into table rows: one row per complete, well-formed log (see the package docstring)."""

from __future__ import annotations

import math
from pathlib import Path

from ..disturbances import SWEPT
from ..errors import UprightError
from ..robot_file import DEFAULT_ROBOT
from ..sim.options import OPTIONS
from ..sim.summary import Fields, MalformedRecord, SimSummary
from ..vocabulary import DEFAULT_SOLVER, PHYSICS
from .logs import find_logs, read_log

#: The label of runs made with the shipped controller configuration (no ``--config`` file).
DEFAULT_CONFIG = "default"


def config_label(config_path) -> str:
    """The series label of a controller configuration file: its folder and stem
    (``analysis/slack/exact.yaml`` -> ``slack/exact``; two files of one stem stay apart),
    :data:`DEFAULT_CONFIG` without one."""
    if not config_path:
        return DEFAULT_CONFIG
    p = Path(config_path)
    return f"{p.parent.name}/{p.stem}" if p.parent.name else p.stem


def _run_row(rel: str, cfg, s: SimSummary, dropped_at: dict | None = None) -> dict:
    """One table row from a log's configuration and its summary (read by
    :meth:`SimSummary.from_dict`) and the time each dropped object fell (``dropped_at``, written
    beside the summary; None in older logs); raises :class:`MalformedRecord` (with the field at fault) on
    a configuration the report could not use, so one bad log cannot abort the report."""
    c = Fields("config", cfg)
    goal = c.vector("goal_offset", 3)
    opts = c.sub("options")
    robot = c.opt("robot", str) or DEFAULT_ROBOT  # older logs: the paper's
    label = config_label(opts.opt("config_path", str))
    if robot != DEFAULT_ROBOT:  # another robot is another series, like another controller
        label = f"{label} on {robot}"
    if opts.flag("realtime", False):  # real timing is another experiment than the synchronous loop's
        label = f"{label} real time"
    physics = opts.opt("physics", str) or PHYSICS[0]  # older logs: PyBullet's
    if physics != PHYSICS[0]:  # another contact model is another experiment, never averaged with PyBullet's
        label = f"{label} in {physics}"
    scenario = c.opt("scenario", str)
    mu_noise = opts.num("mu_noise", default=None, null=True)
    task = c.opt("task", str)
    row = {"file": rel, "robot": robot, "physics": physics, "arrangement": c.text("arrangement"), "mode": c.text("mode"),
           # a task's runs are cells of their task, not of the goal their options carry unused
           "goal": f"task:{Path(task).stem}" if task else OPTIONS["goal"].text(goal),
           "task": Path(task).stem if task else "",
           "scenario": Path(scenario).stem if scenario else "", "config": label,
           "duration_s": opts.num("duration", minimum=0),
           "solver": c.opt("solver", str),
           "solver_setting": _solver_setting(c),
           "seed": c.opt("seed", int), "mu_noise": None if math.isnan(mu_noise) else mu_noise,
           "latency": opts.opt("latency", str, int, float),
           "compensate_latency": opts.flag("compensate_latency", False),
           # a lag with a latency is "several" disturbances: the lag's own column keeps it
           "tracking_lag": opts.num("tracking_lag", default=None, null=True),
           "controller_id": _controller_id(cfg.get("controller"), bool(task)),
           "slack_model": _slack_model(cfg.get("controller"))}
    row.update(_disturbance_of(opts.d))
    cms = s.compute_ms
    row.update({
        "sim_s": s.sim_s,
        "error_max_mm": 1e3 * max(s.max_error_m.values()), "dropped": bool(s.dropped),
        "dropped_objects": ";".join(s.dropped),
        "compute_mean_ms": cms["mean"], "compute_p95_ms": cms["p95"], "compute_max_ms": cms["max"],
        "compute_min_ms": cms["min"], "goal_distance_m": s.goal_distance_m, "failed_updates": s.failed_updates,
        "wall_s": s.wall_s, "updates": s.updates, "fallback_updates": s.fallback_updates,
        "compute_all_mean_ms": _nan((s.compute_ms_all or {}).get("mean")),
        "compute_all_max_ms": _nan((s.compute_ms_all or {}).get("max")),
        "commands_limited_s": s.commands_limited_s, "braking_s": s.braking_s,
        "first_drop_s": _first_drop(dropped_at)})
    row.update({f"error_{n}_mm": 1e3 * e for n, e in s.max_error_m.items()})
    row.update(_scenario_columns(s.scenario))
    row.update(_realtime_columns(s.realtime))
    row.update(_task_columns(s.task))
    row["vibration_measured"] = _measured_level(s.disturbances)
    return row


def _realtime_columns(rt: dict | None) -> dict:
    """A real-time run's timing (none for a synchronous run): deadline misses as a share of the
    updates, the state age's p99 [ms], the server watchdog's stops, and the share of the
    machine's time the hypervisor stole during the run [%] (NaN where the log does not say)."""
    if rt is None:
        return {}
    machine = rt.get("machine") if isinstance(rt.get("machine"), dict) else {}
    return {"deadline_miss_pct": 100.0 * rt["deadline_misses"] / max(1, rt["updates"]),
            "state_age_p99_ms": _nan(rt["state_age_ms"]["p99"]), "watchdog_stops": rt["watchdog_stops"],
            "steal_pct": _nan(machine.get("steal_pct"))}


def _task_columns(task: dict | None) -> dict:
    """A task's progress (none without a task): its kind, a tray path's nominal speed [m/s], the
    tracking error's mean, p95 and max [mm] (a joint path's tray error), the waypoints reached of
    how many, and when the task was complete [s] (NaN: never)."""
    if task is None:
        return {}
    track = task.get("tracking_error_m") or {}
    out = {"task_kind": task["kind"], "path_speed_mps": _nan(task.get("path_speed_mps")),
           "time_to_complete_s": _nan(task.get("time_to_complete_s"))}
    out.update({f"tracking_{k}_mm": 1e3 * _nan(track.get(k)) for k in ("mean", "p95", "max")})
    if "waypoints" in task:
        out.update(waypoints_reached=task["waypoints_reached"], waypoints=task["waypoints"])
    return out


def _campaign_columns(u: Fields) -> dict:
    """Which campaign a run was made by, as its log's ``upright`` metadata records it (absent
    in logs of single runs and of older versions: empty): the campaign's name and file, the
    digest of the file's bytes when the run was made, and the digest of the run's resolved
    options."""
    out = {"campaign": "", "campaign_file": "", "campaign_digest": "",
           "options_digest": u.opt("options_digest", str) or ""}
    if u.d.get("campaign") is not None:
        c = u.sub("campaign")
        out.update(campaign=c.text("name"), campaign_file=c.text("file", what="a file name"),
                   campaign_digest=c.text("digest", what="a digest"))
    return out


def _measured_level(d: dict | None) -> float:
    """The vibration level a run realised [m/s² per m/s] (NaN if it had none or did not say)."""
    measured = (d or {}).get("measured") or {}
    v = measured.get("ee_hp_accel_rms_per_base_speed")
    return float(v) if v is not None and d.get("vibration_mps2") else math.nan


def _scenario_columns(sc: dict | None) -> dict:
    """Obstacle clearances and the first projectile's metrics (if the run had a scenario)."""
    if sc is None:
        return {}
    out = {}
    clear = [d for d in sc["obstacle_clearance_m"].values() if d is not None]
    if clear:
        out["obstacle_clearance_min_mm"] = 1e3 * min(clear)
    for name, p in sc["projectiles"].items():
        out.update({"projectile": str(name), "collision_after_launch_s": _nan(p["collision_after_launch_s"]),
                    "reaction_time_s": _nan(p["reaction_time_s"]),
                    "penetration_initial_mm": 1e3 * p["penetration_initial_m"],
                    "penetration_actual_mm": 1e3 * p["penetration_actual_m"], "ball_hit_tray": p["hit_tray_or_objects"]})
        break
    return out


def _nan(v) -> float:
    return math.nan if v is None else float(v)


def _first_drop(dropped_at) -> float:
    """When the first object fell [s] (NaN: none fell, or the log does not say)."""
    times = [t for t in (dropped_at or {}).values() if _is_number(t) and math.isfinite(t)] \
        if isinstance(dropped_at, dict) else []
    return float(min(times)) if times else math.nan


def collect_runs(root: str | Path):
    """(DataFrame with one row per complete, well-formed run, [(file, reason)] of the logs
    skipped). Columns: see :func:`_run_row`; errors in mm, compute times in ms, durations in s."""
    import pandas as pd

    root = Path(root)
    if not root.is_dir():
        raise UprightError(f"{root}: not a directory of run logs")
    rows, skipped = [], []
    for log in find_logs(root):
        rel = log.name
        if log.reason is not None:
            skipped.append((rel, log.reason))
            continue
        try:
            run = read_log(log)
        except UprightError as exc:
            skipped.append((rel, str(exc).removeprefix(f"{log.path}: ")))
            continue
        if run.summary is None:
            skipped.append((rel, "incomplete log: no end-of-run summary (the run was killed or crashed)"))
            continue
        try:
            if not run.config:
                raise MalformedRecord("no configuration (the log has no 'config' metadata)")
            summary = SimSummary.from_dict(run.summary)
            if summary.interrupted:
                skipped.append((rel, f"interrupted after {summary.sim_s:.2f} s of simulated time"))
                continue
            row = _run_row(rel, run.config, summary, run.summary.get("dropped_at")) | _campaign_columns(Fields("metadata 'upright'", run.upright))
        except MalformedRecord as exc:
            skipped.append((rel, f"malformed log: {exc}"))
            continue
        rows.append(row)
    return _distinguish(pd.DataFrame(rows)), skipped


#: The disturbances a sweep varies, with their nominal values (the run options of that name).
DISTURBANCES = SWEPT
#: columns of a run's row whose cells are a number or a word (a latency: 0.05 [s], "none",
#: "measured"); :func:`upright_cli.report.table_text.read_csv` reads them back as such
MIXED_COLUMNS = ("latency",)
#: columns of a run's row that are text even when every cell is digits (hex digests)
TEXT_COLUMNS = ("campaign_digest", "options_digest", "controller_id")


def _is_number(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def _disturbance_of(opts: dict) -> dict:
    """``disturbance``: the one option of :data:`DISTURBANCES` a run sets away from nominal
    ("" for none, ``several`` for more), ``level`` its value (NaN for none; a latency of
    ``measured`` is not a level and counts as no disturbance)."""
    off = {}
    for key, nominal in DISTURBANCES.items():
        v = opts.get(key, nominal)
        if key == "latency" and not _is_number(v):
            continue
        if v is not None and v != nominal and not (key == "latency" and v == 0):
            off[key] = v
    if not off:
        return {"disturbance": "", "level": math.nan}
    if len(off) > 1:
        return {"disturbance": "several", "level": math.nan}
    (key, v), = off.items()
    return {"disturbance": key, "level": float(v) if _is_number(v) else math.nan}


def _controller_id(controller, task: bool = False) -> str:
    """A short digest of the resolved controller configuration a log records ("" if none),
    without the constraint mode (a bar of every figure), the solver (labelled on its own) and,
    for a task's run, the weights tasks set (:data:`upright_cli.tasks.run.TASK_WEIGHTS`: the
    task's, not the controller's)."""
    import hashlib
    import json

    if not isinstance(controller, dict):
        return ""
    rest = {k: v for k, v in controller.items() if k not in ("mode", "solver")}
    if task and isinstance(rest.get("weights"), dict):
        from ..tasks.run import TASK_WEIGHTS

        set_by_tasks = {weight for weight, _ in TASK_WEIGHTS.values()}
        rest["weights"] = {k: v for k, v in rest["weights"].items() if k not in set_by_tasks}
    return hashlib.sha1(json.dumps(rest, sort_keys=True, default=str).encode()).hexdigest()[:6]


def _slack_model(controller) -> str:
    """How the run's controller softened its QP, in words ("" where the log does not say)."""
    slack = controller.get("slack") if isinstance(controller, dict) else None
    if not isinstance(slack, dict) or not {"equalities", "grouping"} <= set(slack):
        return ""
    return f"{slack['equalities']} equalities, a slack per {slack['grouping']}"


def _solver_setting(c: Fields) -> str | None:
    """The solver a run's configuration asked for (``auto`` picks one per problem; the log's
    ``solver`` is the one that solved), or, in logs without it, the one that solved."""
    controller = c.d.get("controller")
    asked = controller.get("solver") if isinstance(controller, dict) else None
    return asked if isinstance(asked, str) else c.opt("solver", str)


def _distinguish(df):
    """Make ``config`` name one experiment: runs whose solver setting or latency differ from the
    default (auto, none) get it appended (``default solver=clarabel``; runs of versions whose
    default was piqp: ``default solver=piqp``), latency-compensated runs ``compensated``, and a label that still covers
    several resolved controller configurations (two folders' ``fast.yaml``) gets each one's digest,
    so no series averages different controllers."""
    if df.empty:
        return df
    df = df.copy()
    extra = (df["solver_setting"].map(lambda s: f" solver={s}" if s not in (None, DEFAULT_SOLVER) else "")
             # a fixed delay is a disturbance (the ``disturbance`` column), not another controller
             + df["latency"].map(lambda v: f" latency={v}" if isinstance(v, str) and v != "none" else "")
             # compensation changes what the controller does with a latency: another controller
             + df["compensate_latency"].map(lambda c: " compensated" if c else ""))
    df["config"] = df["config"] + extra
    ids = df.groupby("config")["controller_id"].transform("nunique")
    df.loc[ids > 1, "config"] = df.loc[ids > 1, "config"] + " #" + df.loc[ids > 1, "controller_id"]
    return df
