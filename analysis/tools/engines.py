"""The same campaigns in PyBullet and MuJoCo, side by side (analysis/README.md §Two engines),
rendered by analysis/render.py from the results of ``fig5`` / ``fig5_mujoco`` and
``robustness_engines`` / ``robustness_engines_mujoco``.

``fig5_table``: per arrangement, goal and mode, each engine's dropped runs, the median and range
of the kept runs' object error [mm] and the largest final distance to the goal [m], and whether
the engines agree on the drops. ``drops_table``: the first-drop table of ``robustness.py`` for
each engine in one table, with the latest time a dropped run lost its first object.
``figure``: each run's object error in MuJoCo against the same run (arrangement, mode, goal,
seed) in PyBullet.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pandas as pd

from upright_cli.report import ARRANGEMENT_ORDER, GOAL_ORDER, MODE_ORDER, goal_label, ordered, robustness_table, \
    setting_text

sys.path.insert(0, str(Path(__file__).resolve().parent))
from robustness import disturbance_label, first_drop_rows  # noqa: E402  (the one first-drop rule, beside this script)
from pairs import SAME_RUN, same_runs  # noqa: E402
from spans import median_span, span  # noqa: E402

ENGINES = ("pybullet", "mujoco")


def both(pybullet: pd.DataFrame, mujoco: pd.DataFrame) -> pd.DataFrame:
    """The runs the two campaigns share (the same arrangement, mode, goal, seed and disturbance:
    a campaign with more repeats contributes only the ones the other has), in one table, each
    checked to be the engine it claims."""
    for df, engine in zip((pybullet, mujoco), ENGINES):
        if set(df["physics"]) != {engine}:
            raise ValueError(f"expected runs in {engine}, found {sorted(set(df['physics']))}")
    keys = [k for k in SAME_RUN if k in pybullet and k in mujoco]
    common = pybullet[keys].merge(mujoco[keys]).drop_duplicates()
    return pd.concat([pybullet.merge(common), mujoco.merge(common)], ignore_index=True)


def _cell(d: pd.DataFrame) -> str:
    kept = d[~d.dropped.astype(bool)]
    parts = [f"dropped {int(d.dropped.sum())}/{len(d)}"] if d.dropped.any() else []
    if len(kept):
        e = kept.error_max_mm
        parts.append(median_span(e.median(), e.min(), e.max(), len(e), unit=" mm") if len(kept) > 1 else f"{e.iloc[0]:.3g} mm")
        parts.append(f"{kept.goal_distance_m.max():.3f} m")
    return "; ".join(parts)


def fig5_table(df: pd.DataFrame) -> str:
    modes = ordered(df["mode"], MODE_ORDER)
    lines = ["| arrangement | goal | mode | PyBullet | MuJoCo | drops agree |", "|---|---|---|---|---|---|"]
    agree = total = 0
    for a in [a for a in ARRANGEMENT_ORDER if a in set(df["arrangement"])]:
        for g in GOAL_ORDER:
            for m in modes:
                d = df[(df.arrangement == a) & (df.goal == g) & (df["mode"] == m)]
                if d.empty:  # a cell neither campaign ran: nothing to agree on
                    continue
                by = {e: d[d.physics == e] for e in ENGINES}
                same = int(by["pybullet"].dropped.sum()) == int(by["mujoco"].dropped.sum())
                agree, total = agree + same, total + 1
                lines.append(f"| {a} | {goal_label(g)} | {m} | {_cell(by['pybullet'])} | "
                             f"{_cell(by['mujoco'])} | {'yes' if same else '**no**'} |")
    lines.append(f"\nDrop counts agree in {agree} of {total} cells.")
    return "\n".join(lines)


def _latest_first_drop(df: pd.DataFrame) -> float:
    """The latest time [s] at which a dropped run lost its first object: how long the runs must
    last to see every drop."""
    return float(df.loc[df.dropped.astype(bool), "first_drop_s"].max())


def drops_table(df: pd.DataFrame) -> str:
    rows = {e: first_drop_rows(robustness_table(df[df.physics == e])) for e in ENGINES}
    key = {(r["disturbance"], r["arrangement"]): r for r in rows["mujoco"]}
    lines = ["| disturbance | arrangement | full: PyBullet | full: MuJoCo | robust: PyBullet | robust: MuJoCo |",
             "|---|---|---|---|---|---|"]
    same = total = 0
    last = None
    for r in rows["pybullet"]:
        m = key.get((r["disturbance"], r["arrangement"]), {})
        name = disturbance_label(r["disturbance"]) if r["disturbance"] != last else ""
        last = r["disturbance"]
        lines.append(f"| {name} | {r['arrangement']} | {r.get('full', '-')} | {m.get('full', '-')} | "
                     f"{r.get('robust', '-')} | {m.get('robust', '-')} |")
        for mode in ("full", "robust"):
            if mode in r and mode in m:
                same, total = same + (r[mode] == m[mode]), total + 1
    lines.append(f"\n{same} of the {total} entries agree.")
    for e in ENGINES:
        last = _latest_first_drop(df[df.physics == e])
        lines.append(f"\n{e}: no run dropped an object." if np.isnan(last) else
                     f"\n{e}: every dropped run lost its first object by {last:.2f} s of its {df.duration_s.max():g} s.")
    return "\n".join(lines)


def figure(df: pd.DataFrame, out) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from upright_cli.report.fig5 import MODE_COLOURS

    pair = same_runs(df[df.physics == "pybullet"], df[df.physics == "mujoco"], ("_pb", "_mj"))
    fig, ax = plt.subplots(figsize=(6.8, 6.0))
    floor = 1e-3  # [mm]: a kept run's error is plotted at least here, a dropped one at the top
    top = 10 ** np.ceil(np.log10(max(pair[["error_max_mm_pb", "error_max_mm_mj"]].max().max(), 10)))
    for mode in [m for m in ("none", "upward", "full", "robust") if m in set(pair["mode"])]:
        p = pair[pair["mode"] == mode]
        x = np.where(p.dropped_pb.astype(bool), top, np.maximum(p.error_max_mm_pb, floor))
        y = np.where(p.dropped_mj.astype(bool), top, np.maximum(p.error_max_mm_mj, floor))
        ax.scatter(x, y, s=22, alpha=0.75, color=MODE_COLOURS.get(mode), label=f"{mode} ({len(p)} runs)")
    ax.plot([floor, top], [floor, top], color="0.6", lw=0.8, ls="--", label="same error")
    ax.set(xscale="log", yscale="log", xlim=(floor * 0.7, top * 1.6), ylim=(floor * 0.7, top * 1.6),
           xlabel="object error in PyBullet [mm] (dropped: right edge)",
           ylabel="object error in MuJoCo [mm] (dropped: top edge)")
    ax.set_title(f"Fig. 5 grid in two engines, the same runs in each:\n{setting_text(df[df.physics == 'pybullet'])},\n"
                 f"seeded {span(100 * df.mu_noise, 'g')} % friction noise", fontsize=10)
    ax.legend(loc="upper left", fontsize=8)
    ax.grid(True, which="major", lw=0.3)
    fig.tight_layout()
    fig.savefig(out, dpi=130)
    plt.close(fig)
