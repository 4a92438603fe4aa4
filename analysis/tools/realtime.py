"""Real time against the synchronous loop, trial by trial, with the machine's load beside each.

    python analysis/tools/realtime.py [--trials 3] [--duration 10] [--out runs/realtime_bench] \
        [--csv analysis/realtime/trials.csv] [CELL ...]

A CELL is ``arrangement:mode`` (default: the issue's three, ``bottle:robust cups:full
arch:robust``), at goal (2, 0, -0.25). Each is run once synchronously and ``--trials`` times in
real time (`upright sim --realtime`), one run at a time, nothing else of ours running; every
real-time trial records the machine's busy and steal time over the run (``realtime.machine`` of
its summary), because on a shared virtual machine that, not the controller, moves the numbers.
Prints a Markdown table (one row per run) and writes it as CSV (``--append``: after the rows
already there), each row labelled with its set's start time.

    python analysis/tools/realtime.py --kill 3.0 [--trials 3] [CELL ...]

instead kills the controller (SIGKILL) that many seconds into each real-time run of the PyBullet
robot server, mid-motion, and prints what the server's watchdog measured: when it fired, how
long braking to rest took, how far the joints and the tray travelled meanwhile, and whether an
object dropped.
"""

from __future__ import annotations

import argparse
import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd

from upright_cli.sim import SimOptions, run_simulation

CELLS = ("bottle:robust", "cups:full", "arch:robust")
GOAL = (2.0, 0.0, -0.25)


def row(cell: str, kind: str, trial: int, s) -> dict:
    rt = s.realtime or {}
    machine = rt.get("machine") or {}
    return {"cell": cell, "run": kind, "trial": trial, "error_mm": 1e3 * max(s.max_error_m.values()),
            "dropped": ";".join(s.dropped) or "-", "goal_distance_m": s.goal_distance_m,
            "compute_mean_ms": s.compute_ms_all["mean"] if s.compute_ms_all else s.compute_ms["mean"],
            "updates": s.updates,
            "misses_pct": 100.0 * rt["deadline_misses"] / max(1, rt["updates"]) if rt else float("nan"),
            "state_age_p99_ms": rt["state_age_ms"]["p99"] if rt else float("nan"),
            "watchdog_stops": rt.get("watchdog_stops", float("nan")),
            "server_lag_max_ms": rt.get("server", {}).get("max_lag_ms", float("nan")),
            "server_niceness": rt.get("server", {}).get("niceness", float("nan")),
            "steal_pct": machine.get("steal_pct", float("nan")), "busy_pct": machine.get("busy_pct", float("nan")),
            "run_s": s.wall_s, "command_s": rt.get("command_s", float("nan"))}


def kill_trial(cell: str, at: float, out: str, seed: int) -> dict:
    """One PyBullet robot server and its controller, the controller SIGKILLed ``at`` [s] after the
    server's run began; the server's watchdog stop."""
    from upright_cli.runtime.transport import free_port

    arrangement, mode = cell.split(":")
    address = f"127.0.0.1:{free_port()}"
    py = [sys.executable, "-m", "upright_cli.cli"]
    common = ["--address", address, "--arrangement", arrangement, "--out", out]
    server = subprocess.Popen(py + ["robot-server", "--driver", "pybullet", "--duration", f"{at + 4:g}", "--json",
                                    "--seed", str(seed), *common], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                              text=True)
    control = subprocess.Popen(py + ["control", "--constraints", mode, *common], stdin=subprocess.DEVNULL,
                               stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    for line in server.stderr:  # the run begins when the controller takes over
        if "took over" in line:
            break
    else:
        raise SystemExit(f"the robot server ended before a controller took over (exit {server.wait()})")
    time.sleep(at)
    control.send_signal(signal.SIGKILL)
    control.wait(10)
    out_s, _ = server.communicate(timeout=at + 60)
    s = json.loads(out_s)
    ev = [e for e in s["events"] if e["why"] == "watchdog"]
    e = ev[-1] if ev else {}
    return {"cell": cell, "trial": seed, "killed_at_s": at, "watchdog_stops": s["watchdog_stops"],
            "fired_at_s": e.get("t", float("nan")), "braking_s": e.get("braking_s", float("nan")),
            "ended": e.get("ended", "-"), "joint_travel_max": max(e.get("joint_travel", [float("nan")])),
            "tray_travel_mm": 1e3 * e["tray_travel_m"] if e.get("tray_travel_m") is not None else float("nan"),
            "error_mm": 1e3 * max(s["driver"]["max_error_m"].values()),
            "dropped": ";".join(s["driver"]["dropped"]) or "-", "server_lag_max_ms": s.get("max_lag_ms", float("nan"))}


def markdown(df: pd.DataFrame) -> str:
    def cell(v):
        return f"{v:.3g}" if isinstance(v, float) else str(v)

    lines = ["| " + " | ".join(df.columns) + " |", "|" + "---|" * len(df.columns)]
    lines += ["| " + " | ".join(cell(v) for v in r) + " |" for r in df.itertuples(index=False)]
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("cells", nargs="*", default=list(CELLS))
    ap.add_argument("--trials", type=int, default=3)
    ap.add_argument("--duration", type=float, default=10.0)
    ap.add_argument("--out", default="runs/realtime_bench")
    ap.add_argument("--csv", default=None, help="default: analysis/realtime/trials.csv (kills.csv with --kill)")
    ap.add_argument("--kill", type=float, default=None, help="SIGKILL the controller this many seconds in")
    ap.add_argument("--append", action="store_true", help="add the rows to the CSV's instead of replacing them")
    a = ap.parse_args()
    started = time.strftime("%H:%M UTC", time.gmtime())
    rows = []
    if a.kill is not None:
        for cell in a.cells:
            for trial in range(a.trials):
                rows.append(kill_trial(cell, a.kill, a.out, trial))
                print(rows[-1], file=sys.stderr, flush=True)
        return _write(pd.DataFrame(rows), a.csv or "analysis/realtime/kills.csv", started, a.append)
    for cell in a.cells:
        arrangement, mode = cell.split(":")
        for kind, trials in (("sync", 1), ("realtime", a.trials)):
            for trial in range(trials):
                opt = SimOptions(arrangement=arrangement, mode=mode, goal=GOAL, duration=a.duration, out=a.out,
                                 realtime=kind == "realtime")
                s = run_simulation(opt)
                rows.append(row(cell, kind, trial, s))
                r = rows[-1]
                print(f"{cell} {kind} {trial}: {r['error_mm']:.2f} mm, {r['goal_distance_m']:.3f} m, "
                      f"misses {r['misses_pct']:.1f} %, age p99 {r['state_age_p99_ms']:.1f} ms, "
                      f"steal {r['steal_pct']:.0f} %", file=sys.stderr, flush=True)
    _write(pd.DataFrame(rows), a.csv or "analysis/realtime/trials.csv", started, a.append)


def _write(df: pd.DataFrame, path: str, started: str, append: bool) -> None:
    """The rows, labelled with the set's start time (UTC), to ``path`` (after its rows with
    ``append``) and as Markdown to stdout."""
    df.insert(0, "set", started)
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    if append and Path(path).exists():
        df = pd.concat([pd.read_csv(path), df])
    df.to_csv(path, index=False, float_format="%.4g")
    print(markdown(df))


if __name__ == "__main__":
    main()
