"""Reports over many runs (``upright report DIR``): one table row per run, the paper's Fig. 5 and 7.

Every ``*.mcap`` under DIR (recursively, except DIR/report) is read for its configuration and
end-of-run summary. A log is skipped, with the reason, when it is not a regular file (a
symbolic link, which is never followed, a FIFO, a socket, a device), is not MCAP, was cut off
(no summary), was interrupted, or when its configuration or summary is malformed (a missing
key, a value of the wrong type, a non-finite number). A directory with no usable log is an
error (:class:`NoRunsError`), and nothing is written.

Runs are grouped into **series**: runs with the same scenario (the scenario file's stem, empty
for free space), controller configuration (``--config`` file, ``default`` without; the solver
and latency appended when they are not piqp and none, and a digest of the resolved
configuration when one label covers different ones) and duration [s]. Runs that differ only in seed, friction perturbation or where their log lies are
repeats of one experiment; runs of different series are never averaged together.

Outputs in DIR/report/ (each written to a new temporary file and renamed into place):

- ``summary.csv``: one row per run;
- ``fig5.png``: the paper's Fig. 5 from the free-space runs (no scenario) of one series, the
  default controller's if it has any, else the series with the most runs; object error on top
  (one panel per arrangement, bars grouped by goal and coloured by mode), compute time below;
  the two rows also as ``fig5_error.png`` and ``fig5_compute.png``. Every other free-space
  series gets its own ``fig5_<config>_<duration>s.png``; scenario runs are not in Fig. 5;
- ``fig7.png``: the paper's Fig. 7 from the runs with a thrown ball (likewise one series,
  others ``fig7_<config>_<duration>s.png``);
- ``robustness.png`` / ``robustness.csv`` when there are disturbance sweeps (runs with one
  disturbance of :data:`DISTURBANCES` away from nominal, and the undisturbed runs of the same
  cells as every sweep's nominal point): drop rate and object error against each level;
  disturbed runs are kept out of Fig. 5;
- ``index.html``: self-contained, the grouped table, the figures, the skipped logs and the runs.

Fig. 5 bars. Object error: mean over the runs of each run's largest object error [mm], whiskers
the smallest and largest run; a cell where any run dropped an object is a hatched bar to the
top of the axis labelled "k/n dropped". Compute time (the paper's style): the bar is the mean
over the runs of each run's mean policy-update wall time over the first 6 s (or the whole run
if shorter) [ms], the dot the slowest single update among those runs [ms].

Output safety: DIR/report and the files in it must be, if they exist, a real directory and
regular files. A symbolic link there (or a FIFO, or a directory where a file goes) is refused
with a one-line error before anything is written, so a report never writes through a link.
"""

from __future__ import annotations

import base64
import html
import math
import os
import re
import stat
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .disturbances import SWEPT
from .errors import UprightError, short_repr
from .robot_file import DEFAULT_ROBOT
from .sim.summary import Fields, MalformedRecord, SimSummary
from .vocabulary import DEFAULT_SOLVER, MODES

MODE_ORDER = list(MODES)
#: The paper's order of arrangements and goals (others follow in order of appearance).
ARRANGEMENT_ORDER = ["bottle", "arch", "cups"]
GOAL_ORDER = ["-2,1,0", "2,0,-0.25", "0,-2,0.25"]
MODE_COLOURS = {"none": "#9e9e9e", "upward": "#e69f00", "full": "#56b4e9", "robust": "#009e73", "aligned": "#cc79a7"}
#: The label of runs made with the shipped controller configuration (no ``--config`` file).
DEFAULT_CONFIG = "default"
#: The columns that identify a series (see the module docstring).
SERIES_KEYS = ["scenario", "config", "duration_s"]


class NoRunsError(UprightError):
    """A report directory holds no usable run log; ``skipped`` lists (file, reason) for each
    ``*.mcap`` that was found and why it could not be used."""

    def __init__(self, message: str, skipped: list[tuple[str, str]]):
        super().__init__(message)
        self.skipped = skipped

    def __reduce__(self):
        return (type(self), (str(self), self.skipped))


@dataclass
class Report:
    """runs: one row per readable run; skipped: (file, reason); table: grouped summary;
    files: what was written, by name; figures: per figure file name, the label of the series
    it shows and the run files it was drawn from."""

    runs: object
    skipped: list[tuple[str, str]]
    table: object
    files: dict[str, Path]
    figures: dict[str, dict] = field(default_factory=dict)


# ------------------------------------------------------------------------------------------------
# Finding and reading logs
# ------------------------------------------------------------------------------------------------


def _file_kind(mode: int) -> str:
    """What a non-regular file is, for a skip reason or an error ("a FIFO", ...)."""
    for test, name in ((stat.S_ISFIFO, "a FIFO"), (stat.S_ISSOCK, "a socket"), (stat.S_ISCHR, "a character device"),
                       (stat.S_ISBLK, "a block device"), (stat.S_ISDIR, "a directory")):
        if test(mode):
            return name
    return "not a regular file"


def _link_reason(path: Path, root: Path) -> str:
    """The skip reason of a symbolic link: where it points, and whether that is under root."""
    try:
        target = os.readlink(path)
    except OSError:
        target = "?"
    resolved = Path(os.path.realpath(path))
    where = "inside" if resolved == root.resolve() or root.resolve() in resolved.parents else "outside"
    return f"a symbolic link (to {target}, {where} the directory): links are not followed"


def _find_logs(root: Path):
    """[(relative name, path, lstat result or None, skip reason or None)] for every ``*.mcap``
    entry under root, sorted by name, without following any symbolic link and without
    entering root/report. Symbolic links to directories are listed too (as skipped): their
    logs are not read, and the reader should know why."""
    found = []
    for dirpath, dirnames, filenames in os.walk(root, followlinks=False):
        d = Path(dirpath)
        if d == root:
            dirnames[:] = [n for n in dirnames if n != "report"]
        for name in list(dirnames):
            p = d / name
            if os.path.islink(p):  # os.walk lists links to directories among the directories
                dirnames.remove(name)
                found.append((str(p.relative_to(root)), p, None, _link_reason(p, root)))
        for name in filenames:
            if not name.endswith(".mcap"):
                continue
            p = d / name
            rel = str(p.relative_to(root))
            try:
                st = os.lstat(p)
            except OSError as exc:
                found.append((rel, p, None, f"cannot stat ({exc.strerror})"))
                continue
            if stat.S_ISLNK(st.st_mode):
                found.append((rel, p, st, _link_reason(p, root)))
            elif not stat.S_ISREG(st.st_mode):
                found.append((rel, p, st, f"{_file_kind(st.st_mode)}, not a log file"))
            else:
                found.append((rel, p, st, None))
    return sorted(found, key=lambda f: f[0])


def _read_regular(path: Path, st):
    """read_run on ``path``, which lstat found to be the regular file ``st``. The file is opened
    without following a link and without blocking (so a FIFO swapped in since the lstat cannot
    hang the report) and checked to be that same file; read_run then reads it through the open
    descriptor (/proc/self/fd, where there is one), so nothing swapped in later is read."""
    from .log import read_run

    flags = os.O_RDONLY | getattr(os, "O_NOFOLLOW", 0) | getattr(os, "O_NONBLOCK", 0)
    try:
        fd = os.open(path, flags)
    except OSError as exc:
        raise UprightError(f"{path}: cannot open ({exc.strerror})") from None
    try:
        now = os.fstat(fd)
        if not stat.S_ISREG(now.st_mode) or (now.st_dev, now.st_ino) != (st.st_dev, st.st_ino):
            raise UprightError(f"{path}: replaced while being read")
        via = Path(f"/proc/self/fd/{fd}")
        return read_run(via if via.exists() else path, topics=())
    finally:
        os.close(fd)


def config_label(config_path) -> str:
    """The series label of a controller configuration file: its folder and stem
    (``analysis/slack/exact.yaml`` -> ``slack/exact``; two files of one stem stay apart),
    :data:`DEFAULT_CONFIG` without one."""
    if not config_path:
        return DEFAULT_CONFIG
    p = Path(config_path)
    return f"{p.parent.name}/{p.stem}" if p.parent.name else p.stem


def _run_row(rel: str, cfg, s: SimSummary) -> dict:
    """One table row from a log's configuration and its summary (read by
    :meth:`SimSummary.from_dict`); raises :class:`MalformedRecord` (with the field at fault) on
    a configuration the report could not use, so one bad log cannot abort the report."""
    c = Fields("config", cfg)
    goal = c.vector("goal_offset", 3)
    opts = c.sub("options")
    robot = c.opt("robot", str) or DEFAULT_ROBOT  # older logs: the paper's
    label = config_label(opts.opt("config_path", str))
    if robot != DEFAULT_ROBOT:  # another robot is another series, like another controller
        label = f"{label} on {robot}"
    scenario = c.opt("scenario", str)
    mu_noise = opts.num("mu_noise", default=None, null=True)
    row = {"file": rel, "robot": robot, "arrangement": c.text("arrangement"), "mode": c.text("mode"),
           "goal": ",".join(f"{g:g}" for g in goal),
           "scenario": Path(scenario).stem if scenario else "", "config": label,
           "duration_s": opts.num("duration", minimum=0),
           "solver": c.opt("solver", str),
           "solver_setting": _solver_setting(c),
           "seed": c.opt("seed", int), "mu_noise": None if math.isnan(mu_noise) else mu_noise,
           "latency": opts.opt("latency", str, int, float),
           "compensate_latency": opts.flag("compensate_latency", False),
           "controller_id": _controller_id(cfg.get("controller"))}
    row.update(_disturbance_of(opts.d))
    cms = s.compute_ms
    row.update({
        "sim_s": s.sim_s,
        "error_max_mm": 1e3 * max(s.max_error_m.values()), "dropped": bool(s.dropped),
        "dropped_objects": ";".join(s.dropped),
        "compute_mean_ms": cms["mean"], "compute_p95_ms": cms["p95"], "compute_max_ms": cms["max"],
        "compute_min_ms": cms["min"], "goal_distance_m": s.goal_distance_m, "failed_updates": s.failed_updates,
        "wall_s": s.wall_s})
    row.update({f"error_{n}_mm": 1e3 * e for n, e in s.max_error_m.items()})
    row.update(_scenario_columns(s.scenario))
    row["vibration_measured"] = _measured_level(s.disturbances)
    return row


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


def collect_runs(root: str | Path):
    """(DataFrame with one row per complete, well-formed run, [(file, reason)] of the logs
    skipped). Columns: see :func:`_run_row`; errors in mm, compute times in ms, durations in s."""
    import pandas as pd

    root = Path(root)
    if not root.is_dir():
        raise UprightError(f"{root}: not a directory of run logs")
    rows, skipped = [], []
    for rel, path, st, reason in _find_logs(root):
        if reason is not None:
            skipped.append((rel, reason))
            continue
        try:
            run = _read_regular(path, st)
        except UprightError as exc:
            skipped.append((rel, str(exc).split(": ", 1)[-1]))
            continue
        if run.summary is None:
            skipped.append((rel, "incomplete log: no end-of-run summary (the run was killed or crashed)"))
            continue
        try:
            if not run.config:
                raise MalformedRecord("no configuration (the log has no 'config' metadata)")
            Fields("configuration", run.config)
            summary = SimSummary.from_dict(run.summary)
            if summary.interrupted:
                skipped.append((rel, f"interrupted after {summary.sim_s:.2f} s of simulated time"))
                continue
            row = _run_row(rel, run.config, summary)
        except MalformedRecord as exc:
            skipped.append((rel, f"malformed log: {exc}"))
            continue
        rows.append(row)
    return _distinguish(pd.DataFrame(rows)), skipped


#: The disturbances a sweep varies, with their nominal values (the run options of that name).
DISTURBANCES = SWEPT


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


def _controller_id(controller) -> str:
    """A short digest of the resolved controller configuration a log records ("" if none),
    without the constraint mode (a bar of every figure) and the solver (labelled on its own)."""
    import hashlib
    import json

    if not isinstance(controller, dict):
        return ""
    rest = {k: v for k, v in controller.items() if k not in ("mode", "solver")}
    return hashlib.sha1(json.dumps(rest, sort_keys=True, default=str).encode()).hexdigest()[:6]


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


# ------------------------------------------------------------------------------------------------
# Grouping
# ------------------------------------------------------------------------------------------------


def _ordered(values, order=None):
    """Distinct values in order of appearance, those listed in ``order`` first, in that order."""
    seen = list(dict.fromkeys(values))
    if order:
        return [v for v in order if v in seen] + [v for v in seen if v not in order]
    return seen


def series_label(config: str, duration_s: float) -> str:
    """How a figure names its series, e.g. ``default controller, 10 s runs``."""
    ctrl = "default controller" if config == DEFAULT_CONFIG else f"controller {config}"
    return f"{ctrl}, {duration_s:g} s runs"


def _slug(config: str, duration_s: float) -> str:
    """A file-name part for a series: ``slack/exact``, 10 s -> ``slack-exact_10s``."""
    return re.sub(r"[^A-Za-z0-9.]+", "-", config).strip("-") + f"_{duration_s:g}s"


def figure_series(df, prefix: str):
    """[(file name, label, runs)] of the series one figure kind draws, the main one first and
    named ``<prefix>.png``: the default controller's if any, else the one with the most runs
    (then the longest duration); each other series ``<prefix>_<config>_<duration>s.png``."""
    if df.empty:
        return []
    groups = [(cfg, dur, d) for (cfg, dur), d in df.groupby(["config", "duration_s"], sort=False)]
    groups.sort(key=lambda g: (g[0] != DEFAULT_CONFIG, -len(g[2]), -g[1], g[0]))
    import hashlib

    out, names = [], set()
    for i, (cfg, dur, d) in enumerate(groups):
        name = f"{prefix}.png" if i == 0 else f"{prefix}_{_slug(cfg, dur)}.png"
        if name in names:  # two labels, one slug (``a/b`` and ``a-b``): never one file for both
            name = name[:-4] + "-" + hashlib.sha1(f"{cfg}|{dur}".encode()).hexdigest()[:6] + ".png"
        names.add(name)
        out.append((name, series_label(cfg, dur), d))
    return out


def fig5_runs(df):
    """The runs Fig. 5 may show: free space only (no scenario; a throw or an obstacle run is
    another experiment, whatever its goal) and no disturbance."""
    return df[(df["scenario"] == "") & (df["disturbance"] == "")] if len(df) else df


def robustness_runs(df):
    """The runs of disturbance sweeps: those with one disturbance, and the undisturbed runs of
    the same cells (arrangement, goal, mode, series), which are every sweep's nominal point."""
    if df.empty or not (df["disturbance"].isin(list(DISTURBANCES))).any():
        return df.iloc[0:0]
    swept = df[df["disturbance"].isin(list(DISTURBANCES))]
    cell = ["arrangement", "goal", "mode", "config", "duration_s", "scenario"]
    keys = set(map(tuple, swept[cell].to_numpy()))
    nominal = df[(df["disturbance"] == "") & df[cell].apply(tuple, axis=1).isin(keys)]
    return df.loc[swept.index.union(nominal.index)]


def robustness_table(df):
    """Per disturbance × arrangement × mode × level: runs, drop rate, mean object error of the
    runs that kept every object [mm] and, for vibration, the median level the runs realised; the
    nominal runs appear at each disturbance's nominal level (a lag of None as 0, latency none as
    0)."""
    import pandas as pd

    d = robustness_runs(df)
    if d.empty:
        return pd.DataFrame()
    rows = []
    nominal = d[d["disturbance"] == ""]
    for dist in [k for k in DISTURBANCES if (d["disturbance"] == k).any()]:
        level0 = DISTURBANCES[dist]
        level0 = 0.0 if level0 in (None, "none") else float(level0)
        swept = d[d["disturbance"] == dist]
        # nominal runs are the sweep's level-0 point, unless the sweep ran that level itself (a
        # lag of 0 s, with its 125 Hz command hold, is not the ideal tracking of no lag)
        part = swept if (swept["level"] == level0).any() else pd.concat([swept, nominal.assign(level=level0)])
        for (arr, mode, level), g in part.groupby(["arrangement", "mode", "level"]):
            kept = g["error_max_mm"].where(~g["dropped"].astype(bool))
            rows.append({"disturbance": dist, "arrangement": arr, "mode": mode, "level": level, "runs": len(g),
                         "drop_rate": float(g["dropped"].astype(bool).mean()), "error_mean_mm": float(kept.mean()),
                         # the vibration a cell realised (median: an object's impact on the tray
                         # inflates its run's measure)
                         "realised_level": float(g["vibration_measured"].median()) if dist == "vibration" else math.nan})
    return pd.DataFrame(rows).sort_values(["disturbance", "arrangement", "mode", "level"]).reset_index(drop=True)


#: How each disturbance's axis is drawn: (label, factor from the level's unit).
DISTURBANCE_AXES = {"mu_scale": ("friction scale [× the file's mu]", 1.0), "mass_error": ("mass error [± %]", 100.0),
                    "com_error": ("CoM error [± mm]", 1e3), "pose_error": ("placement error [± mm]", 1e3),
                    "vibration": ("vibration [m/s² RMS at the EE per m/s of base speed]", 1.0),
                    "tracking_lag": ("joint tracking lag [ms]", 1e3), "latency": ("fixed latency [ms]", 1e3)}


def plot_robustness(table, path: Path) -> dict:
    """One row per disturbance: drop rate (left) and object error of the runs that kept their
    objects (right, log scale) against the level; a colour per arrangement, a line style per
    mode. Returns {disturbance: {(arrangement, mode): [(level, drop rate, error)]}}."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    dists = list(dict.fromkeys(table["disturbance"]))
    arrs = _ordered(table["arrangement"], ARRANGEMENT_ORDER)
    colours = dict(zip(arrs, plt.rcParams["axes.prop_cycle"].by_key()["color"] * 3))
    styles = {"full": "-", "robust": "--", "aligned": ":", "none": "-.", "upward": (0, (1, 1))}
    height = 2.8 * len(dists) + 0.5  # [in]: the rows and a strip for the legend
    fig, axes = plt.subplots(len(dists), 2, figsize=(10, height), squeeze=False)
    out = {}
    keys = sorted(set(zip(table["arrangement"], table["mode"])),
                  key=lambda k: (arrs.index(k[0]), MODE_ORDER.index(k[1]) if k[1] in MODE_ORDER else len(MODE_ORDER)))
    spread = 1.2 * (len(keys) - 1) / 2  # [percentage points] the outermost lines' lift
    for row, dist in zip(axes, dists):
        part = table[table["disturbance"] == dist]
        label, factor = DISTURBANCE_AXES[dist]
        out[dist] = {}
        for (arr, mode), g in part.groupby(["arrangement", "mode"], sort=False):
            g = g.sort_values("level")
            kw = dict(color=colours[arr], linestyle=styles.get(mode, "-"), marker="o", ms=3, label=f"{arr} {mode}")
            # lines at the same drop rate would hide each other: each is lifted by its own
            # fraction of a percentage point
            lift = 1.2 * keys.index((arr, mode)) - spread
            row[0].plot(factor * g["level"], 100 * g["drop_rate"] + lift, **kw)
            row[1].plot(factor * g["level"], g["error_mean_mm"], **kw)
            out[dist][(arr, mode)] = list(zip(g["level"], g["drop_rate"], g["error_mean_mm"]))
        for ax in row:
            ax.set_xlabel(label)
            ax.grid(alpha=0.3)
        if dist == "mu_scale":  # less friction to the right
            for ax in row:
                ax.invert_xaxis()
        row[0].set_ylabel(f"runs that dropped [%]\n(lines offset ±{spread:.1f} to stay apart)")
        row[0].set_ylim(-5, 105)
        row[1].set_ylabel("object error [mm]\n(runs that kept all)")
        row[1].set_yscale("log")
        row[0].set_title(f"{dist}: drop rate", fontsize=10)
        row[1].set_title(f"{dist}: object error", fontsize=10)
    legend = {}
    for ax in axes[:, 0]:  # every line, in the order of the keys, whichever rows it is in
        legend.update(zip(*reversed(ax.get_legend_handles_labels())))
    labels = [f"{a} {m}" for a, m in keys if f"{a} {m}" in legend]
    fig.legend([legend[lb] for lb in labels], labels, loc="upper center", ncol=min(5, len(labels)), fontsize=8,
               frameon=False)
    fig.tight_layout(rect=(0, 0, 1, 1 - 0.6 / height))
    fig.savefig(path, dpi=110, format="png")
    plt.close(fig)
    return out


def fig7_runs(df):
    """The runs with a thrown ball."""
    if df.empty or "projectile" not in df:
        return df.iloc[0:0]
    return df[df["projectile"].notna()]


def summarise(df):
    """Grouped by scenario × configuration × duration × arrangement × goal × mode (no two
    series share a row): runs; error mean/min/max [mm] over the runs that kept every object
    (NaN when every run dropped one); dropping runs; compute: mean over the runs of each run's
    mean update and the slowest single update [ms]; final EE distance to the goal (mean) [m];
    wall time mean [s]. Free-space runs are listed with scenario ``-``."""
    import pandas as pd

    if df.empty:
        return pd.DataFrame()
    d = df.copy()
    d["kept_error_mm"] = d["error_max_mm"].where(~d["dropped"].astype(bool))
    keys = SERIES_KEYS + ["disturbance", "level", "arrangement", "goal", "mode"]
    g = d.groupby(keys, sort=False, dropna=False)  # no disturbance: level NaN, a key like any other
    out = g.agg(runs=("file", "count"), error_mean_mm=("kept_error_mm", "mean"), error_min_mm=("kept_error_mm", "min"),
                error_max_mm=("kept_error_mm", "max"), dropped_runs=("dropped", "sum"),
                compute_mean_ms=("compute_mean_ms", "mean"), compute_max_ms=("compute_max_ms", "max"),
                goal_distance_m=("goal_distance_m", "mean"), wall_mean_s=("wall_s", "mean")).reset_index()
    out["dropped_runs"] = out["dropped_runs"].astype(int)
    out["scenario"] = out["scenario"].replace("", "-")
    cat = {"scenario": _ordered(sorted(out["scenario"]), ["-"]),
           "config": _ordered(sorted(out["config"]), [DEFAULT_CONFIG]),
           "arrangement": _ordered(d["arrangement"], ARRANGEMENT_ORDER), "goal": _ordered(d["goal"], GOAL_ORDER),
           "mode": _ordered(out["mode"], MODE_ORDER)}
    for col, order in cat.items():
        out[col] = pd.Categorical(out[col], order, ordered=True)
    out = out.sort_values(["scenario", "config", "duration_s", "disturbance", "level", "arrangement", "goal", "mode"]).reset_index(drop=True)
    for col in cat:  # plain strings again for printing and CSV
        out[col] = out[col].astype(str)
    return out


# ------------------------------------------------------------------------------------------------
# Figures
# ------------------------------------------------------------------------------------------------


def _goal_label(goal: str) -> str:
    """Tick label: the paper's goal number for its three goals, else just the offset."""
    g = goal.replace(",", ", ")
    return f"goal {GOAL_ORDER.index(goal) + 1}\n({g})" if goal in GOAL_ORDER else f"({g})"


def fig5_cells(df) -> dict:
    """What Fig. 5 draws per (arrangement, goal, mode): runs, dropped (runs that dropped an
    object), error_mm (mean, min, max over runs [mm]; NaN when any run dropped: that cell is
    the hatched bar), kept_error_mm (mean over the runs that kept every object [mm], NaN if
    none did; drawn as a diamond in a partly dropping cell), compute_mean_ms (the mean of the
    runs' mean update [ms]: the bar) and compute_max_ms (the slowest single update of those
    runs [ms]: the dot)."""
    cells = {}
    for (arr, goal, mode), c in df.groupby(["arrangement", "goal", "mode"], sort=False):
        dropped = int(c["dropped"].astype(bool).sum())
        e = c["error_max_mm"]
        lo, hi = float(e.min()), float(e.max())
        # the mean of equal values can round a last bit past them (3 x 0.1 -> 0.1 + 1.4e-17)
        err = (math.nan,) * 3 if dropped else (min(max(float(e.mean()), lo), hi), lo, hi)
        kept = e[~c["dropped"].astype(bool)]
        cells[(arr, goal, mode)] = {"runs": len(c), "dropped": dropped, "error_mm": err,
                                    "kept_error_mm": float(kept.mean()) if len(kept) else math.nan,
                                    "compute_mean_ms": float(c["compute_mean_ms"].mean()),
                                    "compute_max_ms": float(c["compute_max_ms"].max())}
    return cells


def plot_fig5(df, path_all: Path, path_error: Path | None = None, path_compute: Path | None = None,
              label: str = "") -> dict:
    """The paper's Fig. 5 from the runs of one series (see the module docstring); returns
    :func:`fig5_cells`, what the bars show. ``label`` names the series in the title."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    from .sim import COMPUTE_WINDOW_S

    arrs = _ordered(df["arrangement"], ARRANGEMENT_ORDER)
    goals = _ordered(df["goal"], GOAL_ORDER)
    modes = _ordered(df["mode"], MODE_ORDER)
    cells = fig5_cells(df)
    # errors span four decades (0.01 mm for robust, tens of mm for none surviving): log axis
    # from the decade below the smallest run that kept its objects to the decade above the largest
    kept = df["error_max_mm"][~df["dropped"].astype(bool) & (df["error_max_mm"] > 0)]
    top = 10 ** math.ceil(math.log10(1.25 * kept.max())) if len(kept) else 100.0
    bottom = 10 ** math.floor(math.log10(kept.min())) if len(kept) else top / 1e4
    top = max(top, 10 * bottom)
    width = 0.8 / max(1, len(modes))
    window = min(COMPUTE_WINDOW_S, float(df["duration_s"].max()))

    def draw(axes_row, what):
        for ax, arr in zip(axes_row, arrs):
            for j, mode in enumerate(modes):
                colour = MODE_COLOURS.get(mode, "k")
                for i, goal in enumerate(goals):
                    c = cells.get((arr, goal, mode))
                    if c is None:
                        continue
                    x = i + (j - (len(modes) - 1) / 2) * width
                    if what == "compute":
                        ax.bar(x, c["compute_mean_ms"], width, color=colour)
                        ax.plot(x, c["compute_max_ms"], "o", color="k", ms=3, zorder=3)
                    elif c["dropped"]:
                        # exactly the axis height (not past it: the bar would cover the title)
                        ax.bar(x, top - bottom, width, bottom=bottom, color=colour, hatch="////", edgecolor="k",
                               linewidth=0.5)
                        # the label low in the bar, where a partly dropping cell's kept runs rarely are
                        ax.text(x, bottom * 1.6, f"{c['dropped']}/{c['runs']} dropped", rotation=90,
                                ha="center", va="bottom", fontsize=6.5,
                                bbox={"facecolor": "white", "edgecolor": "none", "pad": 0.8})
                        if c["dropped"] < c["runs"]:
                            ax.plot(x, c["kept_error_mm"], "D", mfc="white", mec="k", ms=4, zorder=3)
                    else:
                        mean, lo, hi = c["error_mm"]
                        ax.bar(x, max(mean, bottom) - bottom, width, bottom=bottom, color=colour,
                               yerr=[[mean - lo], [hi - mean]], capsize=2, error_kw={"elinewidth": 0.8})
            ax.set_xticks(range(len(goals)))
            ax.set_xticklabels([_goal_label(g) for g in goals], fontsize=7)
            ax.set_xlim(-0.5, len(goals) - 0.5)
            ax.set_title(arr)
            if what == "error":
                ax.set_yscale("log")
                ax.set_ylim(bottom, top)
            else:
                ax.set_ylim(0, None)
            ax.grid(axis="y", lw=0.3)
            ax.set_axisbelow(True)
        axes_row[0].set_ylabel("object error [mm]" if what == "error" else "compute time [ms]")

    mode_handles = [Patch(facecolor=MODE_COLOURS.get(m, "k"), label=m) for m in modes]
    dropped_handle = Patch(facecolor="white", edgecolor="k", hatch="////", linewidth=0.5,
                           label="dropped an object (k of n runs)")
    kept_handle = Line2D([], [], marker="D", mfc="white", mec="k", ls="none", ms=4,
                         label="mean error of the runs that kept every object")
    max_handle = Line2D([], [], marker="o", color="k", ls="none", ms=3, label="slowest single update")
    caption_error = "object error: mean over runs, whiskers min / max run (log scale)"
    caption_compute = f"compute over the first {window:g} s: bar mean of the runs' mean update"
    n = len(df)
    head = f"Fig. 5: {label}, {n} run{'s' if n != 1 else ''}" if label else f"Fig. 5: {n} run{'s' if n != 1 else ''}"

    def finish(fig, handles, caption, path):
        # constrained layout keeps the title, the panel titles and the legend (below) apart
        fig.suptitle(f"{head}\n{caption}", fontsize=9)
        ncol = len(handles) if len(handles) <= 5 else math.ceil(len(handles) / 2)  # the modes in pairs
        fig.legend(handles=handles, loc="outside lower center", ncol=ncol, fontsize=8, frameon=False)
        fig.savefig(path, dpi=120, format="png")
        plt.close(fig)

    fig, axes = plt.subplots(2, len(arrs), figsize=(3.6 * len(arrs) + 0.6, 7.0), squeeze=False, layout="constrained")
    draw(axes[0], "error")
    draw(axes[1], "compute")
    # the drop entries only where the figure has such cells
    drop_handles = [dropped_handle] * any(c["dropped"] for c in cells.values()) + \
        [kept_handle] * any(0 < c["dropped"] < c["runs"] for c in cells.values())
    finish(fig, mode_handles + drop_handles + [max_handle],
           f"{caption_error}; {caption_compute}, dot the slowest single update", path_all)
    for path, what in ((path_error, "error"), (path_compute, "compute")):
        if path is None:
            continue
        fig, axes = plt.subplots(1, len(arrs), figsize=(3.6 * len(arrs) + 0.6, 3.7), squeeze=False,
                                 layout="constrained")
        draw(axes[0], what)
        if what == "error":
            finish(fig, mode_handles + drop_handles, caption_error, path)
        else:
            finish(fig, mode_handles + [max_handle], caption_compute + ", dot the slowest single update", path)
    return cells


def plot_fig7(df, path: Path, label: str = "") -> dict:
    """The paper's Fig. 7 for projectile runs of one series: left, the time the controller had
    between first seeing the ball and the collision that would have happened had the robot not
    moved [s]; right, the largest penetration of the ball's and the tray's collision spheres
    had the robot not moved ("initial") and as it happened ("actual") [mm]. Small dots: throws
    (colour: scenario); red: mean ± one standard deviation; blue: the smallest and largest
    throw. Returns the drawn statistics: per column (``reaction_s``, ``initial_mm``,
    ``actual_mm``) the mean, std, min and max over the throws with a value."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.lines import Line2D

    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(8.4, 4.0), gridspec_kw={"width_ratios": [1, 2]})
    scen = _ordered(df["scenario"])
    rng = np.random.default_rng(0)  # fixed jitter: the same logs give the same picture
    stats = {}

    def column(ax, x, values, colours, key):
        v = np.asarray(values, float)
        ok = np.isfinite(v)
        ax.scatter(x + 0.08 * rng.standard_normal(int(ok.sum())), v[ok], s=12, c=np.asarray(colours)[ok], alpha=0.6,
                   zorder=2)
        v = v[ok]
        if len(v):
            ax.errorbar(x + 0.3, v.mean(), yerr=v.std(), fmt="o", color="red", capsize=3, zorder=3)
            ax.scatter([x + 0.3, x + 0.3], [v.min(), v.max()], color="blue", s=14, zorder=3)
            stats[key] = {"mean": float(v.mean()), "std": float(v.std()), "min": float(v.min()), "max": float(v.max()),
                          "n": len(v)}

    colours = [f"C{scen.index(s)}" for s in df["scenario"]]
    column(ax1, 0, df["reaction_time_s"], colours, "reaction_s")
    ax1.set_xticks([0])
    ax1.set_xticklabels(["to collision"])
    ax1.set_ylabel("time from first sighting [s]")
    column(ax2, 0, df["penetration_initial_mm"], colours, "initial_mm")
    column(ax2, 1, df["penetration_actual_mm"], colours, "actual_mm")
    ax2.set_xticks([0, 1])
    ax2.set_xticklabels(["initial (robot still)", "actual"])
    ax2.set_ylabel("max penetration [mm]")
    handles = [Line2D([], [], marker="o", ls="none", color=f"C{i}", alpha=0.6, ms=4, label=s) for i, s in enumerate(scen)]
    handles += [Line2D([], [], marker="o", color="red", ms=5, label="mean ± 1 std"),
                Line2D([], [], marker="o", ls="none", color="blue", ms=4, label="min and max")]
    fig.legend(handles=handles, loc="lower center", ncol=len(handles), fontsize=8, frameon=False)
    n = len(df)
    missed = int((~df["ball_hit_tray"].astype(bool)).sum())
    dropped = int(df["dropped"].astype(bool).sum())
    title = f"Projectile avoidance{': ' + label if label else ''}\n{n} throw{'s' if n != 1 else ''}: " \
            f"{missed} missed the tray and objects, {dropped} dropped an object"
    fig.suptitle(title, fontsize=9)
    fig.tight_layout(rect=(0, 0.07, 1, 1))
    fig.savefig(path, dpi=120, format="png")
    plt.close(fig)
    return stats


# ------------------------------------------------------------------------------------------------
# Writing
# ------------------------------------------------------------------------------------------------


def _output_dir(root: Path) -> Path:
    """root/report, created if missing; a symbolic link or a non-directory there is refused
    (writing through a link would overwrite whatever it points at)."""
    out = root / "report"
    try:
        os.mkdir(out)
    except FileExistsError:
        pass
    except OSError as exc:
        raise UprightError(f"{out}: cannot create the report directory ({exc.strerror})") from None
    st = os.lstat(out)
    if stat.S_ISLNK(st.st_mode):
        raise UprightError(f"{out}: is a symbolic link; refusing to write the report through it (remove the link)")
    if not stat.S_ISDIR(st.st_mode):
        raise UprightError(f"{out}: exists and is not a directory")
    return out


def _check_targets(out: Path, names) -> None:
    """Refuse, before anything is written, if an output name is taken by anything but a
    regular file (a link: it would be replaced, which the user may not expect; a FIFO or a
    directory: it cannot be replaced by a file)."""
    for name in names:
        try:
            st = os.lstat(out / name)
        except FileNotFoundError:
            continue
        if stat.S_ISLNK(st.st_mode):
            raise UprightError(f"{out / name}: is a symbolic link; refusing to write through or replace it "
                               "(remove the link)")
        if not stat.S_ISREG(st.st_mode):
            raise UprightError(f"{out / name}: exists and is {_file_kind(st.st_mode)}, not a regular file")


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def _write_new(out: Path, names: list[str], write) -> list[Path]:
    """``write(paths)`` into fresh files in ``out`` (mkstemp: O_EXCL, so never through a link),
    then each renamed over ``out/name``: a rename replaces a name, never writes into what it
    points at. Several names at once for a figure drawn into several files."""
    tmps = []
    try:
        for name in names:
            fd, tmp = tempfile.mkstemp(dir=out, prefix=f".{name}.", suffix=".tmp")
            os.fchmod(fd, 0o666 & ~_umask())  # mkstemp makes 0600; outputs are ordinary files
            os.close(fd)
            tmps.append(Path(tmp))
        write(*tmps)
        for tmp, name in zip(tmps, names):
            os.replace(tmp, out / name)
    except BaseException:
        for tmp in tmps:
            tmp.unlink(missing_ok=True)
        raise
    return [out / n for n in names]


def _img(path: Path) -> str:
    return f'<img alt="{html.escape(path.name)}" src="data:image/png;base64,{base64.b64encode(path.read_bytes()).decode()}">'


def _html(title: str, table, runs, skipped, figures: dict[str, Path], captions: dict[str, str]) -> str:
    skipped_html = ("<ul>" + "".join(f"<li><code>{html.escape(f)}</code>: {html.escape(r)}</li>" for f, r in skipped)
                    + "</ul>") if skipped else "<p>none</p>"
    figs = "".join(f"<figure>{_img(p)}<figcaption>{html.escape(captions.get(n, ''))}</figcaption></figure>"
                   for n, p in figures.items())
    return f"""<!doctype html><html><head><meta charset="utf-8"><title>{html.escape(title)}</title>
<style>body{{font-family:sans-serif;margin:2em;max-width:1200px}} table{{border-collapse:collapse;font-size:12px}}
td,th{{border:1px solid #ccc;padding:2px 6px;text-align:right}} img{{max-width:100%}}</style></head><body>
<h1>{html.escape(title)}</h1>
<p>{len(runs)} runs read, {len(skipped)} skipped. Runs of different scenarios, controller configurations
or durations are never averaged together (scenario "-": free space).</p>
{figs}
<h2>Summary by scenario, configuration, duration, arrangement, goal and mode</h2>
{table.to_html(index=False, float_format=lambda x: f"{x:.3g}")}
<h2>Skipped logs</h2>{skipped_html}
<h2>Runs</h2>
{runs.to_html(index=False, float_format=lambda x: f"{x:.4g}")}
</body></html>"""


def write_report(root: str | Path) -> Report:
    """Read every run under ``root`` and write ``root/report/``: CSV, figures, HTML (see the
    module docstring). Raises :class:`NoRunsError` (nothing written) when no log is usable,
    :class:`UprightError` when an output path is a link or not a regular file."""
    root = Path(root)
    runs, skipped = collect_runs(root)
    if runs.empty:
        found = f"{len(skipped)} *.mcap skipped" if skipped else "no *.mcap files"
        raise NoRunsError(f"{root}: no usable run logs ({found})", skipped)
    table = summarise(runs)
    plan5 = figure_series(fig5_runs(runs), "fig5")
    plan7 = figure_series(fig7_runs(runs), "fig7")
    robust = robustness_table(runs)
    names = ["summary.csv", "index.html"] + [n for n, _, _ in plan5 + plan7]
    if not robust.empty:
        names += ["robustness.png", "robustness.csv"]
    if plan5:
        names += ["fig5_error.png", "fig5_compute.png"]
    out = _output_dir(root)
    _check_targets(out, names)

    files = {"csv": _write_new(out, ["summary.csv"], lambda p: runs.to_csv(p, index=False))[0]}
    figures, captions, drawn = {}, {}, {}
    for i, (name, label, d) in enumerate(plan5):
        key = "fig5" if i == 0 else name[:-4]
        cells = {}
        if i == 0:  # the main series also as its two rows on their own
            paths = _write_new(out, [name, "fig5_error.png", "fig5_compute.png"],
                               lambda p, pe, pc, d=d, label=label: cells.update(plot_fig5(d, p, pe, pc, label=label)))
            files.update(fig5=paths[0], fig5_error=paths[1], fig5_compute=paths[2])
        else:
            files[key] = _write_new(out, [name], lambda p, d=d, label=label: cells.update(plot_fig5(d, p, label=label)))[0]
        figures[key], captions[key] = files[key], f"Fig. 5, {label}"
        drawn[name] = {"label": label, "runs": list(d["file"]), "cells": cells}
    for i, (name, label, d) in enumerate(plan7):
        key = "fig7" if i == 0 else name[:-4]
        stats = {}
        files[key] = _write_new(out, [name], lambda p, d=d, label=label: stats.update(plot_fig7(d, p, label)))[0]
        figures[key], captions[key] = files[key], f"Fig. 7, {label}"
        drawn[name] = {"label": label, "runs": list(d["file"]), "stats": stats}
    if not robust.empty:
        lines = {}
        files["robustness"] = _write_new(out, ["robustness.png"],
                                         lambda p: lines.update(plot_robustness(robust, p)))[0]
        files["robustness_csv"] = _write_new(out, ["robustness.csv"], lambda p: robust.to_csv(p, index=False))[0]
        figures["robustness"], captions["robustness"] = files["robustness"], \
            "Robustness: drop rate and object error against each disturbance, swept alone"
        drawn["robustness.png"] = {"lines": lines, "runs": list(robustness_runs(runs)["file"])}
    page = _html(f"upright report: {root}", table, runs, skipped, figures, captions)
    files["html"] = _write_new(out, ["index.html"], lambda p: p.write_text(page))[0]
    return Report(runs, skipped, table, files, drawn)
