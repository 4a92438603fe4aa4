"""The first disturbance level at which each mode drops anything, per arrangement, as Markdown.

    python analysis/tools/robustness.py runs/robustness

Reads the campaign's logs (``upright_cli.report.robustness_table``): for every disturbance,
arrangement and mode, the mildest swept level at which at least one run dropped an object,
or "none up to L" with L the most severe level run. Levels run from nominal toward severe:
down for ``mu_scale``, up for the others.
"""

from __future__ import annotations

import sys

from upright_cli.report import collect_runs, robustness_table


def first_drops(table) -> list[dict]:
    rows = []
    for (dist, arr), part in table.groupby(["disturbance", "arrangement"], sort=False):
        row = {"disturbance": dist, "arrangement": arr}
        for mode, g in part.groupby("mode"):
            g = g.sort_values("level", ascending=(dist != "mu_scale"))
            dropped = g[g["drop_rate"] > 0]
            if dropped.empty:
                row[mode] = f"none up to {g['level'].iloc[-1]:g}"
            else:
                first = dropped.iloc[0]
                row[mode] = f"{first['level']:g} ({first['drop_rate'] * first['runs']:.0f}/{first['runs']:.0f})"
        rows.append(row)
    return rows


def main(folder: str) -> None:
    runs, skipped = collect_runs(folder)
    if skipped:
        print(f"{folder}: skipped {len(skipped)} logs (unfinished runs among them)", file=sys.stderr)
    rows = first_drops(robustness_table(runs))
    modes = sorted({k for r in rows for k in r} - {"disturbance", "arrangement"})
    print("| disturbance | arrangement | " + " | ".join(modes) + " |")
    print("|---|---|" + "---|" * len(modes))
    for r in rows:
        print(f"| {r['disturbance']} | {r['arrangement']} | " + " | ".join(r.get(m, "-") for m in modes) + " |")


if __name__ == "__main__":
    main(sys.argv[1])
