"""Static and sudden obstacles (analysis/README.md §Static and sudden obstacles; campaigns
``static`` and ``sudden``). Rendered by analysis/render.py."""

from __future__ import annotations

import pandas as pd

from upright_cli.report import ARRANGEMENT_ORDER, MODE_ORDER, ordered


def table(frames: dict[str, pd.DataFrame]) -> str:
    """Per obstacle (``frames``: its campaign's runs by name), arrangement and mode: the mean of
    the runs' largest object error [mm], runs dropped, the smallest clearance between a robot
    sphere and the obstacle [mm] (negative: overlap), the largest final distance to the goal
    [mm], mean / max compute [ms]; then what every run did."""
    lines = ["| obstacle | arrangement | mode | max error [mm] (mean) | dropped | min clearance [mm] | "
             "distance to goal at the end [mm], max | compute mean / max [ms] |", "|---|---|---|---|---|---|---|---|"]
    everyone = pd.concat(frames.values(), ignore_index=True)
    for name, df in frames.items():
        for a in ordered(df.arrangement, ARRANGEMENT_ORDER):
            for m in ordered(df["mode"], MODE_ORDER):
                d = df[(df.arrangement == a) & (df["mode"] == m)]
                if d.empty:
                    continue
                lines.append(f"| {name} | {a} | {m} | {d.error_max_mm.mean():.3g} | {int(d.dropped.sum())}/{len(d)} | "
                             f"{d.obstacle_clearance_min_mm.min():.1f} | {1e3 * d.goal_distance_m.max():.1f} | "
                             f"{d.compute_mean_ms.mean():.1f} / {d.compute_max_ms.max():.1f} |")
    lines.append(f"\n{len(everyone)} runs: {int(everyone.dropped.sum())} dropped an object, the deepest overlap with "
                 f"the obstacle was {-everyone.obstacle_clearance_min_mm.min():.1f} mm, the farthest final distance to "
                 f"the goal {1e3 * everyone.goal_distance_m.max():.1f} mm, {int(everyone.failed_updates.sum())} updates "
                 "failed.")
    return "\n".join(lines)
