"""Compare campaigns run with different controller configurations, as Markdown tables.

    python analysis/tools/compare.py slack runs/slack_exact runs/slack_soft ...

Each folder is one variant (its name after the first "_" labels it). ``slack``: per arrangement,
mode and goal, the object error [mm], final distance to the goal [m] and mean compute time over
the first 6 s [ms] of each variant. (Fig. 5's table is tools/fig5.py's, the projectile
formulations' tools/fig7.py's, both rendered from results by analysis/render.py.)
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


if __name__ == "__main__":
    kind, folders = sys.argv[1], sys.argv[2:]
    data = load(folders)
    print({"slack": slack_table}[kind](data))
