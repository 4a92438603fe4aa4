"""How hard did each projectile run dodge, and did the bottle start to tip? Per run folder:
the largest tray tilt [deg], the largest bottle tilt relative to the tray [deg] during the
first 2 s (the dodge) and the time of the first drop, if any.

    python analysis/tools/dodges.py runs/projectile_nodes runs/projectile_path ...
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from upright_cli.log import read_run


def scan(folder: str) -> list[dict]:
    out = []
    for path in sorted(Path(folder).glob("*.mcap")):
        run = read_run(path, topics=("/ee/pose", "/objects/pose"))
        if run.summary is None:
            continue
        ee, ob = run.frame("/ee/pose"), run.frame("/objects/pose")
        name = run.summary["max_error_m"] and next(iter(run.summary["max_error_m"]))
        b = ob[ob.frame == name]
        n = min(len(ee), len(b), 200)  # the first 2 s at 100 Hz
        C_we = Rotation.from_quat(ee[["q_x", "q_y", "q_z", "q_w"]].to_numpy(float)[:n]).as_matrix()
        C_wb = Rotation.from_quat(b[["q_x", "q_y", "q_z", "q_w"]].to_numpy(float)[:n]).as_matrix()
        tray = np.degrees(np.arccos(np.clip(C_we[:, 2, 2], -1, 1)))
        C_eb = np.einsum("nij,nik->njk", C_we, C_wb)  # the object's orientation in the tray frame
        rel = np.degrees(np.arccos(np.clip(C_eb[:, 2, 2], -1, 1)))
        dropped = run.summary.get("dropped_at") or {}
        out.append({"run": path.stem, "tray_tilt_max_deg": float(tray.max()), "object_tilt_max_deg": float(rel.max()),
                    "dropped_at_s": min(dropped.values()) if dropped else None})
    return out


if __name__ == "__main__":
    print("| runs | tray tilt, max over runs [deg] (median) | object tilt on the tray in the first 2 s, max [deg] (median) "
          "| runs with object tilt > 1° | drops (time after launch [s]) |")
    print("|---|---|---|---|---|")
    for f in sys.argv[1:]:
        rows = scan(f)
        tt = np.array([r["tray_tilt_max_deg"] for r in rows])
        ot = np.array([r["object_tilt_max_deg"] for r in rows])
        drops = sorted(r["dropped_at_s"] for r in rows if r["dropped_at_s"] is not None)
        print(f"| {f} | {tt.max():.1f} ({np.median(tt):.1f}) | {ot.max():.2f} ({np.median(ot):.2f}) | {(ot > 1).sum()} of "
              f"{len(rows)} | {len(drops)} ({', '.join(f'{d:.1f}' for d in drops)}) |")
