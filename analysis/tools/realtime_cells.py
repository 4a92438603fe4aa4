"""Fig. 5's full and robust cells synchronously and in real time (analysis/README.md §Real time),
from the results of ``realtime``: the table of both ways per cell and the real-time series'
Fig. 5, rendered by analysis/render.py."""

from __future__ import annotations

from pathlib import Path

import pandas as pd
from spans import span

from upright_cli.report import ARRANGEMENT_ORDER, GOAL_ORDER, MODE_ORDER, goal_label, ordered

def _split(df: pd.DataFrame):
    """(real-time runs, synchronous runs): a real-time run's row has its deadline misses."""
    rt = df["deadline_miss_pct"].notna() if "deadline_miss_pct" in df else pd.Series(False, index=df.index)
    return df[rt], df[~rt]


def _err(r) -> str:
    return "dropped" if r.dropped else f"{r.error_max_mm:.3g} mm"


def table(df: pd.DataFrame) -> str:
    """Per cell: the synchronous run's object error and mean compute over the report's window,
    the real-time run's, its deadline misses, state age p99 and final distance to the goal; then the
    drops, watchdog stops and the hypervisor's steal over the real-time runs."""
    rt, sync = _split(df)
    lines = ["| arrangement | mode | goal | synchronous error, compute | real time error, compute | late | age p99 | "
             "goal distance (real time) |", "|---|---|---|---|---|---|---|---|"]
    for a in ordered(df.arrangement, ARRANGEMENT_ORDER):
        for m in ordered(df["mode"], MODE_ORDER):
            for g in GOAL_ORDER:
                s = sync[(sync.arrangement == a) & (sync["mode"] == m) & (sync.goal == g)]
                r = rt[(rt.arrangement == a) & (rt["mode"] == m) & (rt.goal == g)]
                if s.empty or r.empty:
                    continue
                s, r = s.iloc[0], r.iloc[0]
                lines.append(f"| {a} | {m} | {goal_label(g)} | {_err(s)}, {s.compute_mean_ms:.1f} ms | "
                             f"{_err(r)}, {r.compute_mean_ms:.1f} ms | {r.deadline_miss_pct:.1f} % | "
                             f"{r.state_age_p99_ms:.1f} ms | {1e3 * r.goal_distance_m:.1f} mm |")
    def kept(d):  # a dropped run's error is how far the object fell, not an error
        return d[~d.dropped.astype(bool)].set_index(["arrangement", "mode", "goal"]).error_max_mm

    ratio = (kept(rt) / kept(sync)).dropna()
    lines.append(f"\nDropped: {int(sync.dropped.astype(bool).sum())} synchronous and {int(rt.dropped.astype(bool).sum())} "
                 f"real-time runs of {len(rt)} each; watchdog stops {int(rt.watchdog_stops.sum())}; hypervisor steal "
                 f"{span(rt.steal_pct, '.1f')} % over the real-time runs. Real-time error over "
                 f"synchronous, per cell kept both ways: median {ratio.median():.3g}× ({span(ratio, '.3g')}×); "
                 f"deadline misses {span(rt.deadline_miss_pct, '.1f')} %.")
    return "\n".join(lines)


def figure(df: pd.DataFrame, path: Path) -> None:
    """The real-time runs' Fig. 5 (both rows), drawn by the report."""
    import tempfile

    from upright_cli.report import fig5_runs, series_label
    from upright_cli.report.fig5 import plot_fig5

    runs = fig5_runs(_split(df)[0])
    with tempfile.TemporaryDirectory() as tmp:
        t = Path(tmp)
        plot_fig5(runs, path, t / "error.png", t / "compute.png",
                  label=series_label(runs.config.iloc[0], float(runs.duration_s.max())))
