"""The slack models compared on the same runs (analysis/README.md §Slack model), from the results
of ``slack_exact``, ``slack_soft``, ``slack_authors``, ``slack_soft_unscaled`` and ``slippery``,
as Markdown tables rendered by analysis/render.py. (Fig. 5's table is tools/fig5.py's, the
projectile formulations' tools/fig7.py's.)
"""

from __future__ import annotations

import pandas as pd

from spans import span
from upright_cli.report import ARRANGEMENT_ORDER, GOAL_ORDER, MODE_ORDER, goal_label, ordered


def _cell(r) -> str:
    err = "dropped" if r.dropped else f"{r.error_max_mm:.2f}"
    return f"{err} / {r.goal_distance_m:.3f} / {r.compute_mean_ms:.1f}"


def slack_table(frames: dict[str, pd.DataFrame]) -> str:
    """Per arrangement, mode and goal, each variant's (``frames``: its runs by name) object error
    [mm], final distance to the goal [m] and mean compute over the report's window [ms]; then
    the robust arch's and stacks' distances to the goal and each variant's compute and drops."""
    first = next(iter(frames.values()))
    lines = ["| arrangement | mode | goal | " + " | ".join(f"{v}: error mm / goal m / ms" for v in frames) + " |",
             "|---|---|---|" + "---|" * len(frames)]
    for a in ordered(first.arrangement, ARRANGEMENT_ORDER):
        for mode in ordered(first["mode"], MODE_ORDER):
            for g in GOAL_ORDER:
                cells = []
                for df in frames.values():
                    r = df[(df.arrangement == a) & (df["mode"] == mode) & (df.goal == g)]
                    cells.append("—" if r.empty else _cell(r.iloc[0]))
                lines.append(f"| {a} | {mode} | {goal_label(g)} | " + " | ".join(cells) + " |")
    lines.append("")
    for a in [a for a in ("arch", "dice", "stack3") if a in set(first.arrangement)]:
        parts = []
        for v, df in frames.items():
            d = df[(df.arrangement == a) & (df["mode"] == "robust")].goal_distance_m
            parts.append(f"{v} " + (f"{span(d, '.2f')} m" if d.max() >= 0.1 else span(1e3 * d, '.0f', ' mm')))
        lines.append(f"- robust {a}, final distance to the goal: " + "; ".join(parts) + ".")
    for v, df in frames.items():
        cups = df[(df.arrangement == "cups") & (df["mode"] == "full")].compute_mean_ms
        lines.append(f"- {v}: compute per update, median over the runs {df.compute_mean_ms.median():.1f} ms (full cups "
                     f"{span(cups, '.1f')} ms), solver {'/'.join(sorted(set(df.solver)))}; "
                     f"{int(df.dropped.astype(bool).sum())} of {len(df)} runs dropped an object.")
    return "\n".join(lines)


def slippery_table(df: pd.DataFrame) -> str:
    """The slippery dice per goal: error [mm] / final distance to the goal [m] per slack model
    (the run's ``config``: its slack file, ``slack/<model>``)."""
    df = df.assign(config=df.config.str.rsplit("/", n=1).str[-1])
    models = ordered(df.config, ["soft", "soft_unscaled", "exact"])
    lines = ["| goal | " + " | ".join(f"{m}: error [mm] / goal [m]" for m in models) + " |", "|---|" + "---|" * len(models)]
    for g in ordered(df.goal, GOAL_ORDER):
        cells = []
        for m in models:
            r = df[(df.goal == g) & (df.config == m)]
            cells.append("—" if r.empty else ("dropped" if r.iloc[0].dropped else
                                              f"{r.iloc[0].error_max_mm:.3g} / {r.iloc[0].goal_distance_m:.3f}"))
        lines.append(f"| {goal_label(g)} | " + " | ".join(cells) + " |")
    return "\n".join(lines)
