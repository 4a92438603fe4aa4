"""The default solver (``auto``: daqp on the condensed QP) against piqp in closed loop, from the
results: per campaign, the runs' failed updates, fallbacks to piqp, compute and outcomes
(analysis/README.md §Compute)."""

from __future__ import annotations

import pandas as pd


def table(frames: dict[str, pd.DataFrame]) -> str:
    """Per campaign (``frames``: its runs by label): runs, failed updates, fallbacks, the mean of
    the runs' mean compute over the first 6 s and the worst single update [ms], drops, and for
    throws the balls that touched the tray or objects."""
    lines = ["| campaign | solver asked (used) | runs | failed updates | fallbacks | mean compute [ms] | "
             "worst update [ms] | dropped | ball hits |", "|---|---|---|---|---|---|---|---|---|"]
    for label, df in frames.items():
        asked = "/".join(sorted(set(df.solver_setting.astype(str))))
        used = "/".join(sorted(set(df.solver.astype(str))))
        hits = str(int(df.ball_hit_tray.astype(bool).sum())) if "ball_hit_tray" in df else "—"
        lines.append(f"| {label} | {asked} ({used}) | {len(df)} | {int(df.failed_updates.sum())} | "
                     f"{int(df.fallback_updates.sum())} | {df.compute_mean_ms.mean():.1f} | {df.compute_max_ms.max():.1f} | "
                     f"{int(df.dropped.astype(bool).sum())} | {hits} |")
    return "\n".join(lines)

