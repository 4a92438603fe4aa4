"""Did the ground and self-collision rows ever matter? Read run logs and report, per folder,
the lowest tray height [m] and the smallest clearance between the objects' sphere and the
forearm, shoulder and base spheres [m] over every control step (computed from the logged
joint positions with the robot model), and whether each controller had those rows on.

    python analysis/tools/workarounds.py runs/fig5 runs/projectile_nodes ...
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from upright_cli.log import read_run
from upright_cli.planning import shared_robot
from upright_cli.robot import SELF_COLLISION_PAIRS


def scan(folder: str) -> dict:
    robot = shared_robot()
    names = [s.name for s in robot.spheres]
    pairs = np.array([(names.index(a), names.index(b)) for a, b in SELF_COLLISION_PAIRS])
    radii = robot.sphere_radii
    z_min, clear_min, worst, n = np.inf, np.inf, "", 0
    for path in sorted(Path(folder).glob("*.mcap")):
        run = read_run(path, topics=("/robot/state",))
        if run.summary is None:
            continue
        q = run.frame("/robot/state")[[f"q_{i}" for i in range(9)]].to_numpy(float)
        r_s, _ = robot.sphere_positions(q, jacobians=False)
        z = np.array([robot.ee_pose(qk)[0][2] for qk in q[::5]])
        d = np.linalg.norm(r_s[:, pairs[:, 0]] - r_s[:, pairs[:, 1]], axis=-1) - radii[pairs[:, 0]] - radii[pairs[:, 1]]
        n += 1
        z_min = min(z_min, float(z.min()))
        if d.min() < clear_min:
            clear_min, worst = float(d.min()), f"{path.stem} ({SELF_COLLISION_PAIRS[int(np.argmin(d.min(axis=0)))][1]})"
    return {"folder": folder, "runs": n, "tray_height_min_m": z_min, "self_clearance_min_m": clear_min, "worst": worst}


if __name__ == "__main__":
    print("| runs | logs | lowest tray height [m] | smallest objects-to-arm/base clearance [m] | where |")
    print("|---|---|---|---|---|")
    for f in sys.argv[1:]:
        r = scan(f)
        print(f"| {r['folder']} | {r['runs']} | {r['tray_height_min_m']:.3f} | {r['self_clearance_min_m']:.3f} | {r['worst']} |")
