"""The policy update timed (analysis/README.md §Compute): ``upright bench`` per controller
configuration, three rounds, into ``analysis/results/bench.json``; :func:`table`,
:func:`compare_table` and :func:`growth` (Claim 3) are the README's tables of it, rendered by
analysis/render.py.

    python analysis/tools/bench.py [--rounds 3] [--out analysis/results/bench.json]

Run it on an idle machine (nothing else running): it records the load average before and after,
and the tables say it. Each round runs every configuration once, in turn, so a disturbance of
the host falls on one round of each rather than on every round of one; the tables take each
case's best of the rounds by median.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parents[1]
RESULTS = HERE / "results" / "bench.json"
CASES = ["-a", "bottle", "-a", "arch", "-a", "cups", "-c", "full", "-c", "robust"]
#: The configurations of the first table: name -> controller file (None: the shipped default),
#: relative to analysis/.
CONFIGS = {"default": None, "forces": "bench/forces.yaml", "exact": "slack/exact.yaml",
           "authors": "slack/authors.yaml", "off": "guards/off.yaml"}
#: The second table: the default against the paper's formulation (contact-force variables on piqp)
#: on the same updates, in the same run (``upright bench --compare``).
COMPARE = ["--compare", "piqp", "--compare-balancing", "forces"]
#: The paper's slowest policy update in its projectile experiment (§V-C: at most 20 ms, on an
#: 8-core laptop with generated C++) [ms].
PAPER_MAX_UPDATE_MS = 20.0


def _bench(args: list[str]) -> list[dict]:
    out = subprocess.run(["upright", "bench", *CASES, *args, "--json"], capture_output=True, text=True, check=True)
    return json.loads(out.stdout)


def run(rounds: int, path: Path) -> None:
    record = {"started": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()), "cpus": os.cpu_count(),
              "load_before": list(os.getloadavg()), "configs": CONFIGS, "compare": COMPARE, "rounds": []}
    for i in range(rounds):
        entry = {}
        for name, cfg in CONFIGS.items():
            print(f"round {i + 1}: {name}", file=sys.stderr, flush=True)
            entry[name] = _bench(["--config", str(HERE / cfg)] if cfg else [])
        print(f"round {i + 1}: compare", file=sys.stderr, flush=True)
        entry["compare"] = _bench(COMPARE)
        record["rounds"].append(entry)
    record["load_after"] = list(os.getloadavg())
    path.write_text(json.dumps(record, indent=1) + "\n", encoding="utf-8")


def _best(record: dict, name: str) -> dict:
    """Per case (arrangement, constraints), the round whose median total is least."""
    best: dict = {}
    for entry in record["rounds"]:
        for case in entry[name]:
            key = (case["arrangement"], case["constraints"])
            if key not in best or case["total_ms"]["median"] < best[key]["total_ms"]["median"]:
                best[key] = case
    return best


def _setting(record: dict) -> str:
    n = len(record["rounds"])
    return (f"{record['started']}, best of {n} rounds by median, {record['cpus']} cores; load average "
            f"{record['load_before'][0]:.2f} before and {record['load_after'][0]:.2f} after (the bench itself)")


def table(record: dict) -> str:
    """Median (p95 / max) of the whole update [ms] per case and configuration."""
    best = {name: _best(record, name) for name in record["configs"]}
    keys = list(best["default"])
    lines = ["| case | " + " | ".join(record["configs"]) + " |", "|---|" + "---|" * len(record["configs"])]
    for key in keys:
        cells = []
        for name in record["configs"]:
            c = best[name].get(key)
            t = c["total_ms"] if c else None
            cells.append("—" if t is None else f"{t['median']:.2f} ({t['p95']:.2f} / {t['max']:.2f})")
        lines.append(f"| {key[0]} {key[1]} | " + " | ".join(cells) + " |")
    fails = sum(c["failures"] for e in record["rounds"] for name in record["configs"] for c in e[name])
    falls = sum(c["fallbacks"] for e in record["rounds"] for name in record["configs"] for c in e[name])
    worst = max(best["default"].items(), key=lambda kv: kv[1]["total_ms"]["max"])
    slowest = worst[1]["total_ms"]["max"]
    lines.append(f"\nThe default's slowest update in its best rounds: {slowest:.2f} ms ({worst[0][0]} {worst[0][1]}), "
                 f"{'inside' if slowest <= PAPER_MAX_UPDATE_MS else 'beyond'} the paper's {PAPER_MAX_UPDATE_MS:g} ms.")
    lines.append(f"\n({_setting(record)}; {fails} failed updates and {falls} fallbacks in all rounds; solvers: "
                 + ", ".join(f"{n} {'/'.join(sorted({c['solver'] for c in best[n].values()}))}" for n in record["configs"])
                 + ".)")
    return "\n".join(lines)


def compare_table(record: dict) -> str:
    """The default against the paper's formulation on piqp, in the same runs: each round's ratio
    of medians, and the best round's medians and stages."""
    ratios: dict = {}
    for entry in record["rounds"]:
        for case in entry["compare"]:
            key = (case["arrangement"], case["constraints"])
            ratios.setdefault(key, []).append(case["compare"]["ratio"])  # as the bench printed it
    best = _best(record, "compare")
    lines = ["| case | ours: solver, median [ms] (linearise / assemble / solve) | paper's formulation on piqp, median [ms] "
             "| ratio, each round | p95 / median (ours) |", "|---|---|---|---|---|"]
    for key, c in best.items():
        o = c["compare"]
        lines.append(f"| {key[0]} {key[1]} | {c['solver']} {c['total_ms']['median']:.2f} "
                     f"({c['linearise_ms']['median']:.2f} / {c['assemble_ms']['median']:.2f} / {c['solve_ms']['median']:.2f}) | "
                     f"{o['total_ms']['median']:.2f} | {', '.join(f'{r:.2f}' for r in ratios[key])} | "
                     f"{c['total_ms']['p95'] / c['total_ms']['median']:.2f} |")
    lines.append(f"\n({_setting(record)}.)")
    return "\n".join(lines)


def growth(record: dict) -> str:
    """Claim 3 in the bench: the median update from the bottle to the cups (with the contact
    points each has, as the record states them), full and robust, in the paper's formulation and
    in the default."""
    parts = []
    for name in ("forces", "default"):
        best = _best(record, name)
        solvers = "/".join(sorted({c["solver"] for c in best.values()}))
        label = ("in the paper's formulation, contact forces as variables (`bench/forces.yaml`)" if name == "forces"
                 else f"in the default (forces eliminated, {solvers})")
        cells = []
        for mode in ("full", "robust"):
            b, c = best[("bottle", mode)]["total_ms"]["median"], best[("cups", mode)]["total_ms"]["median"]
            cells.append(f"{mode} × {c / b:.1f} ({b:.1f} → {c:.1f} ms)")
        parts.append(f"{label}: " + ", ".join(cells))
        if name == "forces":
            arch = best[("arch", "full")]["total_ms"]["median"], best[("arch", "robust")]["total_ms"]["median"]
            parts[-1] += f"; the arch full {arch[0]:.1f} against robust {arch[1]:.1f} ms"
    points = {a: best[(a, "full")]["contact_points"] for a in ("bottle", "cups")}
    return (f"From bottle ({points['bottle']} contact points) to cups ({points['cups']}), "
            "`upright bench` gives " + "; ".join(parts) + f" ({_setting(record)}).")


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--out", type=Path, default=RESULTS)
    a = ap.parse_args()
    run(a.rounds, a.out)
