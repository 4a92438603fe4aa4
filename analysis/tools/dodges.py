"""How hard did each projectile run dodge, and did the object start to tip?

:func:`metrics` is the projectile campaigns' extractor (analysis/render.py ``EXTRACTORS``): per
run, the largest tray tilt [deg] and the largest tilt of the (first) object relative to the
tray [deg] during the first 2 s, the dodge. :func:`table` is the README's table of them, per
formulation, from the results.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from upright_cli.log import read_run

#: The dodge: the first 2 s of a throw run [s].
DODGE_S = 2.0
#: An object tilted more than this on the tray during the dodge has started to tip [deg].
TIPPING_DEG = 1.0


def metrics(path: Path) -> dict:
    """``tray_tilt_max_deg``: the tray's largest tilt from level over the run's first 2 s;
    ``object_tilt_max_deg``: the largest angle between the first object's axis and the tray's
    normal over those 2 s (empty for a run without a summary)."""
    from scipy.spatial.transform import Rotation

    run = read_run(path, topics=("/ee/pose", "/objects/pose"))
    if run.summary is None:
        return {}
    ee, ob = run.frame("/ee/pose"), run.frame("/objects/pose")
    name = next(iter(run.summary["max_error_m"]))
    ee, b = ee[ee.t <= DODGE_S], ob[(ob.frame == name) & (ob.t <= DODGE_S)]
    n = min(len(ee), len(b))  # both logged at each control step
    C_we = Rotation.from_quat(ee[["q_x", "q_y", "q_z", "q_w"]].to_numpy(float)[:n]).as_matrix()
    C_wb = Rotation.from_quat(b[["q_x", "q_y", "q_z", "q_w"]].to_numpy(float)[:n]).as_matrix()
    tray = np.degrees(np.arccos(np.clip(C_we[:, 2, 2], -1, 1)))
    C_eb = np.einsum("nij,nik->njk", C_we, C_wb)  # the object's orientation in the tray frame
    rel = np.degrees(np.arccos(np.clip(C_eb[:, 2, 2], -1, 1)))
    return {"tray_tilt_max_deg": float(tray.max()), "object_tilt_max_deg": float(rel.max())}


def table(frames: dict) -> str:
    """Per formulation (``frames``: its campaign's runs by variant name): the largest tray tilt
    (median over the runs), the runs whose object tipped more than :data:`TIPPING_DEG` on the
    tray during the dodge, and the drops with their times after launch [s]."""
    lines = [f"| variant | largest tray tilt (median over runs) | object tilted > {TIPPING_DEG:g}° on the tray during the "
             "dodge | drops, seconds after launch |", "|---|---|---|---|"]
    for v, df in frames.items():
        drops = sorted(df.loc[df.dropped.astype(bool), "first_drop_s"])
        lines.append(f"| {v} | {df.tray_tilt_max_deg.max():.1f}° ({df.tray_tilt_max_deg.median():.1f}°) | "
                     f"{int((df.object_tilt_max_deg > TIPPING_DEG).sum())} of {len(df)} | "
                     f"{len(drops)}" + (f" ({', '.join(f'{d:.1f}' for d in drops)})" if drops else "") + " |")
    return "\n".join(lines)
