"""Compare campaigns run with different controller configurations, as Markdown tables.

    python analysis/tools/compare.py slack runs/slack_exact runs/slack_soft ...
    python analysis/tools/compare.py projectile runs/projectile_nodes runs/projectile_path ...

Each folder is one variant (its name after the first "_" labels it). ``fig5``: the paper's
grid, one column per mode. ``slack``: per arrangement,
mode and goal, the object error [mm], final distance to the goal [m] and mean compute time over
the first 6 s [ms] of each variant. ``projectile``: per variant and throw direction, throws
avoided without a hit or a drop, grazing hits, drops, reaction time, penetration and error.
"""

from __future__ import annotations

import sys
from pathlib import Path

import pandas as pd

from upright_cli.report import ARRANGEMENT_ORDER, GOAL_ORDER, collect_runs


def load(folders: list[str]) -> pd.DataFrame:
    frames = []
    for f in folders:
        df, skipped = collect_runs(f)
        if skipped:
            print(f"{f}: skipped {len(skipped)} logs: {skipped[:3]}", file=sys.stderr)
        df["variant"] = Path(f).name.split("_", 1)[-1]
        frames.append(df)
    return pd.concat(frames, ignore_index=True)


def slack_table(df: pd.DataFrame) -> str:
    variants = list(dict.fromkeys(df["variant"]))
    arrs = [a for a in ARRANGEMENT_ORDER if a in set(df["arrangement"])] + sorted(set(df["arrangement"]) - set(ARRANGEMENT_ORDER))
    lines = ["| arrangement | mode | goal | " + " | ".join(f"{v}: error mm / goal m / ms" for v in variants) + " |",
             "|---|---|---|" + "---|" * len(variants)]
    for a in arrs:
        for mode in ("full", "robust"):
            for g in GOAL_ORDER:
                cells = []
                for v in variants:
                    r = df[(df.arrangement == a) & (df["mode"] == mode) & (df.goal == g) & (df.variant == v)]
                    if r.empty:
                        cells.append("—")
                        continue
                    r = r.iloc[0]
                    err = "dropped" if r.dropped else f"{r.error_max_mm:.2f}"
                    cells.append(f"{err} / {r.goal_distance_m:.3f} / {r.compute_mean_ms:.1f}")
                lines.append(f"| {a} | {mode} | {g} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def projectile_table(df: pd.DataFrame) -> str:
    lines = ["| variant | throws | avoided (no hit, no drop) | grazing hits | drops | reaction s | "
             "penetration initial mm | actual mm (max) | error max mm (avoided) | compute mean / max ms |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for v in dict.fromkeys(df["variant"]):
        for sc in [None] + sorted(set(df[df.variant == v]["scenario"])):
            d = df[(df.variant == v) & ((df.scenario == sc) if sc else True)]
            hit, drop = d["ball_hit_tray"].astype(bool), d["dropped"].astype(bool)
            ok = ~hit & ~drop
            label = v if sc is None else f"{v}, {sc}"
            lines.append(
                f"| {label} | {len(d)} | {int(ok.sum())} | {int((hit & ~drop).sum())} | {int(drop.sum())} | "
                f"{d.reaction_time_s.min():.2f}–{d.reaction_time_s.max():.2f} | "
                f"{d.penetration_initial_mm.min():.0f}–{d.penetration_initial_mm.max():.0f} | "
                f"{d.penetration_actual_mm.max():.0f} | {d[ok].error_max_mm.max():.2f} | "
                f"{d.compute_mean_ms.mean():.1f} / {d.compute_max_ms.max():.1f} |")
    return "\n".join(lines)


def fig5_table(df: pd.DataFrame) -> str:
    """One row per arrangement and goal, one column per mode: mean error [mm] over the runs
    that kept every object (or the drop count), mean final distance to the goal [m], mean
    compute over the first 6 s [ms]."""
    modes = [m for m in ("none", "upward", "full", "robust") if m in set(df["mode"])]
    lines = ["| arrangement | goal | " + " | ".join(modes) + " |", "|---|---|" + "---|" * len(modes)]
    for a in [a for a in ARRANGEMENT_ORDER if a in set(df["arrangement"])]:
        for g in GOAL_ORDER:
            cells = []
            for m in modes:
                d = df[(df.arrangement == a) & (df.goal == g) & (df["mode"] == m)]
                kept = d[~d.dropped.astype(bool)]
                parts = [f"dropped {int(d.dropped.sum())}/{len(d)}"] if d.dropped.any() else []
                if len(kept):
                    parts.append(f"{kept.error_max_mm.mean():.3g} mm")
                parts.append(f"{d.goal_distance_m.mean():.3f} m, {d.compute_mean_ms.mean():.1f} ms")
                cells.append("; ".join(parts))
            lines.append(f"| {a} | ({g.replace(',', ', ')}) | " + " | ".join(cells) + " |")
    return "\n".join(lines)


if __name__ == "__main__":
    kind, folders = sys.argv[1], sys.argv[2:]
    data = load(folders)
    print({"slack": slack_table, "projectile": projectile_table, "fig5": fig5_table}[kind](data))
