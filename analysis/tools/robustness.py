"""The first disturbance level at which each mode drops anything, per arrangement, as Markdown.

    python analysis/tools/robustness.py runs/robustness

Reads the campaign's logs, or (:func:`table`, analysis/render.py) its results
(``upright_cli.report.robustness_table``): for every disturbance, arrangement and mode, the
mildest swept level at which at least one run dropped an object, or "none up to L" (for less
friction "none down to L") with L the most severe level run.
"""

from __future__ import annotations

import sys

from spans import span

from upright_cli.report import collect_runs, robustness_table
from upright_cli.report.robustness import SEVERE_DOWNWARD


def first_drops(table) -> list[dict]:
    """Per disturbance and arrangement of ``table`` (``robustness_table``'s, in its order), each
    mode's first level that dropped anything (``level (k/n)``) or ``none up to L`` (``down to``
    where less is more severe)."""
    rows = []
    for (dist, arr), part in table.groupby(["disturbance", "arrangement"], sort=False):
        row = {"disturbance": dist, "arrangement": arr}
        down = dist in SEVERE_DOWNWARD
        for mode, g in part.groupby("mode"):
            g = g.sort_values("level", ascending=not down)
            dropped = g[g["drop_rate"] > 0]
            if dropped.empty:
                row[mode] = f"none {'down' if down else 'up'} to {g['level'].iloc[-1]:g}"
            else:
                first = dropped.iloc[0]
                row[mode] = f"{first['level']:g} ({first['drop_rate'] * first['runs']:.0f}/{first['runs']:.0f})"
        rows.append(row)
    return rows


def _axis(dist: str) -> tuple[str, float]:
    """A disturbance's figure axis: its label with the unit, and the factor from the run
    option's unit to the axis's (a disturbance the figure does not know: its name, 1)."""
    from upright_cli.report import DISTURBANCE_AXES

    return DISTURBANCE_AXES.get(dist, (dist, 1.0))


def disturbance_label(dist: str) -> str:
    """A disturbance as the figure's axis names it, with its unit."""
    return _axis(dist)[0]


def first_drop_rows(tab) -> list[dict]:
    """:func:`first_drops` of ``robustness_table``'s ``tab``, levels in the figure's units
    (``DISTURBANCE_AXES``), disturbances in the figure's order and arrangements in the paper's."""
    from upright_cli.report import ARRANGEMENT_ORDER, DISTURBANCE_AXES, ordered

    order = {d: i for i, d in enumerate(DISTURBANCE_AXES)}
    arrs = {a: i for i, a in enumerate(ordered(tab.arrangement, ARRANGEMENT_ORDER))}
    scaled = tab.assign(level=tab.level * tab.disturbance.map(lambda d: _axis(d)[1]),
                        _order=tab.disturbance.map(lambda d: order.get(d, len(order))), _arr=tab.arrangement.map(arrs))
    return first_drops(scaled.sort_values(["_order", "_arr", "mode", "level"], kind="stable"))


def table(runs) -> str:
    """Markdown: the first-drop table (levels in the figure's units), then what the runs' failed
    updates and the realised vibration say."""
    from upright_cli.report import MODE_ORDER, ordered

    tab = robustness_table(runs)
    rows = first_drop_rows(tab)
    modes = ordered({k for r in rows for k in r} - {"disturbance", "arrangement"}, MODE_ORDER)
    lines = ["| disturbance | arrangement | " + " | ".join(modes) + " |", "|---|---|" + "---|" * len(modes)]
    last = None
    for r in rows:
        lines.append(f"| {disturbance_label(r['disturbance']) if r['disturbance'] != last else ''} | {r['arrangement']} | "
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
            label, factor = _axis(d)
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
                     f"{span(ok, '.2f')} in the {len(ok)} cells where some run kept its objects"
                     + (f"; {ratio[vib.drop_rate == 1].max():.1f} at most where every run dropped (a falling object's "
                        "impacts on the tray count as vibration)." if (vib.drop_rate == 1).any() else "."))
    return "\n".join(lines)


def main(folder: str) -> None:
    runs, skipped = collect_runs(folder)
    if skipped:
        print(f"{folder}: skipped {len(skipped)} logs (unfinished runs among them)", file=sys.stderr)
    print(table(runs))


if __name__ == "__main__":
    main(sys.argv[1])
