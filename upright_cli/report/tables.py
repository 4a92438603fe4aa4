"""Grouping runs: series, the figures' run selections and the grouped summary table."""

from __future__ import annotations

import hashlib
import re

from ..vocabulary import GOAL_ORDER, MODES
from .rows import DEFAULT_CONFIG

MODE_ORDER = list(MODES)
#: The paper's order of arrangements (others follow in order of appearance).
ARRANGEMENT_ORDER = ["bottle", "arch", "cups"]
#: The columns that identify a series (see the package docstring).
SERIES_KEYS = ["scenario", "config", "duration_s"]


def ordered(values, order=None):
    """Distinct values in order of appearance, those listed in ``order`` first, in that order."""
    seen = list(dict.fromkeys(values))
    if order:
        return [v for v in order if v in seen] + [v for v in seen if v not in order]
    return seen


def setting_text(df, duration: bool = True) -> str:
    """What a figure's runs were, for its title: the solver asked for (and the ones that solved,
    where they differ), the slack model, the run length (unless ``duration`` is False: a series
    label says it already) and the number of runs."""
    def distinct(col):
        return sorted({str(v) for v in df[col].dropna() if str(v)}) if col in df else []

    asked, used = distinct("solver_setting"), distinct("solver")
    solver = "solver " + "/".join(asked) + (f" ({'/'.join(used)})" if used and used != asked else "") if asked else ""
    seconds = ", ".join(f"{d:g}" for d in sorted(set(df["duration_s"]))) + " s runs" if duration else ""
    n = len(df)
    return "; ".join(p for p in (solver, "/".join(distinct("slack_model")), seconds, f"{n} run{'s' if n != 1 else ''}") if p)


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
    another experiment, whatever its goal), no disturbance and no task (a goal point)."""
    return df[(df["scenario"] == "") & (df["disturbance"] == "") & (df["task"] == "")] if len(df) else df


def path_runs(df):
    """The runs along a tray path (an ``ee_path`` task): the speed figure's."""
    if df.empty or "task_kind" not in df:
        return df.iloc[0:0]
    return df[df["task_kind"] == "ee_path"]


def fig7_runs(df):
    """The runs with a thrown ball."""
    if df.empty or "projectile" not in df:
        return df.iloc[0:0]
    return df[df["projectile"].notna()]


def without_unswept(table):
    """The summary without its disturbance and level columns when no row has a disturbance
    (what the terminal and the HTML show; summary.csv keeps every column)."""
    if "disturbance" in table and (table["disturbance"] == "").all():
        return table.drop(columns=[c for c in ("disturbance", "level") if c in table])
    return table


def summarise(df):
    """Grouped by scenario × configuration × duration × arrangement × goal × mode (no two
    series share a row): runs; error mean/min/max [mm] over the runs that kept every object
    (NaN when every run dropped one); dropping runs; compute: mean over the runs of each run's
    mean update and the slowest single update [ms]; final EE distance to the goal (mean) [m];
    wall time mean [s]; with real-time runs, their deadline misses (mean share [%]), the largest
    p99 state age [ms] and the watchdog's stops (sum; NaN for synchronous rows); with task runs,
    their tracking error's p95 (mean) [mm] and time to complete (mean) [s]. Free-space runs are
    listed with scenario ``-``."""
    import pandas as pd

    if df.empty:
        return pd.DataFrame()
    d = df.copy()
    d["kept_error_mm"] = d["error_max_mm"].where(~d["dropped"].astype(bool))
    keys = SERIES_KEYS + ["disturbance", "level", "arrangement", "goal", "mode"]
    g = d.groupby(keys, sort=False, dropna=False)  # no disturbance: level NaN, a key like any other
    timing = {}
    if "deadline_miss_pct" in d:  # real-time runs among them
        timing = {"deadline_miss_pct": ("deadline_miss_pct", "mean"), "state_age_p99_ms": ("state_age_p99_ms", "max"),
                  "watchdog_stops": ("watchdog_stops", lambda x: x.sum(min_count=1))}
    if "tracking_p95_mm" in d:  # task runs among them
        timing |= {"tracking_p95_mm": ("tracking_p95_mm", "mean"), "time_to_complete_s": ("time_to_complete_s", "mean")}
    out = g.agg(runs=("file", "count"), error_mean_mm=("kept_error_mm", "mean"), error_min_mm=("kept_error_mm", "min"),
                error_max_mm=("kept_error_mm", "max"), dropped_runs=("dropped", "sum"),
                compute_mean_ms=("compute_mean_ms", "mean"), compute_max_ms=("compute_max_ms", "max"),
                goal_distance_m=("goal_distance_m", "mean"), wall_mean_s=("wall_s", "mean"), **timing).reset_index()
    out["dropped_runs"] = out["dropped_runs"].astype(int)
    out["scenario"] = out["scenario"].replace("", "-")
    cat = {"scenario": ordered(sorted(out["scenario"]), ["-"]),
           "config": ordered(sorted(out["config"]), [DEFAULT_CONFIG]),
           "arrangement": ordered(d["arrangement"], ARRANGEMENT_ORDER), "goal": ordered(d["goal"], GOAL_ORDER),
           "mode": ordered(out["mode"], MODE_ORDER)}
    for col, order in cat.items():
        out[col] = pd.Categorical(out[col], order, ordered=True)
    out = out.sort_values(["scenario", "config", "duration_s", "disturbance", "level", "arrangement", "goal", "mode"]).reset_index(drop=True)
    for col in cat:  # plain strings again for printing and CSV
        out[col] = out[col].astype(str)
    return out
