"""Balancing versus speed along tray paths (docs/design.md §Tasks): the figure the paper does
not have — tracking error and object error against the path's speed."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .fig5 import MODE_COLOURS
from .tables import ARRANGEMENT_ORDER, ordered, setting_text

_MARKERS = "osD^v<>"


def plot_paths(df, path: Path) -> dict:
    """Two panels over the runs along a tray path (``ee_path`` tasks): the tracking error's p95
    and the largest object error [mm, log scale], each against the path's nominal speed [m/s];
    one line per arrangement (marker) and mode (colour) through the mean of its runs at each
    speed; a run that dropped an object is a cross at the top of the error panel (its error is
    where the object fell, not how well it was carried). Returns what was drawn: per line its
    points (speed, tracking p95 mm, object error mm, dropped runs, runs)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.ticker import FuncFormatter, LogLocator, NullFormatter

    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(9.6, 4.2), layout="constrained")
    drawn = {}
    arrangements = ordered(df["arrangement"], ARRANGEMENT_ORDER)
    top = max(1.0, float(np.nanmax(df["error_max_mm"]))) if len(df) else 1.0
    for (arr, mode), d in df.groupby(["arrangement", "mode"], sort=False):
        style = {"marker": _MARKERS[arrangements.index(arr) % len(_MARKERS)], "color": MODE_COLOURS.get(mode, "k")}
        points = []
        for speed, g in d.groupby("path_speed_mps"):
            kept = g[~g["dropped"].astype(bool)]
            points.append((float(speed), float(g["tracking_p95_mm"].mean()),
                           float(kept["error_max_mm"].mean()) if len(kept) else np.nan,
                           int(g["dropped"].astype(bool).sum()), len(g)))
        x, track, err, drops, _ = (np.array(c) for c in zip(*points))
        label = f"{arr}, {mode}"
        ax1.plot(x, track, ls="-", ms=6, label=label, **style)
        ax2.plot(x, err, ls="-", ms=6, label=label, **style)
        if drops.any():
            ax2.scatter(x[drops > 0], np.full(int((drops > 0).sum()), 2 * top), marker="x", s=60, color=style["color"],
                        zorder=3)
        drawn[label] = [dict(zip(("speed_mps", "tracking_p95_mm", "error_mm", "dropped", "runs"), p)) for p in points]
    ax1.set_ylabel("tray tracking error, p95 [mm]")
    ax2.set_ylabel("largest object error [mm]")
    ax1.set_title("distance of the tray from r_d(t) while the path lasts", fontsize=8)
    ax2.set_title("runs that kept every object; × at the top: a run that dropped one", fontsize=8)
    for ax in (ax1, ax2):
        ax.set_xlabel("path speed [m/s]")
        ax.set_yscale("log")
        ax.yaxis.set_major_locator(LogLocator(subs=(1.0, 2.0, 5.0)))
        ax.yaxis.set_major_formatter(FuncFormatter(lambda v, _: f"{v:g}"))
        ax.yaxis.set_minor_formatter(NullFormatter())
        ax.grid(True, which="both", alpha=0.3)
    ax1.legend(fontsize=8)
    dropped = int(df["dropped"].astype(bool).sum())
    setting = setting_text(df, duration=False)  # a task's run lasts its task: no one run length
    fig.suptitle(f"Balancing versus speed along tray paths: {setting}, {dropped} dropped an object", fontsize=10)
    fig.savefig(path, dpi=120, format="png")
    plt.close(fig)
    return drawn
