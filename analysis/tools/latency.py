"""A fixed latency, guarded and compensated (analysis/README.md §Latency), from the results of
``latency_guard``, ``latency_compensated`` and ``latency_compensated_lag``: Markdown tables with
the numbers quoted about them."""

from __future__ import annotations

import pandas as pd

from spans import span
from upright_cli.report import ARRANGEMENT_ORDER, MODE_ORDER, ordered
from upright_cli.sim import COMPUTE_WINDOW_S


def _latency(df: pd.DataFrame) -> pd.Series:
    """Each run's fixed latency [s] (0 for none)."""
    return pd.to_numeric(df["latency"], errors="coerce").fillna(0.0)


def _cells(df: pd.DataFrame):
    for a in ordered(df.arrangement, ARRANGEMENT_ORDER):
        for m in ordered(df[df.arrangement == a]["mode"], MODE_ORDER):
            yield a, m, df[(df.arrangement == a) & (df["mode"] == m)]


def guard(df: pd.DataFrame) -> str:
    """Per cell at the campaign's latency (uncompensated, the command guard on): dropped, failed
    updates, final distance to the goal [m] and the time the commands spent at a limit [s]."""
    lat = _latency(df)
    lines = ["| arrangement | mode | dropped | failed updates | final distance to the goal [m] | commands at a limit [s] |",
             "|---|---|---|---|---|---|"]
    for a, m, d in _cells(df):
        for _, r in d.iterrows():
            lines.append(f"| {a} | {m} | {'yes' if r.dropped else 'no'} | {int(r.failed_updates)} | "
                         f"{r.goal_distance_m:.2f} | {r.commands_limited_s:.1f} |")
    lines.append(f"\nAt {span(1e3 * lat, '.0f')} ms, uncompensated: {int(df.dropped.astype(bool).sum())} of {len(df)} "
                 f"cells dropped an object; the commands were at a limit for at most {df.commands_limited_s.max():.1f} s "
                 f"of the {df.duration_s.max():g} s.")
    return "\n".join(lines)


def compensated(df: pd.DataFrame) -> str:
    """Per cell, the largest object error [mm] at each compensated latency against the cell's
    nominal run, drops, failed updates and the largest final distance to the goal [m]."""
    lat = _latency(df)
    levels = sorted(set(lat[lat > 0]))
    lines = ["| arrangement | mode | nominal error [mm] | " + " | ".join(f"{1e3 * v:.0f} ms" for v in levels) +
             " | largest final distance [m] |", "|---|---|---|" + "---|" * len(levels) + "---|"]
    for a, m, d in _cells(df):
        dl = _latency(d)
        cell = {v: d[dl == v] for v in [0.0, *levels]}

        def err(g):
            return "—" if g.empty else ("dropped" if g.dropped.any() else f"{g.error_max_mm.max():.2f}")

        lines.append(f"| {a} | {m} | {err(cell[0.0])} | " + " | ".join(err(cell[v]) for v in levels) +
                     f" | {d.goal_distance_m.max():.3f} |")
    delayed = df[lat > 0]
    nominal = df[lat == 0].set_index(["arrangement", "mode"]).compute_mean_ms
    extra = delayed.compute_mean_ms.to_numpy() - nominal.reindex(pd.MultiIndex.from_frame(delayed[["arrangement", "mode"]])).to_numpy()
    lines.append(f"\nDropped: {int(delayed.dropped.astype(bool).sum())} of {len(delayed)} delayed runs and "
                 f"{int(df[lat == 0].dropped.astype(bool).sum())} of {int((lat == 0).sum())} nominal ones; failed updates "
                 f"{int(df.failed_updates.sum())}. Mean compute per update over the first {COMPUTE_WINDOW_S:g} s, delayed minus the cell's "
                 f"nominal run: median {pd.Series(extra).median():+.2f} ms (two runs sharing the cores).")
    return "\n".join(lines)


def lagged(df: pd.DataFrame) -> str:
    """Compensated latency with a joint tracking lag: per cell and lag (none, then each swept
    one), dropped or the largest object error [mm], and the final distance to the goal [mm]."""
    lag = df["tracking_lag"].fillna(0.0)
    levels = sorted(set(lag))
    lines = ["| arrangement | mode | " + " | ".join("no lag" if v == 0 else f"lag {1e3 * v:.0f} ms" for v in levels) + " |",
             "|---|---|" + "---|" * len(levels)]
    for a, m, d in _cells(df):
        dl = lag[d.index]
        cells = []
        for v in levels:
            g = d[dl == v]
            cells.append("—" if g.empty else "dropped" if g.dropped.any() else
                         f"{g.error_max_mm.max():.2f} mm, {1e3 * g.goal_distance_m.max():.0f} mm from the goal")
        lines.append(f"| {a} | {m} | " + " | ".join(cells) + " |")
    drops = df[df.dropped.astype(bool)]
    lines.append(f"\nAt a {span(1e3 * _latency(df), '.0f')} ms latency, compensated: {len(drops)} of {len(df)} runs dropped"
                 + (" (" + "; ".join(f"{r.arrangement} {r['mode']} at a {1e3 * lag[i]:.0f} ms lag" for i, r in drops.iterrows()) + ")"
                    if len(drops) else "") + f"; failed updates {int(df.failed_updates.sum())}; the kept runs' largest final "
                 f"distance to the goal {1e3 * df.loc[~df.dropped.astype(bool), 'goal_distance_m'].max():.0f} mm.")
    return "\n".join(lines)
