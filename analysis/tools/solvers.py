"""The default solver (``auto``: daqp on the condensed QP) against piqp in closed loop, from the
results: per campaign, the runs' failed updates, fallbacks to piqp, compute and outcomes
(analysis/README.md §Compute)."""

from __future__ import annotations

import pandas as pd
from pairs import same_runs
from spans import span

from upright_cli.report import goal_label


def table(frames: dict[str, pd.DataFrame]) -> str:
    """Per campaign (``frames``: its runs by label): runs, failed updates, fallbacks, the mean of
    the runs' mean compute over the report's window and the worst single update [ms], drops, and for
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


def fig5_pair(auto: pd.DataFrame, piqp: pd.DataFrame) -> str:
    """Fig. 5's grid with the default and with piqp on the same runs (the default's campaign has
    more repeats; only the shared ones count): per cell (arrangement, mode, goal) whether the
    drop counts agree, and over the kept-both-ways runs the ratio of mean compute and the largest
    change of object error."""
    p = same_runs(auto, piqp, ("_auto", "_piqp"))
    cells = p.groupby(["arrangement", "mode", "goal"])
    drops = cells.agg(a=("dropped_auto", lambda d: int(d.astype(bool).sum())),
                      b=("dropped_piqp", lambda d: int(d.astype(bool).sum())))
    differ = drops[drops.a != drops.b]
    kept = p[~p.dropped_auto.astype(bool) & ~p.dropped_piqp.astype(bool)]
    ratio = kept.compute_mean_ms_auto / kept.compute_mean_ms_piqp
    change = (kept.error_max_mm_auto - kept.error_max_mm_piqp).abs()
    text = (f"Fig. 5's grid, the same {len(p)} runs with the default and with piqp (`fig5.yaml`'s first "
            f"{p.seed.nunique()} repeats, `fig5_piqp.yaml`): the drop counts agree in {len(drops) - len(differ)} of "
            f"{len(drops)} cells")
    text += "" if differ.empty else " (differ: " + "; ".join(
        f"{a} {m} toward {goal_label(g)}, {r.a} against {r.b}" for (a, m, g), r in differ.iterrows()) + ")"
    return (text + f". Of the {len(kept)} runs kept both ways, the default's mean compute per update is "
            f"{span(ratio, '.2f')}× piqp's (median {ratio.median():.2f}×), and the object error moved by at most "
            f"{change.max():.3g} mm (median {change.median():.2g} mm). Failed updates: {int(p.failed_updates_auto.sum())} "
            f"with the default, {int(p.failed_updates_piqp.sum())} with piqp.")
