"""Fig. 5's grid beside the paper's claims, each verdict with its spread (analysis/README.md
§Fig. 5; campaign ``fig5``, ten repeats per cell). Rendered by analysis/render.py.

A cell is an arrangement, goal and mode. Its kept error is summarised by the median and the
range over the runs that kept every object. Two modes' errors in a cell are compared with the
exact two-sided Mann–Whitney test on their kept runs (no random numbers, so the verdict is the
same on every machine): *decided* at p < :data:`ALPHA`, else undecided. With ten runs a side
the test decides a cell whose runs barely overlap; with three a side it can decide nothing (its
smallest p is 0.1), and the verdict says so. Cells whose medians lie within :data:`TIE` of each
other are *equal* however significant the test (a still object's settling at the start reads
the same to 1e-6 mm in every mode, and a few runs of one mode above it are not a difference
worth a verdict).
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from spans import median_span
from upright_cli.report import ARRANGEMENT_ORDER, GOAL_ORDER, MODE_ORDER, SERIES_KEYS, fig5_runs, goal_label, ordered
from upright_cli.sim.summary import COMPUTE_WINDOW_S

ALPHA = 0.05
TIE = 0.01  # relative: medians this close are equal
MIN_KEPT = 3  # kept runs a side below which a cell is not compared


def compare(x, y) -> tuple[str, float]:
    """(verdict, p): whether the values ``x`` are lower than ``y`` ("lower"), higher ("higher"),
    equal (medians within TIE), or not decided ("undecided"; "too few" under MIN_KEPT a side);
    p the exact two-sided Mann–Whitney test's."""
    from scipy.stats import mannwhitneyu

    x, y = np.asarray(x, float), np.asarray(y, float)
    if len(x) < MIN_KEPT or len(y) < MIN_KEPT:
        return "too few", float("nan")
    p = float(mannwhitneyu(x, y, alternative="two-sided", method="exact").pvalue)
    mx, my = np.median(x), np.median(y)
    if abs(mx - my) <= TIE * max(abs(mx), abs(my)):  # too small to matter, however significant
        return "equal", p
    if p >= ALPHA:
        return "undecided", p
    return ("lower" if np.median(x) < np.median(y) else "higher"), p


def cells(runs: pd.DataFrame) -> pd.DataFrame:
    """One row per cell of the free-space runs: runs, dropped, kept, the kept runs' errors
    (``errors_mm``, an array), their median and range [mm], the median final distance to the
    goal [m], the mean compute [ms]."""
    df = fig5_runs(runs)
    series = df[SERIES_KEYS].drop_duplicates()
    if len(series) > 1:  # no cell averages two controllers, scenarios or run lengths
        raise ValueError(f"{len(series)} series of runs ({', '.join(sorted(set(df.config)))}): one campaign, one series")
    rows = []
    for (a, g, m), d in df.groupby(["arrangement", "goal", "mode"]):
        kept = d.error_max_mm[~d.dropped.astype(bool)].to_numpy(float)
        rows.append({"arrangement": a, "goal": g, "mode": m, "runs": len(d), "dropped": int(d.dropped.sum()),
                     "kept": len(kept), "errors_mm": kept,
                     "error_median_mm": float(np.median(kept)) if len(kept) else np.nan,
                     "error_min_mm": float(kept.min()) if len(kept) else np.nan,
                     "error_max_mm": float(kept.max()) if len(kept) else np.nan,
                     "goal_median_m": float(d.goal_distance_m.median()),
                     "compute_mean_ms": float(d.compute_mean_ms.mean())})
    out = pd.DataFrame(rows)
    key = {"arrangement": ARRANGEMENT_ORDER, "goal": GOAL_ORDER, "mode": MODE_ORDER}
    for col, order in key.items():
        out[col] = pd.Categorical(out[col], ordered(out[col], order), ordered=True)
    return out.sort_values(["arrangement", "goal", "mode"]).reset_index(drop=True)


def _goal(g: str) -> str:
    return goal_label(g)


def _goal_name(g: str) -> str:
    """``goal k (x, y, z)``, k its place in the paper's order."""
    return goal_label(g, numbered=True)


def _error(c) -> str:
    """The kept runs' median error and range [mm] ("—" if none was kept)."""
    if c.kept == 0:
        return "—"
    if c.kept == 1:
        return f"{c.error_median_mm:.3g} (1 kept)"
    return median_span(c.error_median_mm, c.error_min_mm, c.error_max_mm, c.kept)


def table(runs: pd.DataFrame) -> str:
    """Per cell: dropped of runs; the kept runs' median error and range [mm]; the median goal
    distance [mm] and the mean compute [ms]."""
    c = cells(runs)
    modes = list(c["mode"].cat.categories)
    lines = ["| arrangement | goal | " + " | ".join(modes) + " |", "|---|---|" + "---|" * len(modes)]
    for (a, g), row in c.groupby(["arrangement", "goal"], observed=True, sort=True):
        by = {m: r for m, r in zip(row["mode"], row.itertuples())}
        text = []
        for m in modes:
            r = by.get(m)
            if r is None:
                text.append("")
                continue
            drop = f"dropped {r.dropped}/{r.runs}" if r.dropped else f"0/{r.runs} dropped"
            text.append(f"{drop}; {_error(r)} mm; {1e3 * r.goal_median_m:.0f} mm; {r.compute_mean_ms:.1f} ms")
        lines.append(f"| {a} | {_goal(g)} | " + " | ".join(text) + " |")
    lines.append(f"\nEach cell: runs that dropped an object (of {int(c.runs.max())}); the kept runs' median object "
                 "error and its range [mm]; the median final distance to the goal [mm]; the mean compute per update "
                 f"over the first {COMPUTE_WINDOW_S:g} s [ms] (two runs sharing the cores).")
    return "\n".join(lines)


#: "Almost always" in Claim 1: the share of none and upward runs on goals 1 and 3 that must drop.
ALMOST_ALWAYS = 0.9


def claim1(runs: pd.DataFrame) -> str:
    """None and upward: dropped runs per goal, and the cells where some run kept its objects;
    reproduced when goals 1 and 3 each drop at least :data:`ALMOST_ALWAYS` of their runs and
    goal 2 a smaller share."""
    c = cells(runs)
    c = c[c["mode"].isin(["none", "upward"])]
    per_goal = c.groupby("goal", observed=True).agg(runs=("runs", "sum"), dropped=("dropped", "sum"))
    slow = GOAL_ORDER[1]
    rate = per_goal.dropped / per_goal.runs
    far = rate[[g != slow for g in rate.index]]
    near = rate[[g == slow for g in rate.index]]
    almost_far = bool(len(far) and (far >= ALMOST_ALWAYS).all())
    less_near = bool(len(near) and (near < ALMOST_ALWAYS).all())
    verdict = ("**Reproduced**" if almost_far and less_near else "**Not reproduced**: goals 1 and 3 keep objects"
               if not almost_far else "**Partly reproduced**: goal 2 drops as often")
    verdict += (f" (the rule: goals 1 and 3 each drop at least {ALMOST_ALWAYS:.0%} of their none and upward runs, "
                "goal 2 under that)")
    parts = [f"{_goal_name(g)}: {int(r.dropped)} of {int(r.runs)}" for g, r in per_goal.iterrows()]
    survivors = [f"{r.arrangement} {r.mode} on {_goal_name(r.goal)} kept in {r.kept} of {r.runs}"
                 for r in c.itertuples() if r.kept]
    return (f"{verdict}. None and upward runs that dropped an object: " + "; ".join(parts) + ".\n\n"
            + ("Cells where some run kept every object: " + "; ".join(survivors) + "." if survivors else
               "No run of none or upward kept every object."))


def claim2(runs: pd.DataFrame) -> str:
    """Robust against full, per arrangement and goal (:func:`compare` on their kept runs), and
    the drops of each."""
    c = cells(runs)
    lines = ["| arrangement | goal | full: median (range) mm | robust: median (range) mm | p | verdict |",
             "|---|---|---|---|---|---|"]
    words = {"lower": "robust lower", "higher": "full lower", "equal": "equal", "undecided": "undecided",
             "too few": f"too few kept runs (< {MIN_KEPT})"}
    tally = dict.fromkeys(words, 0)
    for (a, g), row in c.groupby(["arrangement", "goal"], observed=True, sort=True):
        by = {m: r for m, r in zip(row["mode"], row.itertuples())}
        f, r = by.get("full"), by.get("robust")
        if f is None or r is None:
            continue
        verdict, p = compare(r.errors_mm, f.errors_mm)
        tally[verdict] += 1
        drops = "" if not (f.dropped or r.dropped) else f" (dropped: full {f.dropped}, robust {r.dropped})"
        lines.append(f"| {a} | {_goal(g)} | {_error(f)} | {_error(r)} | {'' if np.isnan(p) else f'{p:.2g}'} | "
                     f"{words[verdict]}{drops} |")
    n, per_cell = sum(tally.values()), int(c.runs.max())
    decided = tally["lower"] + tally["higher"] + tally["equal"]
    if not decided:
        head = f"**Not decided** by {per_cell} runs a cell: no difference is significant"
    elif tally["higher"]:
        head = f"**Fails in {tally['higher']} of {n} cells**"
    else:
        head = "**Holds wherever the runs decide it**"
    few = f", {tally['too few']} with too few kept runs" if tally["too few"] else ""
    lines.insert(0, f"{head}: robust lower in {tally['lower']} of {n} cells, equal in {tally['equal']}, full lower in "
                    f"{tally['higher']}, undecided in {tally['undecided']}{few} (the exact Mann–Whitney test on the "
                    f"kept runs, decided at p < {ALPHA:g}; {per_cell} runs a cell).\n")
    lines.append(f"\nFull dropped an object in {int(c[c['mode'] == 'full'].dropped.sum())} runs and robust in "
                 f"{int(c[c['mode'] == 'robust'].dropped.sum())}.")
    return "\n".join(lines)


def claim3(runs: pd.DataFrame) -> str:
    """Compute per mode and arrangement (the mean over goals of the runs' mean update) and its
    growth from the bottle to the cups."""
    c = cells(runs)
    m = c.groupby(["mode", "arrangement"], observed=True)["compute_mean_ms"].mean().unstack()
    arrs = [a for a in ARRANGEMENT_ORDER if a in m.columns]
    lines = ["| mode | " + " | ".join(f"{a} [ms]" for a in arrs) + " | cups / bottle |",
             "|---|" + "---|" * (len(arrs) + 1)]
    for mode in [x for x in MODE_ORDER if x in m.index]:
        vals = m.loc[mode]
        growth = vals["cups"] / vals["bottle"] if {"cups", "bottle"} <= set(arrs) else np.nan
        lines.append(f"| {mode} | " + " | ".join(f"{vals[a]:.1f}" for a in arrs) + f" | {growth:.2f} |")
    return "\n".join(lines)
