"""analysis/tools: the functions analysis/render.py makes the write-up's blocks with, on frames
shaped as their campaign files make them (a synthetic frame for a campaign's shape, the
committed results where a table exists)."""

import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

ANALYSIS = Path(__file__).resolve().parents[1] / "analysis"
sys.path.insert(0, str(ANALYSIS / "tools"))
sys.path.insert(0, str(ANALYSIS))
import render  # noqa: E402  (analysis/render.py: its patterns, not a second copy of them)


def _runs(**columns) -> pd.DataFrame:
    """A results frame: the columns the tables read, defaults for those not given."""
    n = len(next(iter(columns.values())))
    base = {"arrangement": ["bottle"] * n, "mode": ["robust"] * n, "goal": ["-2,1,0"] * n, "dropped": [False] * n,
            "error_max_mm": [0.05] * n, "goal_distance_m": [0.001] * n, "failed_updates": [0] * n,
            "compute_mean_ms": [3.0] * n, "duration_s": [10.0] * n, "latency": ["none"] * n,
            "tracking_lag": [math.nan] * n, "disturbance": [""] * n, "level": [math.nan] * n}
    return pd.DataFrame(base | columns)


def test_the_lagged_latency_table_has_a_column_per_lag_and_names_a_drop_by_its_lag():
    """latency_compensated_lag.yaml: every run at latency 0.1 s, the lag swept (the rows call
    that "several" disturbances, so the lag's own column is what the table reads)."""
    import latency

    lags = [math.nan, 0.02, 0.05, 0.1]
    df = _runs(latency=[0.1] * 4, tracking_lag=lags, disturbance=["latency"] + ["several"] * 3,
               dropped=[False, False, False, True], goal_distance_m=[0.0, 0.004, 0.012, 0.5])
    md = latency.lagged(df)
    header, rule, row = md.split("\n")[:3]
    assert header == "| arrangement | mode | no lag | lag 20 ms | lag 50 ms | lag 100 ms |"
    assert rule.count("---") == 6 and row.endswith("| dropped |")
    assert "12 mm from the goal" in row
    assert "1 of 4 runs dropped (bottle robust at a 100 ms lag)" in md
    assert "largest final distance to the goal 12 mm" in md  # the dropped run's 0.5 m is not a distance kept


def test_the_robustness_table_writes_levels_in_the_figure_s_units():
    """CoM errors are swept in metres and shown in mm, in the table and the failed-update note."""
    import robustness

    df = _runs(arrangement=["bottle"] * 3, mode=["full"] * 3, disturbance=["", "com_error", "com_error"],
               level=[math.nan, 0.005, 0.02], dropped=[False, False, True], failed_updates=[0, 0, 3],
               config=["default"] * 3, scenario=[""] * 3, vibration_measured=[math.nan] * 3)
    md = robustness.table(df)
    assert "| CoM error [± mm] | bottle | 20 (1/1) |" in md
    assert "at CoM error [± mm] = 20; 1 of those runs dropped" in md


def test_claim1_is_decided_by_its_stated_rate():
    """Goals 1 and 3 must drop at least 90 % of none/upward runs and goal 2 under 90 %: one run
    moved across the line changes the verdict."""
    import fig5

    runs = render.Results(ANALYSIS)["fig5"]  # read as render.py reads it
    weak = runs["mode"].isin(["none", "upward"])
    assert fig5.claim1(runs).startswith("**Reproduced**")
    every = runs.assign(dropped=runs.dropped | weak)  # goal 2 now drops every run too
    assert fig5.claim1(every).startswith("**Partly reproduced**")
    far = weak & (runs.goal == fig5.GOAL_ORDER[0])
    keep = runs.index[far][:7]  # 7 of goal 1's 60 kept: 88 % < 90 %
    assert fig5.claim1(runs.assign(dropped=runs.dropped & ~runs.index.isin(keep))).startswith("**Not reproduced**")
    keep = runs.index[far][:6]  # 6 kept: 90 %, still almost always
    assert fig5.claim1(runs.assign(dropped=runs.dropped & ~runs.index.isin(keep))).startswith("**Reproduced**")


def test_committed_plans_read_back_with_their_own_point_counts():
    """results/plans.csv, through write_csv(float_format) and read_csv: the bottle's plans have
    4 contact points, the cups' more, and no plan takes another's NaN columns."""
    import plans

    assert render.Results(ANALYSIS).path("plans") == plans.RESULTS
    drawn = plans.drawings(render.Results(ANALYSIS)["plans"])
    assert len(drawn) == 18
    bottle, cups = drawn[("bottle", "none", plans.GOAL_ORDER[0])], drawn[("cups", "none", plans.GOAL_ORDER[0])]
    assert bottle.normal_N.shape == (len(bottle.t), 4) and cups.normal_N.shape[1] > 4
    for d in drawn.values():
        assert np.isfinite(d.normal_N).all() and d.dt == pytest.approx(0.1)
        assert d.normal_N[0].sum() > 0  # at home the objects rest on the tray


def _render(*args):
    return subprocess.run([sys.executable, str(ANALYSIS / "render.py"), *args], capture_output=True, text=True, timeout=300)


def test_render_lists_every_figure_and_refuses_an_unknown_only():
    listed = _render("--list")
    assert listed.returncode == 0
    figures = {line.split("\t")[1] for line in listed.stdout.splitlines() if line.startswith("figure")}
    readme = (ANALYSIS / "README.md").read_text(encoding="utf-8")
    shown = {f"figures/{m['file']}" for m in render.IMAGE.finditer(readme)}
    assert shown and shown <= figures
    r = _render("--only", "no_such_block", "--root", str(ANALYSIS))
    assert r.returncode == 2 and "no_such_block" in r.stderr and len(r.stderr.strip().splitlines()) == 1


def test_render_refuses_bad_arguments_in_one_line(tmp_path):
    """A mistyped campaign, a campaign without runs, a missing analysis directory: one line
    naming it and exit 2 (not 1, which --check means as "out of date"), nothing written."""
    (tmp_path / "runs").mkdir()
    cases = [(("--from-runs", str(tmp_path / "runs"), "--campaign", "fig5_typo"), "fig5_typo"),
             (("--from-runs", str(tmp_path / "runs"), "--campaign", "fig5"), str(tmp_path / "runs" / "fig5")),
             (("--check", "--root", str(tmp_path / "nowhere")), str(tmp_path / "nowhere"))]
    before = sorted(p.name for p in (ANALYSIS / "results").iterdir())
    for args, named in cases:
        r = _render(*args)
        assert r.returncode == 2, (args, r.stderr)
        assert named in r.stderr and len(r.stderr.strip().splitlines()) == 1, r.stderr
    assert sorted(p.name for p in (ANALYSIS / "results").iterdir()) == before
    assert not (tmp_path / "nowhere").exists()


def test_the_first_drop_tables_share_one_layout():
    """The robustness block and the two-engine block name a disturbance by its figure label and
    give its levels in the figure's units: a CoM error of 0.015 m is "15" under "CoM error [± mm]",
    and less friction counts down."""
    import engines
    import robustness

    levels = [0.0, 0.005, 0.015]
    df = _runs(arrangement=["cups"] * 6, mode=["full"] * 6, disturbance=["com_error"] * 3 + ["mu_scale"] * 3,
               level=levels + [1.0, 0.6, 0.3], dropped=[False, False, True, False, False, True], seed=[0] * 6,
               realised_level=[math.nan] * 6, first_drop_s=[math.nan, math.nan, 1.0, math.nan, math.nan, 2.0],
               config=["default"] * 6, scenario=[""] * 6, vibration_measured=[math.nan] * 6)
    from upright_cli.report import robustness_table

    rows = robustness.first_drop_rows(robustness_table(df))
    assert [(r["disturbance"], r["full"]) for r in rows] == [("mu_scale", "0.3 (1/1)"), ("com_error", "15 (1/1)")]
    md = robustness.table(df)
    assert "| CoM error [± mm] | cups | 15 (1/1) |" in md
    both = pd.concat([df.assign(physics="pybullet"), df.assign(physics="mujoco", dropped=[False] * 6)])
    two = engines.drops_table(both)
    assert "| CoM error [± mm] | cups | 15 (1/1) | none up to 15 |" in two
    assert "none down to 0.3" in two
