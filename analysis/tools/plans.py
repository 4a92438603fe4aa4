"""Why None and Upward drop the objects on goals 1 and 3 but often not on goal 2: the plans
they make from home, judged with the objects' real friction.

    python analysis/tools/plans.py [FIGURE_DIR]

For the bottle, arch and cups under none and upward, to each of Fig. 5's goals, plans from
home with the shipped controller (``upright plan``) and prints a Markdown table: the nodes
(every 0.1 s over the 2 s horizon) that no contact forces with the real friction (mu - margin)
can balance, and the largest balance residual [N and N m mixed, as the Newton-Euler rows].
With FIGURE_DIR, also writes ``plan_bottle_none_goal1.png`` and ``plan_bottle_none_goal2.png``
there (``upright plan --plot``).
"""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path

from upright_cli.planning import plan_from_home, plot_plan
from upright_cli.report import GOAL_ORDER

FIGURES = {("bottle", "none", 0): "plan_bottle_none_goal1.png", ("bottle", "none", 1): "plan_bottle_none_goal2.png"}


def spans(times: list[float], dt: float = 0.1) -> str:
    """Consecutive node times as ranges: [0.1, 0.2, 0.3, 0.7] -> '0.1–0.3, 0.7' [s]."""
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
    return ", ".join(out)


def main(figure_dir: Path | None) -> None:
    scratch = Path(tempfile.mkdtemp())  # the plots nobody asked for
    print("| arrangement | mode | goal | unbalanced nodes [s] | largest residual |")
    print("|---|---|---|---|---|")
    for arr in ("bottle", "arch", "cups"):
        for mode in ("none", "upward"):
            for i, goal in enumerate(GOAL_ORDER):
                offset = tuple(float(g) for g in goal.split(","))
                _, plan, mpc = plan_from_home(arr, mode, offset)
                name = FIGURES.get((arr, mode, i))
                path = (figure_dir / name) if (figure_dir and name) else scratch / "plan.png"
                drawn = plot_plan(mpc, plan, path)
                print(f"| {arr} | {mode} | {i + 1} ({goal.replace(',', ', ')}) | {spans(drawn['unbalanced_s'])} | "
                      f"{drawn['residual'].max():.2f} |")


if __name__ == "__main__":
    main(Path(sys.argv[1]) if len(sys.argv) > 1 else None)
