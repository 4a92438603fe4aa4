"""Where along a tray path the tracking error is (analysis/README.md §Paths; campaign
``paths``). Rendered by analysis/render.py.

:func:`metrics` reads one run's log (``render.py --from-runs`` adds its columns to
results/paths.csv): for an ``ee_path`` task, the tracking error (the tray's distance from node 0
of each update's reference, at every control step) split into the first 2 s (the speed ramp and
what follows it) and the rest of the path, and the tray's lowest and highest excursion from its
start height [mm]. :func:`circles` and :func:`square` make the section's tables from the results.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from upright_cli.log import read_run
from upright_cli.sim.summary import SimSummary


def metrics(path: Path, start_s: float = 2.0) -> dict:
    """The per-run columns of a run along a tray path (empty for any other run)."""
    run = read_run(path, topics=("/task/reference", "/ee/pose"))
    s = SimSummary.from_dict(run.summary)
    if s.task is None:
        return {}
    pose = run.frame("/ee/pose")
    z = 1e3 * (pose["r_z"].to_numpy() - pose["r_z"].to_numpy()[0])
    out = {"tray_z_min_mm": float(z.min()), "tray_z_max_mm": float(z.max())}
    if s.task["kind"] != "ee_path":
        return out
    ref = run.frame("/task/reference")
    t = ref["t"].to_numpy()
    r_d = np.stack(ref["r_d"].map(lambda a: np.asarray(a)[0]).to_numpy())
    at = pose.assign(t=pose["t"].round(6)).drop_duplicates("t").set_index("t")  # both logged at the control step
    r = at.loc[np.round(t, 6), ["r_x", "r_y", "r_z"]].to_numpy()
    on = t <= s.task["path_end_s"]
    e = 1e3 * np.linalg.norm(r - r_d, axis=1)
    first, rest = on & (t < start_s), on & (t >= start_s)
    return out | {"track_first_p95_mm": float(np.percentile(e[first], 95)),
                  "track_after_p95_mm": float(np.percentile(e[rest], 95)), "track_after_max_mm": float(e[rest].max())}


def _cells(df, col: str, fmt: str) -> str:
    return " / ".join(format(v, fmt) for v in df[col])


def circles(runs) -> str:
    """Per arrangement and mode, the circle runs at their three speeds (slowest first)."""
    from upright_cli.report import ARRANGEMENT_ORDER, MODE_ORDER, ordered

    d = runs[runs.task_kind == "ee_path"].sort_values("path_speed_mps")
    lines = ["| run | speed [m/s] | p95, first 2 s [mm] | p95 after [mm] | max after [mm] | tray height min / max [mm] "
             "| object error [mm] |", "|---|---|---|---|---|---|---|"]
    for a in ordered(d.arrangement, ARRANGEMENT_ORDER):
        for m in ordered(d["mode"], MODE_ORDER):
            g = d[(d.arrangement == a) & (d["mode"] == m)]
            if g.empty:
                continue
            z = f"{g.tray_z_min_mm.max():.0f}…{g.tray_z_min_mm.min():.0f} / +{g.tray_z_max_mm.min():.0f}…+{g.tray_z_max_mm.max():.0f}"
            err = " / ".join(f"{e:.3f}" + (" (dropped)" if dr else "") for e, dr in zip(g.error_max_mm, g.dropped))
            lines.append(f"| {a} {m} | {_cells(g, 'path_speed_mps', '.2f')} | {_cells(g, 'track_first_p95_mm', '.1f')} | "
                         f"{_cells(g, 'track_after_p95_mm', '.1f')} | {_cells(g, 'track_after_max_mm', '.1f')} | {z} | "
                         f"{err} |")
    lines.append(f"\n{int(d.dropped.sum())} of {len(d)} circle runs dropped an object; "
                 f"{int(d.failed_updates.sum())} updates failed; mean compute per update "
                 f"{d.compute_mean_ms.min():.1f}–{d.compute_mean_ms.max():.1f} ms (one worker).")
    return "\n".join(lines)


def square(runs) -> str:
    """The waypoint runs: waypoints reached, time to complete, object error, the tray's p95
    distance from the straight segment it is on (the task's tracking error), tray height span."""
    d = runs[runs.task_kind == "waypoints"]
    lines = ["| run | waypoints reached | complete at [s] | object error [mm] | distance from the segment, p95 [mm] "
             "| tray height min / max [mm] |", "|---|---|---|---|---|---|"]
    for r in d.sort_values(["arrangement", "mode"]).itertuples():
        lines.append(f"| {r.arrangement} {r.mode} | {int(r.waypoints_reached)} of {int(r.waypoints)} | "
                     f"{r.time_to_complete_s:.1f} | {r.error_max_mm:.3f}{' (dropped)' if r.dropped else ''} | "
                     f"{r.tracking_p95_mm:.0f} | {r.tray_z_min_mm:.0f} / +{r.tray_z_max_mm:.0f} |")
    return "\n".join(lines)
