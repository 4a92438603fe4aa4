"""Did the ground and self-collision rows ever matter? :func:`metrics` is the extractor of the
campaigns that show it (analysis/render.py ``EXTRACTORS``): per run, the lowest tray height [m]
and the smallest clearance between the objects' sphere and the forearm, shoulder and base
spheres [m] over the run: the controller's ground and self-collision rows evaluated at the logged
states.
:func:`table` is the README's table of them (analysis/README.md §The ground and self-collision
rows)."""

from __future__ import annotations

from functools import lru_cache
from pathlib import Path

import numpy as np
import pandas as pd
from pairs import same_runs

from upright_cli.report import goal_label

#: An overlap of the spheres the table counts [m]: shallower is the soft row's slack at work.
OVERLAP_M = 1e-3


@lru_cache(maxsize=1)
def _model():
    from upright_cli.mpc.constraints.collision import SelfCollision, TrayAboveGround
    from upright_cli.robot import shared_robot

    robot = shared_robot()
    # the controller's own constraint blocks, evaluated at the logged states: the ground row
    # with a bound of 0 is the tray's height itself
    return robot, SelfCollision.of(robot), TrayAboveGround(0.0)


def metrics(path: Path) -> dict:
    """``tray_height_min_m``: the tray's lowest height over the run; ``self_clearance_min_m``:
    the smallest objects-sphere clearance to the arm and base spheres (negative: overlap),
    ``self_clearance_sphere`` the sphere it was to (empty for a run without a summary)."""
    from upright_cli.log import read_run
    from upright_cli.mpc.constraints.base import Point

    robot, self_collision, height = _model()
    run = read_run(path, topics=("/robot/state",))
    if run.summary is None:
        return {}
    state = run.frame("/robot/state")
    q, v, a = (state[[f"{c}_{i}" for i in range(robot.nq)]].to_numpy(float) for c in "qva")
    ee = robot.ee_kinematics(q, v, a, derivatives=False, spheres=True)
    p = Point(np.hstack([q, v, a]), None, None, None, ee, robot, 0.0, state.t.to_numpy(float))
    d = self_collision.value(p)  # (steps, pairs) [m]
    partner = robot.self_collision[int(np.argmin(d.min(axis=0)))][1]
    return {"tray_height_min_m": float(height.value(p).min()), "self_clearance_min_m": float(d.min()),
            "self_clearance_sphere": partner}


def table(frames: dict[str, pd.DataFrame]) -> str:
    """Per campaign (``frames``: its runs by label): the lowest tray height, the smallest
    clearance (and to which sphere), the runs that dropped an object."""
    from upright_cli.mpc.config import ControllerConfig

    bound = ControllerConfig.model_fields["min_tray_height"].default  # the shipped row's bound [m]
    lines = [f"| runs | lowest tray height [m] | runs with the tray below {bound:g} m | smallest objects-to-arm/base "
             f"clearance [m] | runs with the spheres overlapping by more than {1e3 * OVERLAP_M:g} mm | object dropped |",
             "|---|---|---|---|---|---|"]
    for label, df in frames.items():
        worst = df.loc[df.self_clearance_min_m.idxmin()]
        lines.append(f"| {label}, {len(df)} runs | {df.tray_height_min_m.min():.3f} | "
                     f"{int((df.tray_height_min_m < bound).sum())} | {worst.self_clearance_min_m:.3f} "
                     f"({worst.self_clearance_sphere}) | {int((df.self_clearance_min_m < -OVERLAP_M).sum())} | "
                     f"{int(df.dropped.astype(bool).sum())} of {len(df)} |")
    return "\n".join(lines)


def paired(on: pd.DataFrame, off: pd.DataFrame, label: str) -> str:
    """The same runs with the rows on and off (``pairs.SAME_RUN``):
    drops (with the first drop's time), and among the runs kept both ways the one whose object
    error moved most (its two errors [mm])."""
    p = same_runs(on, off, ("_on", "_off"))
    dropped = p.dropped_on.astype(bool) | p.dropped_off.astype(bool)
    text = (f"{label}, the same {len(p)} runs with the rows on and off: {int(p.dropped_on.astype(bool).sum())} and "
            f"{int(p.dropped_off.astype(bool).sum())} dropped an object"
            + "".join(f" ({r.arrangement} {r['mode']}, rows off, at {r.first_drop_s_off:.2f} s)"
                      for _, r in p[p.dropped_off.astype(bool) & ~p.dropped_on.astype(bool)].iterrows()))
    kept = p[~dropped]
    if kept.empty:
        return text + "."
    change = (kept.error_max_mm_off / kept.error_max_mm_on).map(lambda r: max(r, 1 / r))
    w = kept.loc[change.idxmax()]
    return (text + f"; of the runs kept both ways the object error moved most in {w.arrangement} {w['mode']} toward "
            f"{goal_label(w.goal)}{', ' + w.scenario if w.scenario else ''}: {w.error_max_mm_on:.2f} mm on, "
            f"{w.error_max_mm_off:.2f} mm off.")
