"""Disturbance sweeps: the runs of each, the drop rate and error per level, and their figure."""

from __future__ import annotations

import math
from pathlib import Path

from .rows import DISTURBANCES
from .tables import ARRANGEMENT_ORDER, MODE_ORDER, ordered, setting_text


def robustness_runs(df):
    """The runs of disturbance sweeps: those with one disturbance, and the undisturbed runs of
    the same cells (arrangement, goal, mode, series), which are every sweep's nominal point. A
    disturbance without a level (a CoM offset is a point, not a level) is no sweep."""
    swept = df[df["disturbance"].isin(list(DISTURBANCES)) & df["level"].notna()] if not df.empty else df
    if swept.empty:
        return df.iloc[0:0]
    cell = ["arrangement", "goal", "mode", "config", "duration_s", "scenario"]
    keys = set(map(tuple, swept[cell].to_numpy()))
    nominal = df[(df["disturbance"] == "") & df[cell].apply(tuple, axis=1).isin(keys)]
    return df.loc[swept.index.union(nominal.index)]


def robustness_table(df):
    """Per disturbance × arrangement × mode × level: runs, drop rate, mean object error of the
    runs that kept every object [mm] and, for vibration, the median level the runs realised; the
    nominal runs appear at each disturbance's nominal level (a lag of None as 0, latency none as
    0)."""
    import pandas as pd

    d = robustness_runs(df)
    if d.empty:
        return pd.DataFrame()
    rows = []
    nominal = d[d["disturbance"] == ""]
    for dist in [k for k in DISTURBANCES if (d["disturbance"] == k).any()]:
        level0 = DISTURBANCES[dist]
        level0 = 0.0 if level0 in (None, "none") else float(level0)
        swept = d[d["disturbance"] == dist]
        # nominal runs are the sweep's level-0 point, unless the sweep ran that level itself (a
        # lag of 0 s, with its 125 Hz command hold, is not the ideal tracking of no lag)
        part = swept if (swept["level"] == level0).any() else pd.concat([swept, nominal.assign(level=level0)])
        for (arr, mode, level), g in part.groupby(["arrangement", "mode", "level"]):
            kept = g["error_max_mm"].where(~g["dropped"].astype(bool))
            rows.append({"disturbance": dist, "arrangement": arr, "mode": mode, "level": level, "runs": len(g),
                         "drop_rate": float(g["dropped"].astype(bool).mean()), "error_mean_mm": float(kept.mean()),
                         # the vibration a cell realised (median: an object's impact on the tray
                         # inflates its run's measure)
                         "realised_level": float(g["vibration_measured"].median()) if dist == "vibration" else math.nan})
    return pd.DataFrame(rows).sort_values(["disturbance", "arrangement", "mode", "level"]).reset_index(drop=True)


#: How each disturbance's axis is drawn: (label, factor from the level's unit).
DISTURBANCE_AXES = {"mu_scale": ("friction scale [× the file's mu]", 1.0), "mass_error": ("mass error [± %]", 100.0),
                    "com_error": ("CoM error [± mm]", 1e3), "pose_error": ("placement error [± mm]", 1e3),
                    "vibration": ("vibration [m/s² RMS at the EE per m/s of base speed]", 1.0),
                    "tracking_lag": ("joint tracking lag [ms]", 1e3), "latency": ("fixed latency [ms]", 1e3),
                    "inertia_scale": ("inertia scale [× nominal]", 1.0)}


#: The disturbances that grow more severe as their level falls (less friction); the others
#: as it rises.
SEVERE_DOWNWARD = frozenset({"mu_scale"})

#: Each disturbance's name in a title.
DISTURBANCE_NAMES = {"mu_scale": "Less friction", "mass_error": "Mass error", "com_error": "CoM error",
                     "pose_error": "Placement error", "vibration": "Vibration", "tracking_lag": "Joint tracking lag",
                     "latency": "Fixed latency", "inertia_scale": "Inertia scale"}


def robustness_title(runs) -> str:
    """What a robustness figure shows, from its runs (``robustness_runs``): the controller
    series, its setting (:func:`~.tables.setting_text`) and the runs per level."""
    series = ", ".join(sorted(set(runs["config"])))
    seeds = runs.groupby(["disturbance", "arrangement", "mode", "level"], dropna=False).size().max()
    return f"Robustness, each disturbance swept alone: controller {series}; {setting_text(runs)}, {seeds} per level"


def plot_robustness(table, path: Path, title: str = "") -> dict:
    """One row per disturbance: on the left, which runs dropped an object, as a map of
    arrangement and mode against the level (the share of runs in colour, "k/n" written in each
    cell); on the right, the object error of the runs that kept their objects (log scale)
    against the level, a colour per arrangement, a line style per mode. ``title`` above all.
    Returns {disturbance: {(arrangement, mode): [(level, drop rate, error)]}}."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    dists = list(dict.fromkeys(table["disturbance"]))
    arrs = ordered(table["arrangement"], ARRANGEMENT_ORDER)
    colours = dict(zip(arrs, plt.rcParams["axes.prop_cycle"].by_key()["color"] * 3))
    styles = {"full": "-", "robust": "--", "aligned": ":", "none": "-.", "upward": (0, (1, 1))}
    keys = sorted(set(zip(table["arrangement"], table["mode"])),
                  key=lambda k: (arrs.index(k[0]), MODE_ORDER.index(k[1]) if k[1] in MODE_ORDER else len(MODE_ORDER)))
    row_h = max(2.8, 0.28 * len(keys) + 1.2)  # [in]: a map row per arrangement and mode
    height = row_h * len(dists) + 1.1  # and strips for the title (two lines) and the legend
    fig, axes = plt.subplots(len(dists), 2, figsize=(11, height), squeeze=False,
                             gridspec_kw={"width_ratios": [1.15, 1]})
    out = {}
    for row, dist in zip(axes, dists):
        part = table[table["disturbance"] == dist]
        label, factor = DISTURBANCE_AXES[dist]
        name = DISTURBANCE_NAMES.get(dist, dist)
        levels = sorted(set(part["level"]), reverse=dist in SEVERE_DOWNWARD)  # more severe to the right
        rate = np.full((len(keys), len(levels)), np.nan)
        out[dist] = {}
        for (arr, mode), g in part.groupby(["arrangement", "mode"], sort=False):
            g = g.sort_values("level")
            i = keys.index((arr, mode))
            for lv, dr, n in zip(g["level"], g["drop_rate"], g["runs"]):
                j = levels.index(lv)
                rate[i, j] = dr
                k = int(round(dr * n))
                row[0].text(j, i, f"{k}/{n}", ha="center", va="center", fontsize=6.5,
                            color="white" if dr > 0.6 else "black")
            row[1].plot(factor * g["level"], g["error_mean_mm"], color=colours[arr], linestyle=styles.get(mode, "-"),
                        marker="o", ms=3, label=f"{arr} {mode}")
            out[dist][(arr, mode)] = list(zip(g["level"], g["drop_rate"], g["error_mean_mm"]))
        row[0].imshow(np.ma.masked_invalid(rate), cmap="Reds", vmin=0, vmax=1, aspect="auto")
        row[0].set_xticks(range(len(levels)), [f"{factor * lv:g}" for lv in levels], fontsize=8)
        row[0].set_yticks(range(len(keys)), [f"{a} {m}" for a, m in keys], fontsize=8)
        row[0].set_xlabel(label)
        row[0].set_title(f"{name}: runs that dropped an object (dropped/runs)", fontsize=10)
        row[1].set_xlabel(label)
        row[1].grid(alpha=0.3)
        if dist in SEVERE_DOWNWARD:
            row[1].invert_xaxis()
        row[1].set_ylabel("object error [mm]\n(mean of the runs that kept all)")
        row[1].set_yscale("log")
        row[1].set_title(f"{name}: object error", fontsize=10)
    legend = {}
    for ax in axes[:, 1]:  # every line, in the order of the keys, whichever rows it is in
        legend.update(zip(*reversed(ax.get_legend_handles_labels())))
    labels = [f"{a} {m}" for a, m in keys if f"{a} {m}" in legend]
    fig.legend([legend[lb] for lb in labels], labels, loc="upper right", ncol=min(5, len(labels)), fontsize=8,
               frameon=False, bbox_to_anchor=(1.0, 1 - 0.62 / height))
    if title:
        import textwrap

        fig.suptitle(textwrap.fill(title, 125), fontsize=11, x=0.01, ha="left", va="top", y=1 - 0.08 / height)
    fig.tight_layout(rect=(0, 0, 1, 1 - 1.02 / height))
    fig.savefig(path, dpi=110, format="png")
    plt.close(fig)
    return out
