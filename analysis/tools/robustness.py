"""The first disturbance level at which each mode drops anything, per arrangement, as Markdown.

    python analysis/tools/robustness.py runs/robustness

Reads the campaign's logs, or (:func:`table`, analysis/render.py) its results
(``upright_cli.report.robustness_table``): for every disturbance, arrangement and mode, the
mildest swept level at which at least one run dropped an object, or "none up to L" with L the
most severe level run. Levels run from nominal toward severe: down for ``mu_scale``, up for the
others.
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
                row[mode] = f"none {'down' if dist == 'mu_scale' else 'up'} to {g['level'].iloc[-1]:g}"
            else:
                first = dropped.iloc[0]
                row[mode] = f"{first['level']:g} ({first['drop_rate'] * first['runs']:.0f}/{first['runs']:.0f})"
        rows.append(row)
    return rows


def table(runs) -> str:
    """Markdown: the first-drop table (levels in the figure's units), then what the runs' failed
    updates and the realised vibration say."""

    from upright_cli.report import ARRANGEMENT_ORDER, DISTURBANCE_AXES, MODE_ORDER, ordered

    tab = robustness_table(runs)
    order = {d: i for i, d in enumerate(DISTURBANCE_AXES)}
    arrs = {a: i for i, a in enumerate(ordered(tab.arrangement, ARRANGEMENT_ORDER))}
    scaled = tab.assign(level=tab.level * tab.disturbance.map(lambda d: DISTURBANCE_AXES.get(d, ("", 1.0))[1]),
                        _order=tab.disturbance.map(lambda d: order.get(d, len(order))), _arr=tab.arrangement.map(arrs))
    rows = first_drops(scaled.sort_values(["_order", "_arr", "mode", "level"], kind="stable"))
    modes = ordered({k for r in rows for k in r} - {"disturbance", "arrangement"}, MODE_ORDER)
    lines = ["| disturbance | arrangement | " + " | ".join(modes) + " |", "|---|---|" + "---|" * len(modes)]
    last = None
    for r in rows:
        name = DISTURBANCE_AXES.get(r["disturbance"], (r["disturbance"], 1.0))[0]
        lines.append(f"| {name if r['disturbance'] != last else ''} | {r['arrangement']} | "
                     + " | ".join(r.get(m, "") for m in modes) + " |")
        last = r["disturbance"]
    lines.append("\n(\"k/n\": k of the n runs at that level dropped an object.)")
    failed = runs[runs.failed_updates > 0]
    if failed.empty:
        lines.append("\nNo policy update failed in any run.")
    else:
        def where(d, lv):
            if not d:
                return "nominal"
            label, factor = DISTURBANCE_AXES.get(d, (d, 1.0))
            return label if lv != lv else f"{label} = {lv * factor:g}"

        places = "; ".join(where(d, lv) for d, lv in sorted(set(zip(failed.disturbance, failed.level))))
        after = failed[failed.dropped.astype(bool)]
        lines.append(f"\nPolicy updates failed in {len(failed)} of {len(runs)} runs ({int(failed.failed_updates.sum())} "
                     f"updates), at {places}; {len(after)} of those runs dropped an object.")
    vib = tab[(tab.disturbance == "vibration") & (tab.level > 0)]
    if len(vib):
        ratio = vib.realised_level / vib.level
        ok = ratio[(vib.drop_rate < 1)]
        lines.append(f"\nVibration as realised at the EE (median of a cell's runs) over the level asked for: "
                     f"{ok.min():.2f}–{ok.max():.2f} in the {len(ok)} cells where some run kept its objects"
                     + (f"; {ratio[vib.drop_rate == 1].max():.1f} at most where every run dropped (a falling object's "
                        "impacts on the tray count as vibration)." if (vib.drop_rate == 1).any() else "."))
    return "\n".join(lines)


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
