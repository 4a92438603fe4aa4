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


#: What makes two runs of a grid the same run under two solvers.
SAME_RUN = ["arrangement", "mode", "goal", "seed"]


def paired(auto: pd.DataFrame, piqp: pd.DataFrame) -> str:
    """The runs two campaigns of one grid share (:data:`SAME_RUN`), the default against piqp:
    failed updates and fallbacks, cells with the same drop count, cells whose kept runs' error
    ranges overlap, the per-run compute ratio and the goal distances, as Markdown bullets."""
    pair = auto.merge(piqp, on=SAME_RUN, suffixes=("_a", "_p"))
    cells = pair.groupby(["arrangement", "mode", "goal"], sort=False)
    same = sum(int(g.dropped_a.sum()) == int(g.dropped_p.sum()) for _, g in cells)
    overlap = kept_cells = 0
    for _, g in cells:
        a, p = g.loc[~g.dropped_a.astype(bool), "error_max_mm_a"], g.loc[~g.dropped_p.astype(bool), "error_max_mm_p"]
        if len(a) and len(p):
            kept_cells += 1
            overlap += a.min() <= p.max() and p.min() <= a.max()
    ratio = pair.compute_mean_ms_a / pair.compute_mean_ms_p
    dist = (pair.goal_distance_m_a - pair.goal_distance_m_p).abs()[~pair.dropped_a.astype(bool) & ~pair.dropped_p.astype(bool)]
    n_a, n_p = int(pair.dropped_a.sum()), int(pair.dropped_p.sum())
    return "\n".join([
        f"- {len(pair)} runs in both, {cells.ngroups} cells; failed updates {int(pair.failed_updates_a.sum())} (default) "
        f"and {int(pair.failed_updates_p.sum())} (piqp); fallbacks to piqp {int(pair.fallback_updates_a.sum())};",
        f"- dropped objects: the same count in {same} of {cells.ngroups} cells ({n_a} runs dropped something against {n_p});",
        f"- kept objects' error: ranges overlap in {overlap} of the {kept_cells} cells with kept runs in both;",
        f"- final distance to the goal, runs kept in both: within {1e3 * dist.max():.1f} mm of each other;",
        f"- compute, two runs sharing the cores in both campaigns: per-run mean {ratio.median():.2f}× piqp's (median; "
        f"{ratio.min():.2f}–{ratio.max():.2f}); worst single update {pair.compute_max_ms_a.max():.1f} ms against "
        f"{pair.compute_max_ms_p.max():.1f} ms."])
