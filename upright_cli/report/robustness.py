"""Disturbance sweeps: the runs of each, the drop rate and error per level, and their figure."""

from __future__ import annotations

import math
from pathlib import Path

from .rows import DISTURBANCES
from .tables import ARRANGEMENT_ORDER, MODE_ORDER, _ordered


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


def plot_robustness(table, path: Path) -> dict:
    """One row per disturbance: drop rate (left) and object error of the runs that kept their
    objects (right, log scale) against the level; a colour per arrangement, a line style per
    mode. Returns {disturbance: {(arrangement, mode): [(level, drop rate, error)]}}."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    dists = list(dict.fromkeys(table["disturbance"]))
    arrs = _ordered(table["arrangement"], ARRANGEMENT_ORDER)
    colours = dict(zip(arrs, plt.rcParams["axes.prop_cycle"].by_key()["color"] * 3))
    styles = {"full": "-", "robust": "--", "aligned": ":", "none": "-.", "upward": (0, (1, 1))}
    height = 2.8 * len(dists) + 0.5  # [in]: the rows and a strip for the legend
    fig, axes = plt.subplots(len(dists), 2, figsize=(10, height), squeeze=False)
    out = {}
    keys = sorted(set(zip(table["arrangement"], table["mode"])),
                  key=lambda k: (arrs.index(k[0]), MODE_ORDER.index(k[1]) if k[1] in MODE_ORDER else len(MODE_ORDER)))
    spread = 1.2 * (len(keys) - 1) / 2  # [percentage points] the outermost lines' lift
    for row, dist in zip(axes, dists):
        part = table[table["disturbance"] == dist]
        label, factor = DISTURBANCE_AXES[dist]
        out[dist] = {}
        for (arr, mode), g in part.groupby(["arrangement", "mode"], sort=False):
            g = g.sort_values("level")
            kw = dict(color=colours[arr], linestyle=styles.get(mode, "-"), marker="o", ms=3, label=f"{arr} {mode}")
            # lines at the same drop rate would hide each other: each is lifted by its own
            # fraction of a percentage point
            lift = 1.2 * keys.index((arr, mode)) - spread
            row[0].plot(factor * g["level"], 100 * g["drop_rate"] + lift, **kw)
            row[1].plot(factor * g["level"], g["error_mean_mm"], **kw)
            out[dist][(arr, mode)] = list(zip(g["level"], g["drop_rate"], g["error_mean_mm"]))
        for ax in row:
            ax.set_xlabel(label)
            ax.grid(alpha=0.3)
        if dist == "mu_scale":  # less friction to the right
            for ax in row:
                ax.invert_xaxis()
        row[0].set_ylabel(f"runs that dropped [%]\n(lines offset ±{spread:.1f} to stay apart)")
        row[0].set_ylim(-5, 105)
        row[1].set_ylabel("object error [mm]\n(runs that kept all)")
        row[1].set_yscale("log")
        row[0].set_title(f"{dist}: drop rate", fontsize=10)
        row[1].set_title(f"{dist}: object error", fontsize=10)
    legend = {}
    for ax in axes[:, 0]:  # every line, in the order of the keys, whichever rows it is in
        legend.update(zip(*reversed(ax.get_legend_handles_labels())))
    labels = [f"{a} {m}" for a, m in keys if f"{a} {m}" in legend]
    fig.legend([legend[lb] for lb in labels], labels, loc="upper center", ncol=min(5, len(labels)), fontsize=8,
               frameon=False)
    fig.tight_layout(rect=(0, 0, 1, 1 - 0.6 / height))
    fig.savefig(path, dpi=110, format="png")
    plt.close(fig)
    return out
