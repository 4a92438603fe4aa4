"""Where along a tray path the tracking error is (analysis/README.md §Paths).

    python analysis/tools/paths.py runs/paths

For every run of an ``ee_path`` task under the folder: the tracking error (the tray's distance
from node 0 of each update's reference, at every control step) split into the first 2 s (the
speed ramp and what follows it) and the rest of the path, and the tray's largest vertical
excursion from its start height [mm]. Prints a Markdown table.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from upright_cli.log import read_run
from upright_cli.sim.summary import SimSummary


def split(path: Path, start_s: float = 2.0) -> dict | None:
    run = read_run(path, topics=("/task/reference", "/ee/pose"))
    s = SimSummary.from_dict(run.summary)
    if s.task is None or s.task["kind"] != "ee_path":
        return None
    ref = run.frame("/task/reference")
    pose = run.frame("/ee/pose")
    t = ref["t"].to_numpy()
    r_d = np.stack(ref["r_d"].map(lambda a: np.asarray(a)[0]).to_numpy())
    at = pose.assign(t=pose["t"].round(6)).drop_duplicates("t").set_index("t")  # both logged at the control step
    r = at.loc[np.round(t, 6), ["r_x", "r_y", "r_z"]].to_numpy()
    on = t <= s.task["path_end_s"]
    e = 1e3 * np.linalg.norm(r - r_d, axis=1)
    first, rest = on & (t < start_s), on & (t >= start_s)
    z = 1e3 * (pose["r_z"].to_numpy() - pose["r_z"].to_numpy()[0])
    return {"run": path.stem, "speed": s.task["path_speed_mps"], "first_p95": np.percentile(e[first], 95),
            "rest_p95": np.percentile(e[rest], 95), "rest_max": e[rest].max(), "z_min": z.min(), "z_max": z.max(),
            "error_mm": 1e3 * max(s.max_error_m.values())}


def main(folder: str) -> None:
    rows = [r for p in sorted(Path(folder).glob("*.mcap")) if (r := split(p)) is not None]
    print("| run | speed [m/s] | tracking p95, first 2 s [mm] | p95 after [mm] | max after [mm] | tray z min / max [mm] | object error [mm] |")
    print("|---|---|---|---|---|---|---|")
    for r in sorted(rows, key=lambda r: (r["run"].split("-")[0], r["speed"])):
        print(f"| {r['run']} | {r['speed']:.2f} | {r['first_p95']:.1f} | {r['rest_p95']:.1f} | {r['rest_max']:.1f} | "
              f"{r['z_min']:.0f} / {r['z_max']:.0f} | {r['error_mm']:.3f} |")


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else "runs/paths")
