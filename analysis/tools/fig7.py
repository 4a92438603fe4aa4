"""Fig. 7, the projectile experiment, beside the paper's (analysis/README.md §Fig. 7; campaign
``projectile``), and the projectile formulations on the same throws (campaigns
``projectile_nodes``, ``projectile_path``, ``projectile_authors``, ``projectile_authors_05mm``).
Rendered by analysis/render.py."""

from __future__ import annotations

import pandas as pd
from spans import span

from upright_cli.sim.summary import COMPUTE_WINDOW_S

#: The paper's column, as its §V-C reports 20 throws on hardware.
PAPER = {"avoided": "19 of 20 (one drop from aggressive motion)", "react": "< 0.75 s",
         "initial": "in every throw but one", "actual": "\"not always completely out of collision\"",
         "error": "32 mm (ignoring the failure)", "compute": "max 20 ms (8-core laptop)"}
PAPER_AVOIDED = 19 / 20


def table(runs: pd.DataFrame) -> str:
    """Ours against the paper's: throws avoided, time to react, penetration had the robot stood
    still and as it moved, object error, compute."""
    from upright_cli.report.tables import fig7_runs

    d = fig7_runs(runs)
    hit, drop = d.ball_hit_tray.astype(bool), d.dropped.astype(bool)
    ok = ~hit & ~drop
    n = len(d)
    touched = "no ball touched the tray or bottle" if not hit.any() else f"{int(hit.sum())} touched the tray or bottle"
    r, pi, pa = d.reaction_time_s, d.penetration_initial_mm, d.penetration_actual_mm
    rows = [("avoided without dropping the bottle", f"**{int(ok.sum())} of {n}**, {touched}", PAPER["avoided"]),
            ("time to react (first sighting → collision)", f"{span(r, '.2f')} s (mean {r.mean():.2f} s)",
             PAPER["react"]),
            ("penetration, initial", f"{span(pi, '.0f')} mm (mean {pi.mean():.0f} mm)", PAPER["initial"]),
            ("penetration, actual", f"{span(pa, '.0f')} mm (mean {pa.mean():.0f} mm)", PAPER["actual"]),
            ("max object error", f"{d[~drop].error_max_mm.max():.2f} mm", PAPER["error"]),
            (f"compute, mean over the first {COMPUTE_WINDOW_S:g} s / max",
             f"{d.compute_mean_ms.mean():.1f} / {d.compute_max_ms.max():.1f} ms (2 runs sharing 2 cores)",
             PAPER["compute"])]
    lines = [f"| | ours ({n} simulated throws) | paper (20 throws on hardware) |", "|---|---|---|"]
    lines += [f"| {a} | {b} | {c} |" for a, b, c in rows]
    share = ok.mean() if n else float("nan")
    verdict = "**Reproduced**" if share >= PAPER_AVOIDED else "**Not reproduced**"
    lines.append(f"\n{verdict}: {int(ok.sum())} of {n} throws avoided without a drop ({100 * share:.0f} %) against "
                 f"the paper's {100 * PAPER_AVOIDED:.0f} %.")
    return "\n".join(lines)


def variants(frames: dict[str, pd.DataFrame]) -> str:
    """Per formulation (``frames``: its campaign's runs by variant name) and per throw
    direction: throws, avoided (no hit, no drop), grazing hits, drops, the reaction time and
    initial penetration ranges, the deepest actual penetration, the largest error of the avoided
    throws, compute mean / max."""
    lines = ["| variant | throws | avoided (no hit, no drop) | grazing hits | drops | reaction s | "
             "penetration initial mm | actual mm (max) | error max mm (avoided) | compute mean / max ms |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for v, df in frames.items():
        for sc in [None] + sorted(set(df["scenario"])):
            d = df if sc is None else df[df.scenario == sc]
            hit, drop = d["ball_hit_tray"].astype(bool), d["dropped"].astype(bool)
            ok = ~hit & ~drop
            label = v if sc is None else f"{v}, {sc}"
            lines.append(
                f"| {label} | {len(d)} | {int(ok.sum())} | {int((hit & ~drop).sum())} | {int(drop.sum())} | "
                f"{span(d.reaction_time_s, '.2f')} | {span(d.penetration_initial_mm, '.0f')} | "
                f"{d.penetration_actual_mm.max():.0f} | {d[ok].error_max_mm.max():.2f} | "
                f"{d.compute_mean_ms.mean():.1f} / {d.compute_max_ms.max():.1f} |")
    return "\n".join(lines)
