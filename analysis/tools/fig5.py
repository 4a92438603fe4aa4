"""Fig. 5's grid beside the paper's claims, each verdict with its spread (analysis/README.md
§Fig. 5; campaign ``fig5``, ten repeats per cell). Rendered by analysis/render.py.

A cell is an arrangement, goal and mode. Its kept error is summarised by the median over the
runs that kept every object and a 95 % bootstrap interval of that median (resampling the runs,
:data:`RESAMPLES` times, seeded); a comparison between two modes is *decided* when their
intervals do not overlap, and then a rerun with other friction draws is unlikely to reverse it.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from upright_cli.report import ARRANGEMENT_ORDER, GOAL_ORDER, MODE_ORDER, fig5_runs, ordered

RESAMPLES = 4000
SEED = 0
#: Medians closer than this (relative) are one value: a still object's settling at the start
#: reads the same to 1e-6 mm in every mode
TIE = 0.01


def median_interval(x: np.ndarray, level: float = 0.95) -> tuple[float, float, float]:
    """(median, low, high): the median of ``x`` and a percentile bootstrap interval of it."""
    x = np.asarray(x, float)
    if len(x) == 0:
        return (np.nan, np.nan, np.nan)
    rng = np.random.default_rng(SEED)
    meds = np.median(rng.choice(x, size=(RESAMPLES, len(x)), replace=True), axis=1)
    a = (1 - level) / 2
    return float(np.median(x)), float(np.quantile(meds, a)), float(np.quantile(meds, 1 - a))


def cells(runs: pd.DataFrame) -> pd.DataFrame:
    """One row per cell of the free-space runs: runs, dropped, the kept runs' median error
    [mm] and its interval, the median final distance to the goal [m], the mean compute [ms]."""
    df = fig5_runs(runs)
    rows = []
    for (a, g, m), d in df.groupby(["arrangement", "goal", "mode"]):
        kept = d.error_max_mm[~d.dropped.astype(bool)]
        med, lo, hi = median_interval(kept.to_numpy())
        rows.append({"arrangement": a, "goal": g, "mode": m, "runs": len(d), "dropped": int(d.dropped.sum()),
                     "kept": len(kept), "error_median_mm": med, "error_low_mm": lo, "error_high_mm": hi,
                     "goal_median_m": float(d.goal_distance_m.median()), "compute_mean_ms": float(d.compute_mean_ms.mean())})
    out = pd.DataFrame(rows)
    key = {"arrangement": ARRANGEMENT_ORDER, "goal": GOAL_ORDER, "mode": MODE_ORDER}
    for col, order in key.items():
        out[col] = pd.Categorical(out[col], ordered(out[col], order), ordered=True)
    return out.sort_values(["arrangement", "goal", "mode"]).reset_index(drop=True)


def _goal(g: str) -> str:
    return f"({g.replace(',', ', ')})"


def _error(c) -> str:
    if c.kept == 0:
        return "—"
    if c.kept < 3:
        return f"{c.error_median_mm:.3g} ({c.kept} kept)"
    return f"{c.error_median_mm:.3g} [{c.error_low_mm:.3g}, {c.error_high_mm:.3g}]"


def table(runs: pd.DataFrame) -> str:
    """Per cell: dropped of runs; the kept runs' median error [mm] with its 95 % interval; per
    row the median goal distance and the mean compute of each mode."""
    c = cells(runs)
    modes = list(c["mode"].cat.categories)
    lines = ["| arrangement | goal | " + " | ".join(modes) + " |", "|---|---|" + "---|" * len(modes)]
    for (a, g), row in c.groupby(["arrangement", "goal"], observed=True, sort=True):
        by = {m: r for m, r in zip(row["mode"], row.itertuples())}
        cellt = []
        for m in modes:
            r = by.get(m)
            if r is None:
                cellt.append("")
                continue
            drop = f"dropped {r.dropped}/{r.runs}" if r.dropped else f"0/{r.runs} dropped"
            cellt.append(f"{drop}; {_error(r)} mm; {1e3 * r.goal_median_m:.0f} mm; {r.compute_mean_ms:.1f} ms")
        lines.append(f"| {a} | {_goal(g)} | " + " | ".join(cellt) + " |")
    n = int(c.runs.max())
    lines.append(f"\nEach cell: runs that dropped an object (of {n}); the kept runs' median object error with its "
                 "95 % bootstrap interval [mm]; the median final distance to the goal [mm]; the mean compute per "
                 "update over the first 6 s [ms] (two runs sharing the cores).")
    return "\n".join(lines)


def claim1(runs: pd.DataFrame) -> str:
    """None and upward: dropped runs per goal, and which cells keep objects."""
    c = cells(runs)
    c = c[c["mode"].isin(["none", "upward"])]
    per_goal = c.groupby("goal", observed=True).agg(runs=("runs", "sum"), dropped=("dropped", "sum"))
    parts = [f"goal {i + 1} {_goal(g)}: {int(r.dropped)} of {int(r.runs)}" for i, (g, r) in
             enumerate(per_goal.iterrows())]
    survivors = [f"{r.arrangement} {r.mode} on goal {GOAL_ORDER.index(r.goal) + 1} kept in {r.kept} of {r.runs}"
                 for r in c.itertuples() if r.kept]
    far = per_goal.drop(index=[g for g in per_goal.index if g == GOAL_ORDER[1]], errors="ignore")
    near = per_goal.loc[[GOAL_ORDER[1]]] if GOAL_ORDER[1] in per_goal.index else per_goal.iloc[0:0]
    all_far = bool((far.dropped == far.runs).all())
    some_near = bool(len(near) and (near.dropped < near.runs).any())
    verdict = ("**Reproduced**" if all_far and some_near else "**Not reproduced**" if not all_far else
               "**Partly reproduced**: goal 2 drops too")
    return (f"{verdict}. None and upward runs that dropped an object: " + "; ".join(parts) + ".\n\n"
            + ("Cells where some run kept every object: " + "; ".join(survivors) + "." if survivors else
               "No run of none or upward kept every object."))


def claim2(runs: pd.DataFrame) -> str:
    """Robust against full, per arrangement and goal: lower, higher or undecided (intervals
    overlapping), and the drops of each."""
    c = cells(runs)
    lines = ["| arrangement | goal | full: median [95 %] mm | robust: median [95 %] mm | verdict |", "|---|---|---|---|---|"]
    tally = {"robust lower": 0, "full lower": 0, "equal": 0, "undecided": 0}
    for (a, g), row in c.groupby(["arrangement", "goal"], observed=True, sort=True):
        by = {m: r for m, r in zip(row["mode"], row.itertuples())}
        f, r = by.get("full"), by.get("robust")
        if f is None or r is None:
            continue
        both = r.kept >= 3 and f.kept >= 3
        if both and abs(r.error_median_mm - f.error_median_mm) <= TIE * max(r.error_median_mm, f.error_median_mm):
            verdict = "equal"
        elif both and r.error_high_mm < f.error_low_mm * (1 - TIE):
            verdict = "robust lower"
        elif both and f.error_high_mm < r.error_low_mm * (1 - TIE):
            verdict = "full lower"
        else:
            verdict = "undecided"
        tally[verdict] += 1
        drops = "" if not (f.dropped or r.dropped) else f" (dropped: full {f.dropped}, robust {r.dropped})"
        lines.append(f"| {a} | {_goal(g)} | {_error(f)} | {_error(r)} | {verdict}{drops} |")
    n = sum(tally.values())
    held = tally["robust lower"] + tally["equal"]
    verdict = ("**Holds wherever the runs decide it**" if not tally["full lower"] else "**Fails in some cells**")
    lines.insert(0, f"{verdict}: robust is lower than or equal to full in {held} of {n} cells, higher in "
                    f"{tally['full lower']}, and {tally['undecided']} are not decided by {int(c.runs.max())} runs "
                    "(their 95 % intervals overlap).\n")
    lines.append(f"\nRobust lower in {tally['robust lower']} of {n} cells, full lower in {tally['full lower']}, "
                 f"equal (medians within {100 * TIE:g} %) in {tally['equal']}, undecided (intervals overlap) in "
                 f"{tally['undecided']}; full dropped an object in "
                 f"{int(c[c['mode'] == 'full'].dropped.sum())} runs and robust in {int(c[c['mode'] == 'robust'].dropped.sum())}.")
    return "\n".join(lines)


def claim3(runs: pd.DataFrame) -> str:
    """Compute per mode and arrangement (mean over goals of the runs' mean update) and its
    growth from the bottle to the cups."""
    c = cells(runs)
    m = c.groupby(["mode", "arrangement"], observed=True)["compute_mean_ms"].mean().unstack()
    arrs = [a for a in ARRANGEMENT_ORDER if a in m.columns]
    lines = ["| mode | " + " | ".join(f"{a} [ms]" for a in arrs) + " | cups / bottle |", "|---|" + "---|" * (len(arrs) + 1)]
    for mode in [x for x in MODE_ORDER if x in m.index]:
        vals = m.loc[mode]
        lines.append(f"| {mode} | " + " | ".join(f"{vals[a]:.1f}" for a in arrs) +
                     f" | {vals['cups'] / vals['bottle']:.2f} |")
    return "\n".join(lines)
