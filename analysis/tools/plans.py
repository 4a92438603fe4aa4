"""Why None and Upward drop the objects on goals 1 and 3 but often not on goal 2: the plans
they make from home, judged with the objects' real friction.

    python analysis/tools/plans.py [RESULTS_CSV]

For the bottle, arch and cups under none and upward, to each of Fig. 5's goals, plans from
home with the shipped controller (``upright plan``) and writes every plan's drawing
(:class:`upright_cli.planning.PlanDrawing`, a row per node and contact point) to
``analysis/results/plans.csv``. From that table, analysis/render.py makes the README's table
of the nodes (every 0.1 s over the 2 s horizon) that no contact forces with the real friction
(mu - margin) can balance, with the largest balance residual [N and N m mixed, as the
Newton-Euler rows] (:func:`table`), and the two plan plots (:func:`figure`).
"""

from __future__ import annotations

import sys
from pathlib import Path

from spans import span
from upright_cli.report import ARRANGEMENT_ORDER, GOAL_ORDER, goal_label

RESULTS = Path(__file__).resolve().parents[1] / "results" / "plans.csv"
MODES = ("none", "upward")
#: The plan plots the README shows: file -> (arrangement, mode, goal)
FIGURES = {"plan_bottle_none_goal1.png": ("bottle", "none", GOAL_ORDER[0]),
           "plan_bottle_none_goal2.png": ("bottle", "none", GOAL_ORDER[1])}


def spans(times: list[float], dt: float) -> str:
    """Consecutive node times (``dt`` [s] apart) as ranges: [0.1, 0.2, 0.3, 0.7] -> '0.1–0.3, 0.7 s' ('none')."""
    if not times:
        return "none"
    out, start, prev = [], times[0], times[0]
    for t in times[1:] + [None]:
        if t is not None and t - prev < 1.5 * dt:
            prev = t
            continue
        out.append(f"{start:.1f}" if prev == start else f"{start:.1f}–{prev:.1f}")
        if t is not None:
            start = prev = t
    return ", ".join(out) + " s"


def write_results(path: Path = RESULTS) -> int:
    """Plan every (arrangement, mode, goal) from home and write their drawings to ``path``; the
    number of rows."""
    import pandas as pd

    from upright_cli.planning import plan_drawing, plan_from_home
    from upright_cli.report.table_text import write_csv

    frames = []
    for arr in ARRANGEMENT_ORDER:
        for mode in MODES:
            for goal in GOAL_ORDER:
                offset = tuple(float(g) for g in goal.split(","))
                _, plan, mpc = plan_from_home(arr, mode, offset)
                frames.append(plan_drawing(mpc, plan, offset).to_frame())
    df = pd.concat(frames, ignore_index=True)
    write_csv(df, path, missing="nan", float_format="%.7g")  # 7 digits: the plots and the table's residuals
    return len(df)


def drawings(df) -> dict:
    """The plans of the table :func:`write_results` wrote: (arrangement, mode, goal) -> drawing."""
    from upright_cli.planning import PlanDrawing

    return {key: PlanDrawing.from_frame(g) for key, g in df.groupby(["arrangement", "mode", "goal"], sort=False)}


def table(df) -> str:
    """Markdown: per arrangement and mode, each goal's unbalanced nodes and largest residual."""
    plans = drawings(df)
    lines = ["| arrangement | mode | " + " | ".join(goal_label(g, numbered=True) for g in GOAL_ORDER) + " |",
             "|---|---|" + "---|" * len(GOAL_ORDER)]
    for arr in ARRANGEMENT_ORDER:
        for mode in MODES:
            cells = []
            for goal in GOAL_ORDER:
                d = plans[(arr, mode, goal)]
                cells.append(f"{spans(d.unbalanced_s, d.dt)} (residual {d.residual.max():.2g})")
            lines.append(f"| {arr} | {mode} | " + " | ".join(cells) + " |")
    def over(g, f, fmt):
        return span((f(plans[(a, m, g)]) for a in ARRANGEMENT_ORDER for m in MODES), fmt)

    lines += ["", "(largest residual of the Newton–Euler rows, N and N m mixed.) Unbalanced nodes of the "
              f"{len(next(iter(plans.values())).t) - 1} after the first, per goal over these plans: " + "; ".join(
                  f"{goal_label(g, numbered=True)}: {over(g, lambda d: int(d.unbalanced[1:].sum()), 'd')}, largest "
                  f"residual {over(g, lambda d: d.residual.max(), '.2g')}" for g in GOAL_ORDER) + "."]
    return "\n".join(lines)


def figure(df, file: str, path: Path) -> None:
    """The plan plot ``file`` of :data:`FIGURES`, drawn at ``path`` (``upright plan --plot``'s drawing)."""
    from upright_cli.planning import draw_plan

    draw_plan(drawings(df)[FIGURES[file]], path)


if __name__ == "__main__":
    out = Path(sys.argv[1]) if len(sys.argv) > 1 else RESULTS
    print(f"{out}: {write_results(out)} rows")
