"""The paper's Fig. 7: projectile avoidance over the runs with a thrown ball."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .tables import ordered


def plot_fig7(df, path: Path, label: str = "", names: dict | None = None) -> dict:
    """The paper's Fig. 7 for projectile runs of one series: left, the time the controller had
    between first seeing the ball and the collision that would have happened had the robot not
    moved [s]; right, the largest penetration of the ball's and the tray's collision spheres
    had the robot not moved ("initial") and as it happened ("actual") [mm]. Small dots: throws
    (colour: scenario); red: mean ± one standard deviation; blue: the smallest and largest
    throw. Returns the drawn statistics: per column (``reaction_s``, ``initial_mm``,
    ``actual_mm``) the mean, std, min and max over the throws with a value."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.lines import Line2D

    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(8.4, 4.0), gridspec_kw={"width_ratios": [1, 2]})
    scen = ordered(df["scenario"])
    rng = np.random.default_rng(0)  # fixed jitter: the same logs give the same picture
    stats = {}

    def column(ax, x, values, colours, key):
        v = np.asarray(values, float)
        ok = np.isfinite(v)
        ax.scatter(x + 0.08 * rng.standard_normal(int(ok.sum())), v[ok], s=12, c=np.asarray(colours)[ok], alpha=0.6,
                   zorder=2)
        v = v[ok]
        if len(v):
            ax.errorbar(x + 0.3, v.mean(), yerr=v.std(), fmt="o", color="red", capsize=3, zorder=3)
            ax.scatter([x + 0.3, x + 0.3], [v.min(), v.max()], color="blue", s=14, zorder=3)
            stats[key] = {"mean": float(v.mean()), "std": float(v.std()), "min": float(v.min()), "max": float(v.max()),
                          "n": len(v)}

    colours = [f"C{scen.index(s)}" for s in df["scenario"]]
    column(ax1, 0, df["reaction_time_s"], colours, "reaction_s")
    ax1.set_xticks([0])
    ax1.set_xticklabels(["to collision"])
    ax1.set_ylabel("time from first sighting [s]")
    column(ax2, 0, df["penetration_initial_mm"], colours, "initial_mm")
    column(ax2, 1, df["penetration_actual_mm"], colours, "actual_mm")
    ax2.set_xticks([0, 1])
    ax2.set_xticklabels(["initial (robot still)", "actual"])
    ax2.set_ylabel("max penetration [mm]")
    names = names or {}  # a scenario's name in the legend (default: its file's stem)
    handles = [Line2D([], [], marker="o", ls="none", color=f"C{i}", alpha=0.6, ms=4, label=names.get(s, s))
               for i, s in enumerate(scen)]
    handles += [Line2D([], [], marker="o", color="red", ms=5, label="mean ± 1 std"),
                Line2D([], [], marker="o", ls="none", color="blue", ms=4, label="min and max")]
    fig.legend(handles=handles, loc="lower center", ncol=len(handles), fontsize=8, frameon=False)
    n = len(df)
    missed = int((~df["ball_hit_tray"].astype(bool)).sum())
    dropped = int(df["dropped"].astype(bool).sum())
    title = f"Projectile avoidance{': ' + label if label else ''}\n{n} throw{'s' if n != 1 else ''}: " \
            f"{missed} missed the tray and objects, {dropped} dropped an object"
    fig.suptitle(title, fontsize=9)
    fig.tight_layout(rect=(0, 0.07, 1, 1))
    fig.savefig(path, dpi=120, format="png")
    plt.close(fig)
    return stats
