"""Stacks and loops without force variables against the paper's force formulation, in closed
loop (analysis/README.md §Stacks without force variables; campaigns ``stacks`` and
``stacks_forces``, the same runs with ``balancing: forces``). Rendered by analysis/render.py.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from upright_cli.report import ARRANGEMENT_ORDER, GOAL_ORDER, MODE_ORDER, goal_label, ordered


TOL = 1e-3  # relative: two error ranges closer than this overlap


def _range(e: pd.Series) -> str:
    return f"{e.min():.3g}" if np.isclose(e.min(), e.max(), rtol=TOL) else f"{e.min():.3g}–{e.max():.3g}"


def _pairs(cone: pd.DataFrame, forces: pd.DataFrame) -> pd.DataFrame:
    """Each run of ``cone`` beside the same run (file name) of ``forces``."""
    p = cone.merge(forces, on="file", suffixes=("_c", "_f"))
    if len(p) != len(cone) or len(p) != len(forces):
        raise ValueError(f"stacks: {len(cone)} and {len(forces)} runs, {len(p)} in both: rerun the two campaigns alike")
    return p


def table(cone: pd.DataFrame, forces: pd.DataFrame) -> str:
    """Per arrangement, mode and goal: runs dropped, the kept runs' object error range [mm], the
    largest final distance to the goal [mm] and the mean compute per update [ms], cone / forces;
    then the findings those numbers state."""
    p = _pairs(cone, forces)
    lines = ["| arrangement | mode | goal | dropped (cone / forces) | error [mm], min–max (cone / forces) | "
             "goal distance [mm], max (cone / forces) | mean compute [ms] (cone / forces) |",
             "|---|---|---|---|---|---|---|"]
    overlap = cells = 0
    for a in ordered(p.arrangement_c, ARRANGEMENT_ORDER):
        for mode in ordered(p.mode_c, MODE_ORDER):
            for g in ordered(p.goal_c, GOAL_ORDER):
                d = p[(p.arrangement_c == a) & (p.mode_c == mode) & (p.goal_c == g)]
                if d.empty:
                    continue
                kc, kf = d.error_max_mm_c[~d.dropped_c], d.error_max_mm_f[~d.dropped_f]
                cells += 1
                if len(kc) and len(kf):  # to 0.1 %: repeats that agree to 1e-6 mm are one value
                    overlap += bool(kc.min() <= kf.max() * (1 + TOL) and kf.min() <= kc.max() * (1 + TOL))
                err = f"{_range(kc) if len(kc) else '—'} / {_range(kf) if len(kf) else '—'}"
                lines.append(f"| {a} | {mode} | {goal_label(g)} | {int(d.dropped_c.sum())} / {int(d.dropped_f.sum())} | "
                             f"{err} | {1e3 * d.goal_distance_m_c.max():.1f} / {1e3 * d.goal_distance_m_f.max():.1f} | "
                             f"{d.compute_mean_ms_c.mean():.1f} / {d.compute_mean_ms_f.mean():.1f} |")
    per_cell = p.groupby(["arrangement_c", "mode_c", "goal_c"])[["dropped_c", "dropped_f"]].sum()
    drops_equal = int((per_cell.dropped_c == per_cell.dropped_f).sum())
    goal_gap = 1e3 * (p.goal_distance_m_c - p.goal_distance_m_f).abs()
    robust = p[p.mode_c == "robust"]
    far = {a: 1e3 * robust[robust.arrangement_c == a].goal_distance_m_c.max() for a in sorted(set(robust.arrangement_c))}
    ratio = (p.compute_mean_ms_c / p.compute_mean_ms_f).median()
    lines += [
        "",
        f"- **Drops**: equal in {drops_equal} of {cells} cells ({int(p.dropped_c.sum())} and {int(p.dropped_f.sum())} "
        f"of {len(p)} runs dropped something); failed updates {int(p.failed_updates_c.sum())} and "
        f"{int(p.failed_updates_f.sum())}.",
        f"- **Kept error**: the min–max ranges overlap (to {100 * TOL:g} %) in {overlap} of {cells} cells.",
        f"- **Goal distance**: a run ends within {goal_gap.max():.1f} mm of where the same run with force variables "
        "ends; the robust runs end within " + ", ".join(f"{v:.1f} mm ({a})" for a, v in far.items()) + " of the goal.",
        f"- **Compute** ({p.compute_mean_ms_c.size} pairs, two runs sharing the cores): per run "
        f"{ratio:.2f}× the force formulation's (median of the pairs); worst single update "
        f"{p.compute_max_ms_c.max():.1f} against {p.compute_max_ms_f.max():.1f} ms.",
    ]
    return "\n".join(lines)
