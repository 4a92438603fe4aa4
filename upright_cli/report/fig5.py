"""The paper's Fig. 5: object error and compute time per arrangement, goal and mode."""

from __future__ import annotations

import math
from pathlib import Path

from ..sim.summary import COMPUTE_WINDOW_S
from ..vocabulary import GOAL_ORDER, goal_label
from .tables import ARRANGEMENT_ORDER, MODE_ORDER, ordered, setting_text

MODE_COLOURS = {"none": "#9e9e9e", "upward": "#e69f00", "full": "#56b4e9", "robust": "#009e73", "aligned": "#cc79a7"}


def fig5_cells(df) -> dict:
    """What Fig. 5 draws per (arrangement, goal, mode): runs, dropped (runs that dropped an
    object), error_mm (mean, min, max over runs [mm]; NaN when any run dropped: that cell is
    the hatched bar), kept_error_mm (mean over the runs that kept every object [mm], NaN if
    none did; drawn as a diamond in a partly dropping cell), compute_mean_ms (the mean of the
    runs' mean update [ms]: the bar) and compute_max_ms (the slowest single update of those
    runs [ms]: the dot)."""
    cells = {}
    for (arr, goal, mode), c in df.groupby(["arrangement", "goal", "mode"], sort=False):
        dropped = int(c["dropped"].astype(bool).sum())
        e = c["error_max_mm"]
        lo, hi = float(e.min()), float(e.max())
        # the mean of equal values can round a last bit past them (3 x 0.1 -> 0.1 + 1.4e-17)
        err = (math.nan,) * 3 if dropped else (min(max(float(e.mean()), lo), hi), lo, hi)
        kept = e[~c["dropped"].astype(bool)]
        cells[(arr, goal, mode)] = {"runs": len(c), "dropped": dropped, "error_mm": err,
                                    "kept_error_mm": float(kept.mean()) if len(kept) else math.nan,
                                    "compute_mean_ms": float(c["compute_mean_ms"].mean()),
                                    "compute_max_ms": float(c["compute_max_ms"].max())}
    return cells


def plot_fig5(df, path_all: Path, path_error: Path | None = None, path_compute: Path | None = None,
              label: str = "") -> dict:
    """The paper's Fig. 5 from the runs of one series (see the module docstring); returns
    :func:`fig5_cells`, what the bars show. ``label`` names the series in the title."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    arrs = ordered(df["arrangement"], ARRANGEMENT_ORDER)
    goals = ordered(df["goal"], GOAL_ORDER)
    modes = ordered(df["mode"], MODE_ORDER)
    cells = fig5_cells(df)
    # errors span four decades (0.01 mm for robust, tens of mm for none surviving): log axis
    # from the decade below the smallest run that kept its objects to the decade above the largest
    kept = df["error_max_mm"][~df["dropped"].astype(bool) & (df["error_max_mm"] > 0)]
    top = 10 ** math.ceil(math.log10(1.25 * kept.max())) if len(kept) else 100.0
    # at least a factor 2 below the smallest: a bar just above a decade would be a sliver on it
    bottom = 10 ** math.floor(math.log10(kept.min() / 2)) if len(kept) else top / 1e4
    top = max(top, 10 * bottom)
    width = 0.8 / max(1, len(modes))
    window = min(COMPUTE_WINDOW_S, float(df["duration_s"].max()))
    # the compute axis shows the bars: it ends at 2.5x the tallest, and a slowest update past
    # that is drawn at the top as a triangle with its value written (one preempted update of
    # 150 ms would otherwise flatten 3 ms bars to a few pixels)
    means = [c["compute_mean_ms"] for c in cells.values()]
    cap = 2.5 * max(means) if means and max(means) > 0 else None
    off_scale = False

    def draw(axes_row, what):
        nonlocal off_scale
        for ax, arr in zip(axes_row, arrs):
            for j, mode in enumerate(modes):
                colour = MODE_COLOURS.get(mode, "k")
                for i, goal in enumerate(goals):
                    c = cells.get((arr, goal, mode))
                    if c is None:
                        continue
                    x = i + (j - (len(modes) - 1) / 2) * width
                    if what == "compute":
                        ax.bar(x, c["compute_mean_ms"], width, color=colour)
                        slowest = c["compute_max_ms"]
                        if cap is not None and slowest > cap:
                            off_scale = True
                            ax.plot(x, 0.97 * cap, "^", color="k", ms=4, zorder=3, clip_on=False)
                            ax.text(x, 0.92 * cap, f"{slowest:.0f}", rotation=90, ha="center", va="top", fontsize=6)
                        else:
                            ax.plot(x, slowest, "o", color="k", ms=3, zorder=3)
                    elif c["dropped"]:
                        # exactly the axis height (not past it: the bar would cover the title)
                        ax.bar(x, top - bottom, width, bottom=bottom, color=colour, hatch="////", edgecolor="k",
                               linewidth=0.5)
                        # the label low in the bar, where a partly dropping cell's kept runs rarely are
                        ax.text(x, bottom * 1.6, f"{c['dropped']}/{c['runs']} dropped", rotation=90,
                                ha="center", va="bottom", fontsize=6.5,
                                bbox={"facecolor": "white", "edgecolor": "none", "pad": 0.8})
                        if c["dropped"] < c["runs"]:
                            ax.plot(x, c["kept_error_mm"], "D", mfc="white", mec="k", ms=4, zorder=3)
                    else:
                        mean, lo, hi = c["error_mm"]
                        ax.bar(x, max(mean, bottom) - bottom, width, bottom=bottom, color=colour,
                               yerr=[[mean - lo], [hi - mean]], capsize=2, error_kw={"elinewidth": 0.8})
            ax.set_xticks(range(len(goals)))
            ax.set_xticklabels([goal_label(g, numbered=True, sep="\n") for g in goals], fontsize=7)
            ax.set_xlim(-0.5, len(goals) - 0.5)
            ax.set_title(arr)
            if what == "error":
                ax.set_yscale("log")
                ax.set_ylim(bottom, top)
            else:
                ax.set_ylim(0, cap)
            ax.grid(axis="y", lw=0.3)
            ax.set_axisbelow(True)
        axes_row[0].set_ylabel("object error [mm]" if what == "error" else "compute time [ms]")

    mode_handles = [Patch(facecolor=MODE_COLOURS.get(m, "k"), label=m) for m in modes]
    dropped_handle = Patch(facecolor="white", edgecolor="k", hatch="////", linewidth=0.5,
                           label="dropped an object (k of n runs)")
    kept_handle = Line2D([], [], marker="D", mfc="white", mec="k", ls="none", ms=4,
                         label="mean error of the runs that kept every object")
    max_handle = Line2D([], [], marker="o", color="k", ls="none", ms=3, label="slowest single update")
    off_handle = Line2D([], [], marker="^", color="k", ls="none", ms=4,
                        label="slowest update above the axis (its ms written)")
    caption_error = "object error: mean over runs, whiskers min / max run (log scale)"
    caption_compute = f"compute over the first {window:g} s: bar mean of the runs' mean update"
    head = f"Fig. 5: {label} — {setting_text(df, duration=False)}" if label else f"Fig. 5: {setting_text(df)}"

    def finish(fig, handles, caption, path):
        # constrained layout keeps the title, the panel titles and the legend (below) apart
        fig.suptitle(f"{head}\n{caption}", fontsize=9)
        ncol = len(handles) if len(handles) <= 5 else math.ceil(len(handles) / 2)  # the modes in pairs
        fig.legend(handles=handles, loc="outside lower center", ncol=ncol, fontsize=8, frameon=False)
        fig.savefig(path, dpi=120, format="png")
        plt.close(fig)

    fig, axes = plt.subplots(2, len(arrs), figsize=(3.6 * len(arrs) + 0.6, 7.0), squeeze=False, layout="constrained")
    draw(axes[0], "error")
    draw(axes[1], "compute")
    # the drop entries only where the figure has such cells
    drop_handles = [dropped_handle] * any(c["dropped"] for c in cells.values()) + \
        [kept_handle] * any(0 < c["dropped"] < c["runs"] for c in cells.values())
    finish(fig, mode_handles + drop_handles + [max_handle] + [off_handle] * off_scale,
           f"{caption_error}; {caption_compute}, dot the slowest single update", path_all)
    for path, what in ((path_error, "error"), (path_compute, "compute")):
        if path is None:
            continue
        fig, axes = plt.subplots(1, len(arrs), figsize=(3.6 * len(arrs) + 0.6, 3.7), squeeze=False,
                                 layout="constrained")
        draw(axes[0], what)
        if what == "error":
            finish(fig, mode_handles + drop_handles, caption_error, path)
        else:
            finish(fig, mode_handles + [max_handle] + [off_handle] * off_scale,
                   caption_compute + ", dot the slowest single update", path)
    return cells
