"""Reports over many runs (``upright report DIR``): one table row per run, the paper's Fig. 5.

Every ``*.mcap`` under DIR (recursively, except DIR/report) is read for its configuration and
end-of-run summary. Logs that are not MCAP, were cut off (no summary) or were interrupted are
listed as skipped with the reason. Outputs in DIR/report/: ``summary.csv`` (one row per run),
``fig5.png`` (object error top row, compute time bottom row, one panel per arrangement; bars
grouped by goal and coloured by mode), the two rows also as ``fig5_error.png`` and
``fig5_compute.png``, for runs with a thrown ball the paper's Fig. 7 (``fig7.png``), and a
self-contained ``index.html`` with the tables and figures.

Bars: object error = mean over repeats of each run's largest object error, whiskers the
smallest and largest run; runs that dropped an object are drawn past the top of the axis,
hatched, with the count of dropping runs. Compute time = mean over repeats of each run's mean
update time, whiskers the fastest and slowest single update of those runs.
"""

from __future__ import annotations

import base64
import html
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .errors import UprightError

MODE_ORDER = ["none", "upward", "full", "robust", "aligned"]
#: The paper's order of arrangements and goals (others follow in order of appearance).
ARRANGEMENT_ORDER = ["bottle", "arch", "cups"]
GOAL_ORDER = ["-2,1,0", "2,0,-0.25", "0,-2,0.25"]
MODE_COLOURS = {"none": "#9e9e9e", "upward": "#e69f00", "full": "#56b4e9", "robust": "#009e73", "aligned": "#cc79a7"}


@dataclass
class Report:
    """runs: one row per readable run; skipped: (file, reason); table: grouped summary."""

    runs: object
    skipped: list[tuple[str, str]]
    table: object
    files: dict[str, Path]


def collect_runs(root: str | Path):
    """(DataFrame with one row per complete run, [(file, reason)] of the logs skipped)."""
    import pandas as pd

    from .log import read_run

    root = Path(root)
    if not root.is_dir():
        raise UprightError(f"{root}: not a directory of run logs")
    rows, skipped = [], []
    for path in sorted(root.rglob("*.mcap")):
        if (root / "report") in path.parents:
            continue
        rel = str(path.relative_to(root))
        try:
            run = read_run(path, topics=())
        except UprightError as exc:
            skipped.append((rel, str(exc).split(": ", 1)[-1]))
            continue
        if run.summary is None:
            skipped.append((rel, "incomplete log: no end-of-run summary (the run was killed or crashed)"))
            continue
        if run.summary.get("interrupted"):
            skipped.append((rel, f"interrupted after {run.summary.get('sim_s', 0):.2f} s of simulated time"))
            continue
        cfg, s = run.config, run.summary
        opts = cfg.get("options", {})
        errors = s["max_error_m"]
        row = {"file": rel, "arrangement": cfg.get("arrangement"), "mode": cfg.get("mode"),
               "goal": ",".join(f"{g:g}" for g in cfg.get("goal_offset", [])), "solver": cfg.get("solver"),
               "seed": cfg.get("seed"), "mu_noise": opts.get("mu_noise"), "latency": opts.get("latency"),
               "duration_s": opts.get("duration"), "sim_s": s["sim_s"],
               "error_max_mm": 1e3 * max(errors.values()) if errors else math.nan,
               "dropped": bool(s["dropped"]), "dropped_objects": ";".join(s["dropped"]),
               "compute_mean_ms": s["compute_ms"]["mean"], "compute_p95_ms": s["compute_ms"]["p95"],
               "compute_max_ms": s["compute_ms"]["max"], "compute_min_ms": s["compute_ms"].get("min", math.nan),
               "goal_distance_m": s["goal_distance_m"], "failed_updates": s.get("failed_updates", 0),
               "wall_s": s["wall_s"]}
        row.update({f"error_{n}_mm": 1e3 * e for n, e in errors.items()})
        row.update(_scenario_columns(cfg, s.get("scenario")))
        rows.append(row)
    return pd.DataFrame(rows), skipped


def _scenario_columns(cfg: dict, sc: dict | None) -> dict:
    """Obstacle clearances and the first projectile's metrics (if the run had a scenario)."""
    out = {"scenario": Path(cfg["scenario"]).stem if cfg.get("scenario") else ""}
    if not sc:
        return out
    clear = [d for d in sc.get("obstacle_clearance_m", {}).values() if d is not None]
    if clear:
        out["obstacle_clearance_min_mm"] = 1e3 * min(clear)
    for name, p in sc.get("projectiles", {}).items():
        out.update({"projectile": name, "collision_after_launch_s": p["collision_after_launch_s"],
                    "reaction_time_s": p["reaction_time_s"], "penetration_initial_mm": 1e3 * p["penetration_initial_m"],
                    "penetration_actual_mm": 1e3 * p["penetration_actual_m"], "ball_hit_tray": p["hit_tray_or_objects"]})
        break
    return out


def plot_fig7(df, path: Path) -> None:
    """The paper's Fig. 7 for projectile runs: left, the time the controller had between first
    seeing the ball and the collision that would have happened had the robot not moved; right,
    the largest penetration of the ball's and the tray's collision spheres had the robot not
    moved ("initial") and as it happened ("actual"). Dots: throws (colour: scenario); red:
    mean ± standard deviation; blue: min and max."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(8, 3.6), gridspec_kw={"width_ratios": [1, 2]})
    scen = _ordered(df["scenario"])
    rng = np.random.default_rng(0)

    def column(ax, x, values, colours):
        v = np.asarray(values, float)
        v = v[np.isfinite(v)]
        ax.scatter(x + 0.08 * rng.standard_normal(len(values)), values, s=12, c=colours, alpha=0.6, zorder=2)
        if len(v):
            ax.errorbar(x + 0.3, v.mean(), yerr=v.std(), fmt="o", color="red", capsize=3, zorder=3)
            ax.scatter([x + 0.3, x + 0.3], [v.min(), v.max()], color="blue", s=14, zorder=3)

    colours = [f"C{scen.index(s)}" for s in df["scenario"]]
    column(ax1, 0, df["reaction_time_s"], colours)
    ax1.set_xticks([0])
    ax1.set_xticklabels(["to collision"])
    ax1.set_ylabel("time from first sighting [s]")
    column(ax2, 0, df["penetration_initial_mm"], colours)
    column(ax2, 1, df["penetration_actual_mm"], colours)
    ax2.set_xticks([0, 1])
    ax2.set_xticklabels(["initial", "actual"])
    ax2.set_ylabel("max penetration [mm]")
    for i, sname in enumerate(scen):
        ax2.scatter([], [], c=f"C{i}", s=12, label=sname)
    ax2.legend(fontsize=7, loc="upper right")
    n = len(df)
    fig.suptitle(f"Projectile avoidance, {n} throws: {int((~df['ball_hit_tray'].astype(bool)).sum())} missed the tray, "
                 f"{int(df['dropped'].sum())} dropped", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def _ordered(values, order=None):
    seen = list(dict.fromkeys(values))
    if order:
        return [v for v in order if v in seen] + [v for v in seen if v not in order]
    return seen


def summarise(df):
    """Grouped by arrangement × goal × mode: runs, error mean/min/max [mm], dropping runs,
    compute mean and max [ms], final EE distance to the goal (mean) [m], wall time mean [s]."""
    import pandas as pd

    if df.empty:
        return pd.DataFrame()
    g = df.groupby(["arrangement", "goal", "mode"], sort=False)
    out = g.agg(runs=("file", "count"), error_mean_mm=("error_max_mm", "mean"), error_min_mm=("error_max_mm", "min"),
                error_max_mm=("error_max_mm", "max"), dropped_runs=("dropped", "sum"),
                compute_mean_ms=("compute_mean_ms", "mean"), compute_max_ms=("compute_max_ms", "max"),
                goal_distance_m=("goal_distance_m", "mean"), wall_mean_s=("wall_s", "mean")).reset_index()
    out["mode"] = pd.Categorical(out["mode"], _ordered(out["mode"], MODE_ORDER), ordered=True)
    out["arrangement"] = pd.Categorical(out["arrangement"], _ordered(df["arrangement"], ARRANGEMENT_ORDER), ordered=True)
    out["goal"] = pd.Categorical(out["goal"], _ordered(df["goal"], GOAL_ORDER), ordered=True)
    return out.sort_values(["arrangement", "goal", "mode"]).reset_index(drop=True)


def plot_fig5(df, path_all: Path, path_error: Path | None = None, path_compute: Path | None = None) -> None:
    """The paper's Fig. 5 from a run table (see the module docstring)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    arrs = _ordered(df["arrangement"], ARRANGEMENT_ORDER)
    goals = _ordered(df["goal"], GOAL_ORDER)
    modes = _ordered(df["mode"], MODE_ORDER)
    ok = df[~df["dropped"]]
    # errors span four decades (0.01 mm for robust, tens of mm for none surviving): log axis
    top = 10 ** math.ceil(math.log10(max(1.0, 1.25 * float(ok["error_max_mm"].max())))) if len(ok) else 100.0
    positive = ok["error_max_mm"][ok["error_max_mm"] > 0]
    bottom = 10 ** math.floor(math.log10(float(positive.min()))) if len(positive) else 1e-3

    def draw(axes_row, what):
        width = 0.8 / max(1, len(modes))
        for ax, arr in zip(axes_row, arrs):
            d = df[df["arrangement"] == arr]
            for j, mode in enumerate(modes):
                for i, goal in enumerate(goals):
                    cell = d[(d["goal"] == goal) & (d["mode"] == mode)]
                    if cell.empty:
                        continue
                    x = i + (j - (len(modes) - 1) / 2) * width
                    colour = MODE_COLOURS.get(mode, "k")
                    label = mode if i == 0 else None
                    if what == "error":
                        n_drop = int(cell["dropped"].sum())
                        if n_drop:
                            ax.bar(x, top * 1.3 - bottom, width, bottom=bottom, color=colour, hatch="//", edgecolor="k",
                                   linewidth=0.5, clip_on=False, label=label)
                            ax.text(x, top / 2.5, f"×{n_drop}", ha="center", va="center", fontsize=7,
                                    bbox={"facecolor": "white", "edgecolor": "none", "pad": 1})
                            continue
                        v = cell["error_max_mm"]
                        lo, hi = v.mean() - v.min(), v.max() - v.mean()
                    else:
                        v = cell["compute_mean_ms"]
                        lo = v.mean() - cell["compute_min_ms"].min()
                        hi = cell["compute_max_ms"].max() - v.mean()
                    ax.bar(x, v.mean(), width, color=colour, label=label, yerr=[[max(lo, 0)], [max(hi, 0)]],
                           capsize=2, error_kw={"elinewidth": 0.8})
            ax.set_xticks(range(len(goals)))
            ax.set_xticklabels([f"goal {i + 1}\n({g})" for i, g in enumerate(goals)], fontsize=7)
            if what == "error":
                ax.set_yscale("log")
                ax.set_ylim(bottom, top)
                ax.set_title(arr, pad=12)
            ax.grid(axis="y", lw=0.3)
        axes_row[0].set_ylabel("object error [mm]" if what == "error" else "compute time [ms]")

    fig, axes = plt.subplots(2, len(arrs), figsize=(3.6 * len(arrs), 6.6), squeeze=False)
    draw(axes[0], "error")
    draw(axes[1], "compute")
    fig.suptitle("Object error (top, log scale; hatched: objects dropped, ×runs) and policy compute time over the "
                 "first 6 s (bottom); whiskers: min / max over repeats", fontsize=9)
    handles, labels = axes[0][0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="upper center", ncol=len(labels), fontsize=8, bbox_to_anchor=(0.5, 0.965), frameon=False)
    fig.tight_layout(rect=(0, 0, 1, 0.93))
    fig.savefig(path_all, dpi=120)
    plt.close(fig)
    for path, what in ((path_error, "error"), (path_compute, "compute")):
        if path is None:
            continue
        fig, axes = plt.subplots(1, len(arrs), figsize=(3.6 * len(arrs), 3.3), squeeze=False)
        draw(axes[0], what)
        handles, labels = axes[0][0].get_legend_handles_labels()
        fig.legend(handles, labels, loc="upper center", ncol=len(labels), fontsize=8, frameon=False)
        fig.tight_layout(rect=(0, 0, 1, 0.9))
        fig.savefig(path, dpi=120)
        plt.close(fig)


def _img(path: Path) -> str:
    return f'<img alt="{path.name}" src="data:image/png;base64,{base64.b64encode(path.read_bytes()).decode()}">'


def write_html(path: Path, title: str, table, runs, skipped, figures) -> None:
    skipped_html = ("<ul>" + "".join(f"<li><code>{html.escape(f)}</code>: {html.escape(r)}</li>" for f, r in skipped)
                    + "</ul>") if skipped else "<p>none</p>"
    page = f"""<!doctype html><html><head><meta charset="utf-8"><title>{html.escape(title)}</title>
<style>body{{font-family:sans-serif;margin:2em;max-width:1200px}} table{{border-collapse:collapse;font-size:12px}}
td,th{{border:1px solid #ccc;padding:2px 6px;text-align:right}} img{{max-width:100%}}</style></head><body>
<h1>{html.escape(title)}</h1>
<p>{len(runs)} runs read, {len(skipped)} skipped.</p>
{''.join(_img(f) for f in figures)}
<h2>Summary by arrangement, goal and mode</h2>
{table.to_html(index=False, float_format=lambda x: f"{x:.3g}")}
<h2>Skipped logs</h2>{skipped_html}
<h2>Runs</h2>
{runs.to_html(index=False, float_format=lambda x: f"{x:.4g}")}
</body></html>"""
    path.write_text(page)


def write_report(root: str | Path) -> Report:
    """Read every run under ``root`` and write ``root/report/``: CSV, figures, HTML."""
    root = Path(root)
    runs, skipped = collect_runs(root)
    out = root / "report"
    out.mkdir(exist_ok=True)
    files = {"csv": out / "summary.csv"}
    runs.to_csv(files["csv"], index=False)
    table = summarise(runs)
    figures = []
    if not runs.empty:
        files.update(fig5=out / "fig5.png", fig5_error=out / "fig5_error.png", fig5_compute=out / "fig5_compute.png")
        plot_fig5(runs, files["fig5"], files["fig5_error"], files["fig5_compute"])
        figures = [files["fig5"]]
        if "reaction_time_s" in runs and runs["reaction_time_s"].notna().any():
            files["fig7"] = out / "fig7.png"
            plot_fig7(runs[runs["reaction_time_s"].notna()], files["fig7"])
            figures.append(files["fig7"])
    files["html"] = out / "index.html"
    write_html(files["html"], f"upright report: {root}", table, runs, skipped, figures)
    return Report(runs, skipped, table, files)
