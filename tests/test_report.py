"""Campaigns and reports: a small real campaign (short runs), and hand-written logs with
chosen (and malformed) configurations and summaries."""

import copy
import math
import os
import shutil
import threading
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from click.testing import CliRunner

from upright_cli.campaign import load_campaign, run_campaign
from upright_cli.cli import main
from upright_cli.log import RunLogWriter, read_run
from upright_cli.report import NoRunsError, write_report

def test_report_rows_are_the_logs(campaign, tmp_path):
    root, f, spec, runs, _ = campaign
    d = tmp_path / "runs"
    shutil.copytree(root / "runs" / "mini", d)
    # a log cut off mid-file and a file that is not MCAP at all
    good = sorted(d.glob("*.mcap"))[0]
    data = good.read_bytes()
    (d / "cut.mcap").write_bytes(data[: len(data) // 2])
    (d / "junk.mcap").write_text("not a log")
    rep = write_report(d)
    df = rep.runs.set_index("file")
    assert sorted(df.index) == sorted(p.name for p in (root / "runs" / "mini").glob("*.mcap"))
    for p in (root / "runs" / "mini").glob("*.mcap"):
        s = read_run(p, topics=()).summary
        row = df.loc[p.name]
        assert row["error_max_mm"] == pytest.approx(1e3 * max(s["max_error_m"].values()))
        assert row["compute_mean_ms"] == pytest.approx(s["compute_ms"]["mean"])
        assert bool(row["dropped"]) == bool(s["dropped"])
        assert row["mode"] in ("robust", "none") and row["goal"] == "2,0,-0.25" and row["arrangement"] == "bottle"
    reasons = dict(rep.skipped)
    assert "no end-of-run summary" in reasons["cut.mcap"]
    assert "not a readable MCAP" in reasons["junk.mcap"]
    assert len(rep.table) == 2 and set(rep.table["runs"]) == {2}
    for key in ("csv", "fig5", "fig5_error", "fig5_compute", "html"):
        assert rep.files[key].stat().st_size > 0
    assert rep.files["fig5"].read_bytes()[:4] == b"\x89PNG"
    page = rep.files["html"].read_text()
    assert "data:image/png;base64," in page and "junk.mcap" in page and "robust" in page
    assert len(pd.read_csv(rep.files["csv"])) == 4


def test_the_summary_model_reads_back_what_the_sim_wrote(campaign):
    """One model writes and reads the summary: a real run's /run/summary read by
    SimSummary.from_dict gives back every field the simulator wrote (dropped_at, logged beside
    it, is not a summary field)."""
    from upright_cli.log import json_safe
    from upright_cli.sim.summary import SimSummary

    root, *_ = campaign
    logs = sorted((root / "runs" / "mini").glob("*.mcap"))
    assert len(logs) == 4
    for p in logs:
        written = read_run(p, topics=()).summary
        back = SimSummary.from_dict(written)
        assert json_safe(back.as_dict()) == {k: v for k, v in written.items() if k != "dropped_at"}
        assert back.updates > 0 and back.compute_ms["max"] >= back.compute_ms["mean"] > 0


def test_a_byte_flipped_log_is_skipped_as_corrupt(campaign, tmp_path):
    """A byte flipped in the middle of a real log's messages: the report skips it, saying which
    chunk is damaged, instead of counting it as a valid run (its index alone looked whole)."""
    from mcap.reader import make_reader

    root, *_ = campaign
    d = tmp_path / "runs"
    shutil.copytree(root / "runs" / "mini", d)
    victim = sorted(d.glob("*.mcap"))[0]
    with open(victim, "rb") as f:
        chunks = make_reader(f).get_summary().chunk_indexes
    chunk = chunks[len(chunks) // 2]
    data = bytearray(victim.read_bytes())
    data[chunk.chunk_start_offset + chunk.chunk_length // 2] ^= 0x01
    victim.write_bytes(bytes(data))
    rep = write_report(d)
    assert victim.name not in set(rep.runs["file"]) and len(rep.runs) == 3
    assert dict(rep.skipped)[victim.name] == f"corrupt: CRC mismatch in chunk at offset {chunk.chunk_start_offset}"


def test_report_cli(campaign):
    root, *_ = campaign
    r = CliRunner().invoke(main, ["report", str(root / "runs" / "mini")])
    assert r.exit_code == 0, r.output
    assert "robust" in r.output and "summary.csv" in r.output
    mask = os.umask(0)
    os.umask(mask)
    for f in (root / "runs" / "mini" / "report").iterdir():  # ordinary files, not mkstemp's 0600
        assert f.stat().st_mode & 0o777 == 0o666 & ~mask, f


def test_report_of_a_missing_directory():
    r = CliRunner().invoke(main, ["report", "no/such/dir"])
    assert r.exit_code == 2 and "no/such/dir" in r.output


def test_projectile_runs_get_fig7(tmp_path):
    scen = Path(__file__).resolve().parent.parent / "scenarios"
    f = tmp_path / "p.yaml"
    f.write_text(f"""
name: throws
arrangements: [bottle]
modes: [robust]
goals: [[0, 0, 0]]
scenarios: [{scen / 'throw_front.yaml'}, {scen / 'throw_side.yaml'}]
duration: 1.2
""")
    _, runs = load_campaign(f, tmp_path / "runs")
    assert [r.run_id for r in runs] == ["bottle-robust-g0_0_0-throw_front-r0", "bottle-robust-g0_0_0-throw_side-r0"]
    assert all(o.status == "done" for o in run_campaign(runs, jobs=2))
    rep = write_report(tmp_path / "runs" / "throws")
    df = rep.runs.set_index("scenario")
    for name, run in zip(("throw_front", "throw_side"), runs):
        p = read_run(run.log, topics=()).summary["scenario"]["projectiles"]["ball"]
        assert df.loc[name, "penetration_initial_mm"] == pytest.approx(1e3 * p["penetration_initial_m"])
        assert df.loc[name, "reaction_time_s"] == pytest.approx(p["reaction_time_s"])
        assert df.loc[name, "penetration_initial_mm"] > 100  # aimed at the tray
    assert rep.files["fig7"].read_bytes()[:4] == b"\x89PNG"


# ------------------------------------------------------------------------------------------------
# Reports of hand-written logs: well-formed MCAP files (the project's own writer) whose
# configuration and summary are chosen, so no simulation is needed
# ------------------------------------------------------------------------------------------------

CONFIG = {"options": {"duration": 10.0, "mu_noise": 0.05, "latency": "none", "config_path": None},
          "arrangement": "bottle", "mode": "robust", "goal_offset": [2.0, 0.0, -0.25], "solver": "daqp", "seed": 0,
          "scenario": None, "controller": {"solver": "auto"}}  # the default: auto, which chose daqp
SUMMARY = {"max_error_m": {"bottle": 2e-5}, "dropped": [], "goal_distance_m": 1e-4,
           "compute_ms": {"mean": 5.0, "p95": 6.0, "max": 9.0, "min": 4.0}, "sim_s": 10.0, "wall_s": 12.0,
           "updates": 1000, "failed_updates": 0, "interrupted": False, "scenario": None}
THROW = {"projectiles": {"ball": {"collision_after_launch_s": 0.68, "first_seen_s": 0.07, "reaction_time_s": 0.61,
                                  "penetration_initial_m": 0.27, "penetration_actual_m": 0.01,
                                  "clearance_min_m": -0.01, "hit_tray_or_objects": False,
                                  "hit_rest_of_robot": False}}, "obstacle_clearance_m": {}}
NO_CONFIG = object()


def write_log(path, config=None, summary=None, **changes):
    """A complete run log at ``path``: CONFIG and SUMMARY with ``changes`` applied (keys
    ``config__a__b`` / ``summary__a__b`` set nested fields; the value NO_CONFIG deletes)."""
    cfg = copy.deepcopy(CONFIG if config is None else config)
    s = copy.deepcopy(SUMMARY if summary is None else summary)
    for key, value in changes.items():
        which, *keys = key.split("__")
        d = cfg if which == "config" else s
        for k in keys[:-1]:
            d = d[k]
        if value is NO_CONFIG:
            del d[keys[-1]]
        else:
            d[keys[-1]] = value
    with RunLogWriter(Path(path)) as w:
        if config is not NO_CONFIG:
            w.metadata("config", cfg)
        w.write("/run/summary", s.get("sim_s", 0.0) if isinstance(s, dict) and _is_num(s.get("sim_s")) else 0.0, s)
    return path


def _is_num(v):
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def cli(*args):
    return CliRunner().invoke(main, [str(a) for a in args])


# the malformed logs: each well-formed MCAP, each to be skipped with its reason
MALFORMED = [
    ({"summary": {}}, "summary is empty"),
    ({"summary": []}, "summary: expected a mapping (got list"),
    ({"summary": "done"}, "summary: expected a mapping (got str"),
    ({"summary": 3}, "summary: expected a mapping (got int"),
    ({"config": NO_CONFIG}, "no configuration"),
    ({"config__goal_offset": "2,0,-0.25"}, "config field 'goal_offset': expected 3 numbers"),
    ({"config__goal_offset": [2, 0]}, "config field 'goal_offset': expected 3 numbers"),
    ({"config__goal_offset": [2, "zero", 0]}, "config field 'goal_offset.1': expected a finite number"),
    ({"config__arrangement": NO_CONFIG}, "config field 'arrangement': required but missing"),
    ({"config__arrangement": 3}, "config field 'arrangement': expected a name"),
    ({"config__options": NO_CONFIG}, "config field 'options': required but missing"),
    ({"config__options": "fast"}, "config field 'options': expected a mapping"),
    ({"config__options__duration": "10"}, "config field 'options.duration': expected a finite number"),
    ({"config__scenario": ["a.yaml"]}, "config field 'scenario': expected str or null"),
    ({"summary__max_error_m": NO_CONFIG}, "summary field 'max_error_m': required but missing"),
    ({"summary__max_error_m": {}}, "summary field 'max_error_m': no objects"),
    ({"summary__max_error_m": {"bottle": "big"}}, "summary field 'max_error_m.bottle': expected a finite number"),
    ({"summary__max_error_m": {"bottle": float("nan")}}, "summary field 'max_error_m.bottle': expected a finite"),
    ({"summary__compute_ms": [5.0]}, "summary field 'compute_ms': expected a mapping"),
    ({"summary__compute_ms__mean": "fast"}, "summary field 'compute_ms.mean': expected a finite number"),
    ({"summary__compute_ms__max": NO_CONFIG}, "summary field 'compute_ms.max': required but missing"),
    ({"summary__dropped": "bottle"}, "summary field 'dropped': expected a list"),
    ({"summary__sim_s": True}, "summary field 'sim_s': expected a finite number (got True)"),
    ({"summary__goal_distance_m": -1.0}, "summary field 'goal_distance_m': expected a number >= 0"),
    ({"summary__failed_updates": 1.5}, "summary field 'failed_updates': expected a count"),
    ({"summary__scenario": {**THROW, "projectiles": {"ball": {**THROW["projectiles"]["ball"],
                                                              "hit_tray_or_objects": "yes"}}}},
     "summary field 'scenario.projectiles.ball.hit_tray_or_objects': expected true or false"),
    ({"summary__scenario": {**THROW, "projectiles": {"ball": {k: v for k, v in THROW["projectiles"]["ball"].items()
                                                              if k != "collision_after_launch_s"}}}},
     "summary field 'scenario.projectiles.ball.collision_after_launch_s': required but missing"),
]


@pytest.mark.parametrize("change,reason", MALFORMED, ids=[r for _, r in MALFORMED])
def test_malformed_logs_are_skipped_with_the_reason(tmp_path, change, reason):
    write_log(tmp_path / "good.mcap")
    change = dict(change)
    config, summary = change.pop("config", None), change.pop("summary", None)
    write_log(tmp_path / "bad.mcap", config=config, summary=summary, **change)
    rep = write_report(tmp_path)
    assert list(rep.runs["file"]) == ["good.mcap"]
    assert rep.runs["error_max_mm"].iloc[0] == pytest.approx(0.02)
    skipped = dict(rep.skipped)
    assert set(skipped) == {"bad.mcap"}
    assert skipped["bad.mcap"].startswith("malformed log: ") and reason in skipped["bad.mcap"], skipped
    r = cli("report", tmp_path)
    assert r.exit_code == 0, r.output
    assert f"skipped bad.mcap: malformed log: {reason}" in r.stderr


def test_null_compute_times_are_allowed(tmp_path):
    """A run shorter than one control period has no update in the compute window: null
    compute times are NaN in the table, not a malformed log."""
    write_log(tmp_path / "short.mcap", summary__compute_ms={"mean": None, "p95": None, "max": None, "min": None})
    rep = write_report(tmp_path)
    assert rep.skipped == [] and math.isnan(rep.runs["compute_mean_ms"].iloc[0])


def test_a_directory_without_usable_logs_is_an_error(tmp_path):
    r = cli("report", tmp_path)
    assert r.exit_code == 2 and "no usable run logs (no *.mcap files)" in r.stderr
    assert not (tmp_path / "report").exists()  # nothing written
    write_log(tmp_path / "bad.mcap", summary=[])
    (tmp_path / "junk.mcap").write_text("not a log")
    with pytest.raises(NoRunsError) as exc:
        write_report(tmp_path)
    assert sorted(f for f, _ in exc.value.skipped) == ["bad.mcap", "junk.mcap"]
    r = cli("report", tmp_path)
    assert r.exit_code == 2 and "no usable run logs (2 *.mcap skipped)" in r.stderr
    assert "skipped bad.mcap: malformed log" in r.stderr and "skipped junk.mcap" in r.stderr
    assert not (tmp_path / "report").exists()


@pytest.fixture
def outside(tmp_path):
    """A directory beside the report's, with a file the report must never touch."""
    d = tmp_path / "outside"
    d.mkdir()
    (d / "precious.txt").write_text("keep me")
    return d


def test_a_symlinked_report_directory_is_refused(tmp_path, outside):
    root = tmp_path / "runs"
    root.mkdir()
    write_log(root / "a.mcap")
    (outside / "summary.csv").write_text("keep me")
    (root / "report").symlink_to(outside, target_is_directory=True)
    r = cli("report", root)
    assert r.exit_code == 2 and "symbolic link" in r.stderr and len(r.stderr.strip().splitlines()) == 1
    assert (outside / "summary.csv").read_text() == "keep me"
    assert sorted(p.name for p in outside.iterdir()) == ["precious.txt", "summary.csv"]  # nothing added


@pytest.mark.parametrize("name", ["summary.csv", "fig5.png", "fig5_compute.png", "index.html"])
def test_a_symlinked_output_file_is_refused(tmp_path, outside, name):
    root = tmp_path / "runs"
    (root / "report").mkdir(parents=True)
    write_log(root / "a.mcap")
    (root / "report" / name).symlink_to(outside / "precious.txt")
    r = cli("report", root)
    assert r.exit_code == 2 and name in r.stderr and "symbolic link" in r.stderr
    assert (outside / "precious.txt").read_text() == "keep me"
    assert (root / "report" / name).is_symlink()
    # refused before anything was written: no other output, no temporary files left
    assert [p.name for p in (root / "report").iterdir()] == [name]


def test_symlinked_logs_are_not_followed(tmp_path, outside):
    root = tmp_path / "runs"
    root.mkdir()
    write_log(root / "a.mcap")
    write_log(outside / "elsewhere.mcap", summary__max_error_m={"bottle": 0.5})
    (root / "link.mcap").symlink_to(outside / "elsewhere.mcap")
    (root / "inside.mcap").symlink_to(root / "a.mcap")
    (root / "linked_dir").symlink_to(outside, target_is_directory=True)
    rep = write_report(root)
    assert list(rep.runs["file"]) == ["a.mcap"]  # the outside log (0.5 m error) was not read
    skipped = dict(rep.skipped)
    assert "outside the directory" in skipped["link.mcap"] and "not followed" in skipped["link.mcap"]
    assert "inside the directory" in skipped["inside.mcap"]
    assert "symbolic link" in skipped["linked_dir"]


def _report_in_thread(root):
    """write_report(root) in a daemon thread; (finished within 60 s, result or exception)."""
    box = {}

    def target():
        try:
            box["result"] = write_report(root)
        except Exception as exc:  # noqa: BLE001 — handed back to the test
            box["result"] = exc

    th = threading.Thread(target=target, daemon=True)
    th.start()
    th.join(60)  # a hang, not a slow machine: the report of two tiny logs takes a second or two
    return not th.is_alive(), box.get("result")


@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="no FIFOs on this platform")
def test_special_files_are_skipped_without_blocking(tmp_path):
    root = tmp_path / "runs"
    (root / "sub" / "report").mkdir(parents=True)
    write_log(root / "a.mcap")
    os.mkfifo(root / "x.mcap")
    os.mkfifo(root / "sub" / "report" / "x.mcap")  # a report folder below the top is walked
    done, rep = _report_in_thread(root)
    assert done, "the report blocked on a FIFO"
    assert list(rep.runs["file"]) == ["a.mcap"]
    skipped = dict(rep.skipped)
    assert skipped["x.mcap"] == "a FIFO, not a log file"
    assert skipped[str(Path("sub/report/x.mcap"))] == "a FIFO, not a log file"
    # a FIFO where an output goes is refused, not opened
    (root / "report" / "summary.csv").unlink()
    os.mkfifo(root / "report" / "summary.csv")
    done, err = _report_in_thread(root)
    assert done and "summary.csv: is a FIFO" in str(err)


def test_scenario_runs_and_durations_are_separate_series(tmp_path):
    plain = {"r0": (0.02, 5.0, 9.0), "r1": (0.04, 7.0, 12.0)}  # error mm, mean update ms, slowest ms
    for name, (err, mean, mx) in plain.items():
        write_log(tmp_path / f"bottle-robust-g2-{name}.mcap", summary__max_error_m={"bottle": err * 1e-3},
                  summary__compute_ms={"mean": mean, "p95": mean, "max": mx, "min": 1.0})
    # a 2 s run of the same cell, and a throw at goal (0, 0, 0): neither may be averaged in
    write_log(tmp_path / "short.mcap", config__options__duration=2.0, summary__sim_s=2.0,
              summary__max_error_m={"bottle": 1e-3}, summary__compute_ms={"mean": 50.0, "p95": 50.0, "max": 80.0})
    write_log(tmp_path / "throw.mcap", config__scenario="scenarios/throw_front.yaml",
              config__goal_offset=[0, 0, 0], summary__scenario=THROW, summary__max_error_m={"bottle": 2e-4})
    write_log(tmp_path / "exact.mcap", config__options__config_path="analysis/slack/exact.yaml",
              summary__max_error_m={"bottle": 3e-3})
    rep = write_report(tmp_path)
    assert rep.skipped == []

    main5 = rep.figures["fig5.png"]
    assert main5["label"] == "default controller, 10 s runs"
    assert sorted(main5["runs"]) == ["bottle-robust-g2-r0.mcap", "bottle-robust-g2-r1.mcap"]
    assert set(main5["cells"]) == {("bottle", "2,0,-0.25", "robust")}  # no "goal" (0, 0, 0)
    cell = main5["cells"][("bottle", "2,0,-0.25", "robust")]
    assert cell["runs"] == 2 and cell["error_mm"] == pytest.approx((0.03, 0.02, 0.04))
    assert cell["compute_mean_ms"] == pytest.approx(6.0)  # the bar: mean of the runs' means
    assert cell["compute_max_ms"] == pytest.approx(12.0)  # the dot: the slowest single update
    assert rep.figures["fig5_default_2s.png"]["runs"] == ["short.mcap"]
    assert rep.figures["fig5_default_2s.png"]["cells"][("bottle", "2,0,-0.25", "robust")]["error_mm"][0] == \
        pytest.approx(1.0)
    assert rep.figures["fig5_slack-exact_10s.png"]["runs"] == ["exact.mcap"]
    assert rep.figures["fig7.png"]["runs"] == ["throw.mcap"]
    assert rep.figures["fig7.png"]["stats"]["reaction_s"]["mean"] == pytest.approx(0.61)
    assert rep.figures["fig7.png"]["stats"]["initial_mm"]["max"] == pytest.approx(270.0)
    for name in ("fig5.png", "fig5_error.png", "fig5_compute.png", "fig5_default_2s.png", "fig5_slack-exact_10s.png",
                 "fig7.png"):
        assert (tmp_path / "report" / name).read_bytes()[:4] == b"\x89PNG"

    t = rep.table.set_index(["scenario", "config", "duration_s", "goal"])
    assert len(t) == 4
    assert t.loc[("-", "default", 10.0, "2,0,-0.25"), "runs"] == 2
    assert t.loc[("-", "default", 10.0, "2,0,-0.25"), "error_mean_mm"] == pytest.approx(0.03)
    assert t.loc[("-", "default", 2.0, "2,0,-0.25"), "error_mean_mm"] == pytest.approx(1.0)
    assert t.loc[("-", "slack/exact", 10.0, "2,0,-0.25"), "error_mean_mm"] == pytest.approx(3.0)
    assert t.loc[("throw_front", "default", 10.0, "0,0,0"), "runs"] == 1
    csv = pd.read_csv(tmp_path / "report" / "summary.csv", keep_default_na=False).set_index("file")
    assert csv.loc["throw.mcap", "scenario"] == "throw_front" and csv.loc["short.mcap", "scenario"] == ""
    assert float(csv.loc["short.mcap", "duration_s"]) == 2.0
    r = cli("report", tmp_path)
    assert r.exit_code == 0 and "throw_front" in r.output and "slack/exact" in r.output


def test_dropping_runs_are_counted_not_averaged(tmp_path):
    write_log(tmp_path / "kept.mcap", summary__max_error_m={"bottle": 0.03})
    write_log(tmp_path / "fell.mcap", summary__max_error_m={"bottle": 0.9}, summary__dropped=["bottle"])
    rep = write_report(tmp_path)
    cell = rep.figures["fig5.png"]["cells"][("bottle", "2,0,-0.25", "robust")]
    assert cell["dropped"] == 1 and cell["runs"] == 2 and math.isnan(cell["error_mm"][0])
    assert cell["kept_error_mm"] == pytest.approx(30.0)  # the diamond: the run that kept the bottle
    row = rep.table.iloc[0]
    assert row["dropped_runs"] == 1 and row["error_mean_mm"] == pytest.approx(30.0)


@pytest.mark.parametrize("mode,unbalanced", [("robust", False), ("none", True)])
def test_plan_plot_forces_cover_the_horizon(tmp_path, mode, unbalanced):
    """The plan plot's forces (wrench-cone plans carry none) are recovered with the real
    friction at every node; a node no forces balance is shaded and named in the legend; the
    drawing reads back from its long table (analysis/results/plans.csv) as it was."""
    from upright_cli.planning import PlanDrawing, draw_plan, plan_drawing, plan_from_home

    _, plan, mpc = plan_from_home("bottle", mode, (2.0, 0.0, -0.25))
    drawn = plan_drawing(mpc, plan, (2.0, 0.0, -0.25))
    legend = draw_plan(drawn, tmp_path / "plan.png")
    assert (tmp_path / "plan.png").read_bytes()[:4] == b"\x89PNG"
    assert drawn.title.startswith(f"bottle, {mode}, goal 2 (2, 0, -0.25): plan from home")
    assert drawn.source == "recovered" and drawn.normal_N.shape == (len(plan.X), 4)
    assert np.isfinite(drawn.normal_N).all()  # no node left blank
    # at home, at rest on the (0.06° rolled) tray, the four normal forces carry the bottle's weight
    weight = sum(b.mass for b in mpc.arr.balanced_bodies) * 9.81
    assert drawn.normal_N[0].sum() == pytest.approx(weight, rel=1e-3)
    assert legend[0] == "tray–bottle (4 points)"
    if unbalanced:  # the unconstrained plan accelerates harder than friction allows, early on
        assert drawn.unbalanced_s and max(drawn.unbalanced_s) < 1.0
        assert legend[-1].startswith("no forces balance the node")
    else:
        assert drawn.unbalanced_s == [] and drawn.residual.max() < 1e-4 * weight
    back = PlanDrawing.from_frame(drawn.to_frame().sample(frac=1.0, random_state=0))  # rows in any order
    for field in ("t", "r_ew_w", "r_dw_w", "tilt_deg", "normal_N", "point_contact", "residual", "unbalanced"):
        np.testing.assert_array_equal(getattr(back, field), getattr(drawn, field), err_msg=field)
    assert (back.title, back.contacts, back.source) == (drawn.title, drawn.contacts, drawn.source)


def test_solver_latency_and_controller_contents_are_separate_series(tmp_path):
    """Runs of one cell that differ in solver, latency or the configuration file's contents are
    different experiments; two folders' files of one name with one content are one."""
    write_log(tmp_path / "a.mcap")
    write_log(tmp_path / "b.mcap", config__solver="clarabel", config__controller={"solver": "clarabel"})
    write_log(tmp_path / "c.mcap", config__options__latency="measured")
    write_log(tmp_path / "d.mcap", config__options__config_path="A/configs/fast.yaml", config__controller={"dt": 0.1})
    write_log(tmp_path / "e.mcap", config__options__config_path="B/configs/fast.yaml", config__controller={"dt": 0.05})
    write_log(tmp_path / "f.mcap", config__options__config_path="C/configs/fast.yaml", config__controller={"dt": 0.1})
    rep = write_report(tmp_path)
    by_file = rep.runs.set_index("file")["config"]
    assert by_file["b.mcap"].endswith("solver=clarabel") and by_file["c.mcap"].endswith("latency=measured")
    assert len({by_file[f"{f}.mcap"] for f in "abc"}) == 3 and len(set(by_file)) == 5
    assert by_file["d.mcap"] == by_file["f.mcap"] != by_file["e.mcap"]
    assert len(rep.table) == 5 and set(rep.table["runs"]) == {1, 2}
    # the mode is a bar of the figure, not another controller: one series for both modes
    write_log(tmp_path / "g.mcap", config__mode="full", config__controller={"dt": 0.1, "mode": "full"},
              config__options__config_path="A/configs/fast.yaml")
    by_file = write_report(tmp_path).runs.set_index("file")["config"]
    assert by_file["g.mcap"] == by_file["d.mcap"]


def test_the_default_solver_is_one_series_whichever_solver_it_chose(tmp_path):
    """auto solves one problem with daqp and another with piqp: both are the default controller;
    a log of a version whose default was piqp says so."""
    write_log(tmp_path / "a.mcap")  # auto, daqp
    write_log(tmp_path / "b.mcap", config__solver="piqp", config__mode="full")  # auto, piqp (contact forces)
    write_log(tmp_path / "old.mcap", config__controller={"solver": "piqp"})
    by_file = write_report(tmp_path).runs.set_index("file")["config"]
    assert by_file["a.mcap"] == by_file["b.mcap"] == "default"
    assert by_file["old.mcap"] == "default solver=piqp"


def test_a_disturbance_sweep_gets_its_own_figure_and_stays_out_of_fig5(tmp_path):
    """Nominal runs are every sweep's first point; swept runs never reach Fig. 5."""
    write_log(tmp_path / "nominal.mcap", summary__max_error_m={"bottle": 1e-5})
    for level, err, dropped in ((0.5, 2e-3, []), (0.2, 0.3, ["bottle"])):
        write_log(tmp_path / f"mu{level}.mcap", config__options__mu_scale=level, summary__max_error_m={"bottle": err},
                  summary__dropped=dropped)
    write_log(tmp_path / "vib.mcap", config__options__vibration=4.0, summary__max_error_m={"bottle": 5e-4})
    write_log(tmp_path / "both.mcap", config__options__vibration=4.0, config__options__mu_scale=0.5)
    rep = write_report(tmp_path)
    kinds = rep.runs.set_index("file")["disturbance"]
    assert kinds["nominal.mcap"] == "" and kinds["mu0.2.mcap"] == "mu_scale" and kinds["both.mcap"] == "several"
    assert rep.figures["fig5.png"]["runs"] == ["nominal.mcap"]
    lines = rep.figures["robustness.png"]["lines"]
    mu = lines["mu_scale"][("bottle", "robust")]
    assert [(lv, dr) for lv, dr, _ in mu] == [(0.2, 1.0), (0.5, 0.0), (1.0, 0.0)]
    assert math.isnan(mu[0][2]) and mu[1][2] == pytest.approx(2.0) and mu[2][2] == pytest.approx(0.01)  # [mm]
    assert [lv for lv, _, _ in lines["vibration"][("bottle", "robust")]] == [0.0, 4.0]
    assert rep.files["robustness"].read_bytes()[:4] == b"\x89PNG"
    assert len(pd.read_csv(rep.files["robustness_csv"])) == 5


def test_a_sweeps_own_zero_level_is_not_pooled_with_the_nominal_run(tmp_path):
    write_log(tmp_path / "nominal.mcap")
    write_log(tmp_path / "lag0.mcap", config__options__tracking_lag=0.0, summary__dropped=["bottle"])
    write_log(tmp_path / "lag05.mcap", config__options__tracking_lag=0.05)
    from upright_cli.report import robustness_table

    t = robustness_table(write_report(tmp_path).runs)
    lag = t[t["disturbance"] == "tracking_lag"].set_index("level")
    assert list(lag.index) == [0.0, 0.05] and lag.loc[0.0, "runs"] == 1 and lag.loc[0.0, "drop_rate"] == 1.0


def test_a_fixed_latency_is_a_disturbance_level(tmp_path):
    write_log(tmp_path / "nominal.mcap")
    write_log(tmp_path / "late.mcap", config__options__latency=0.05, summary__dropped=["bottle"])
    from upright_cli.report import robustness_table

    rep = write_report(tmp_path)
    assert rep.skipped == [] and rep.runs.set_index("file").loc["late.mcap", "disturbance"] == "latency"
    t = robustness_table(rep.runs).set_index("level")
    assert list(t.index) == [0.0, 0.05] and list(t["drop_rate"]) == [0.0, 1.0]


def test_equal_errors_draw_an_error_bar_of_zero(tmp_path):
    """Three runs of exactly 0.1 mm: their float mean is a bit above 0.1, which gave Fig. 5 a
    negative error bar (matplotlib refuses those); the mean stays within min and max."""
    for i in range(3):
        write_log(tmp_path / f"r{i}.mcap", summary__max_error_m={"bottle": 1e-4})
    from upright_cli.report import fig5_cells

    rep = write_report(tmp_path)
    (mean, lo, hi), = (c["error_mm"] for c in fig5_cells(rep.runs).values())
    assert lo <= mean <= hi and rep.files["fig5"].read_bytes()[:4] == b"\x89PNG"


def test_a_latency_compensated_run_is_another_controller(tmp_path):
    """The same fixed latency with and without compensation: two series, never averaged; logs
    from before the option read as uncompensated."""
    write_log(tmp_path / "a.mcap", config__options__latency=0.1)
    write_log(tmp_path / "b.mcap", config__options__latency=0.1, config__options__compensate_latency=True)
    write_log(tmp_path / "c.mcap", config__options__latency=0.1, config__options__compensate_latency=False)
    runs = write_report(tmp_path).runs.set_index("file")
    assert runs.loc["b.mcap", "config"].endswith("compensated")
    assert runs.loc["a.mcap", "config"] == runs.loc["c.mcap", "config"] != runs.loc["b.mcap", "config"]
    assert list(runs.loc[["a.mcap", "b.mcap"], "compensate_latency"]) == [False, True]
    assert set(runs["disturbance"]) == {"latency"}  # the delay is the same disturbance in both


def test_names_that_look_like_formulas_stay_text_in_the_csv(tmp_path):
    """A run, configuration and scenario named like spreadsheet formulas: every such text cell
    is written with a leading quote; numbers stay numbers and a goal offset stays as it is."""
    import csv

    write_log(tmp_path / "=2+5.mcap", config__options__config_path="=2+5.yaml",
              config__scenario="@SUM(A1).yaml", config__goal_offset=[-2, 1, 0],
              summary__max_error_m={"bottle": 3e-3})
    write_log(tmp_path / "-1+1.mcap", config__arrangement="+cmd", summary__max_error_m={"bottle": 1e-3})
    rep = write_report(tmp_path)
    assert rep.skipped == []
    with open(rep.files["csv"], newline="") as f:
        rows = {r["error_max_mm"]: r for r in csv.DictReader(f)}
    a, b = rows["3.0"], rows["1.0"]  # numbers written as numbers
    assert (a["file"], a["config"], a["scenario"], a["goal"]) == ("'=2+5.mcap", "'=2+5", "'@SUM(A1)", "-2,1,0")
    assert (b["file"], b["arrangement"], b["goal"]) == ("'-1+1.mcap", "'+cmd", "2,0,-0.25")
    assert not any(v.startswith(("=", "+", "@")) for r in rows.values() for v in r.values())
    assert set(rep.runs["file"]) == {"=2+5.mcap", "-1+1.mcap"}  # the table itself is not changed


def test_an_interrupted_report_leaves_the_old_one_whole(tmp_path, monkeypatch):
    """Ctrl-C while a figure is drawn (after summary.csv was written): the previous report's
    files are all as they were, and no temporary file is left."""
    import sys

    write_log(tmp_path / "a.mcap")
    write_log(tmp_path / "throw.mcap", config__scenario="throw_front.yaml", config__goal_offset=[0, 0, 0],
              summary__scenario=THROW)
    old = write_report(tmp_path)
    before = {p.name: p.read_bytes() for p in (tmp_path / "report").iterdir()}
    assert {"summary.csv", "fig5.png", "fig7.png", "index.html"} <= set(before)
    write_log(tmp_path / "b.mcap", summary__max_error_m={"bottle": 0.5})  # the next report differs
    writer = sys.modules[write_report.__module__]
    drawn = []

    def interrupted(*args, **kwargs):
        drawn.append(args[1])
        raise KeyboardInterrupt

    monkeypatch.setattr(writer, "plot_fig7", interrupted)
    with pytest.raises(KeyboardInterrupt):
        write_report(tmp_path)
    assert drawn  # the interruption came while the report was being written
    after = {p.name: p.read_bytes() for p in (tmp_path / "report").iterdir()}
    assert after == before
    assert len(pd.read_csv(tmp_path / "report" / "summary.csv")) == len(old.runs) == 2


def test_logs_from_another_version_of_a_campaign_file_are_warned_about(tmp_path):
    """Three runs of campaign fig5 from one version of fig5.yaml and one from another: the
    report warns (in index.html too) and still reads all four; another campaign with one
    version and unstamped runs are not warned about."""
    d = tmp_path / "runs" / "fig5"
    d.mkdir(parents=True)

    def stamped(path, campaign, digest, **changes):
        cfg = copy.deepcopy(CONFIG)
        with RunLogWriter(path) as w:
            w.metadata("config", cfg)
            w.metadata("upright", {"campaign": {"name": campaign, "file": f"campaigns/{campaign}.yaml",
                                                "digest": digest},
                                   "options_digest": "0123456789abcdef"})
            w.write("/run/summary", 10.0, SUMMARY)

    for i in range(3):
        stamped(d / f"r{i}.mcap", "fig5", "a" * 64)
    stamped(d / "old.mcap", "fig5", "b" * 64)
    stamped(d / "other.mcap", "fig7", "c" * 64)
    write_log(d / "single.mcap")
    rep = write_report(tmp_path / "runs")
    assert len(rep.runs) == 6 and rep.skipped == []
    where = tmp_path / "runs" / "fig5"
    assert rep.warnings == [f"{where}: 3 runs from one version of fig5.yaml (digest {'a' * 12}), 1 from another "
                            f"(digest {'b' * 12}): rerun the campaign to replace them"]
    assert "1 from another (digest bbbbbbbbbbbb)" in rep.files["html"].read_text()
    runs = rep.runs.set_index("file")
    assert runs.loc["fig5/old.mcap", "options_digest"] == "0123456789abcdef"
    assert runs.loc["fig5/single.mcap", "campaign"] == ""
    stamped(d / "bad.mcap", "fig5", 42)
    assert dict(write_report(tmp_path / "runs").skipped)["fig5/bad.mcap"] == \
        "malformed log: metadata 'upright' field 'campaign.digest': expected a digest (got 42)"


def test_a_file_the_report_did_not_write_is_not_overwritten(tmp_path):
    """A user's own index.html in DIR/report: refused, nothing written; a report's own
    outputs are replaced by the next report."""
    write_log(tmp_path / "a.mcap")
    (tmp_path / "report").mkdir()
    (tmp_path / "report" / "index.html").write_text("my notes")
    r = cli("report", tmp_path)
    assert r.exit_code == 2 and "index.html: exists and was not written by upright" in r.stderr
    assert [p.name for p in (tmp_path / "report").iterdir()] == ["index.html"]
    assert (tmp_path / "report" / "index.html").read_text() == "my notes"
    (tmp_path / "report" / "index.html").unlink()
    first = write_report(tmp_path).files
    assert write_report(tmp_path).files == first  # replaced: its own files


def test_another_physics_engine_is_another_series(tmp_path):
    """A MuJoCo run of a cell is its own series (never averaged with PyBullet's); logs from
    before the option read as PyBullet's."""
    write_log(tmp_path / "a.mcap", summary__max_error_m={"bottle": 1e-5})
    write_log(tmp_path / "b.mcap", config__options__physics="mujoco", summary__max_error_m={"bottle": 3e-4})
    write_log(tmp_path / "c.mcap", config__options__physics="pybullet", summary__max_error_m={"bottle": 3e-5})
    rep = write_report(tmp_path)
    runs = rep.runs.set_index("file")
    assert list(runs.loc[["a.mcap", "b.mcap", "c.mcap"], "physics"]) == ["pybullet", "mujoco", "pybullet"]
    assert runs.loc["b.mcap", "config"] == "default in mujoco"
    assert runs.loc["a.mcap", "config"] == runs.loc["c.mcap", "config"] == "default"
    cell = ("bottle", "2,0,-0.25", "robust")
    assert rep.figures["fig5.png"]["cells"][cell]["error_mm"] == pytest.approx((0.02, 0.01, 0.03))
    assert rep.figures["fig5_default-in-mujoco_10s.png"]["cells"][cell]["error_mm"][0] == pytest.approx(0.3)


def test_a_com_offset_is_a_disturbance_but_no_sweep(tmp_path):
    """A CoM offset is a point, not a level: its runs stay out of Fig. 5 and out of the
    robustness figure, and the report is written (it raised KeyError on the follow-up study)."""
    write_log(tmp_path / "nominal.mcap")
    write_log(tmp_path / "high.mcap", config__options__com_offset=[0.0, 0.0, 0.02])
    rep = write_report(tmp_path)
    kinds = rep.runs.set_index("file")["disturbance"]
    assert kinds["high.mcap"] == "com_offset" and kinds["nominal.mcap"] == ""
    assert rep.figures["fig5.png"]["runs"] == ["nominal.mcap"]
    assert "robustness.png" not in rep.figures and "robustness" not in rep.files


def test_a_results_table_reads_back_as_it_was_written(tmp_path):
    """write_csv with missing="nan" and read_csv: formula-like names lose their quote again, an
    empty text cell stays "", a missing number is NaN and a missing text NaN, a latency column of
    numbers and words keeps both, the dtypes hold (analysis/results/ is read this way by
    analysis/render.py)."""
    from upright_cli.report.rows import MIXED_COLUMNS
    from upright_cli.report.table_text import read_csv, write_csv

    write_log(tmp_path / "=2+5.mcap", config__options__config_path="=2+5.yaml", summary__dropped=["bottle"],
              summary__max_error_m={"bottle": 3e-3}, summary__dropped_at={"bottle": 1.25})
    write_log(tmp_path / "plain.mcap", config__options__latency=0.05)
    runs = write_report(tmp_path).runs.sort_values("file", ignore_index=True)
    assert runs["task"].eq("").all() and list(runs["dropped_objects"]) == ["bottle", ""]
    assert runs["latency"].iloc[1] == 0.05 and isinstance(runs["latency"].iloc[0], str)
    assert runs["first_drop_s"].iloc[0] == 1.25 and math.isnan(runs["first_drop_s"].iloc[1])
    write_csv(runs, tmp_path / "r.csv", missing="nan")
    back = read_csv(tmp_path / "r.csv", mixed=MIXED_COLUMNS)
    assert read_csv(tmp_path / "r.csv")["latency"].iloc[1] == "0.05"  # what CSV alone gives back
    pd.testing.assert_frame_equal(back, runs, check_dtype=False)
    assert [str(back[c].dtype) for c in runs.columns] == [str(runs[c].dtype) for c in runs.columns]
    assert set(back["file"]) == {"=2+5.mcap", "plain.mcap"}


def test_a_digest_of_digits_reads_back_as_the_text_it_was(tmp_path):
    """A hex digest can be all digits (``0123456``) or digits and one ``e`` (``12e4``): CSV
    alone reads both as numbers (leading zero lost, 12e4 = 120000.0); the row's text columns
    read back as written."""
    import pandas as pd

    from upright_cli.report.rows import TEXT_COLUMNS
    from upright_cli.report.table_text import read_csv, write_csv

    df = pd.DataFrame({"campaign_digest": ["0123456", "12e4"], "options_digest": ["1e10", "abc"],
                       "controller_id": ["007", ""], "error_max_mm": [1.5, 2.0]})
    write_csv(df, tmp_path / "d.csv", missing="nan")
    assert read_csv(tmp_path / "d.csv")["campaign_digest"].tolist() == [123456.0, 120000.0]  # the trap
    back = read_csv(tmp_path / "d.csv", text=TEXT_COLUMNS)
    assert back["campaign_digest"].tolist() == ["0123456", "12e4"]
    assert back["options_digest"].tolist() == ["1e10", "abc"] and back["controller_id"].tolist() == ["007", ""]
    assert back["error_max_mm"].tolist() == [1.5, 2.0]


CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
CHROMIUM_FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                  "--disable-background-networking", "--disable-component-update", "--disable-sync", "--hide-scrollbars"]


@pytest.mark.slow
@pytest.mark.skipif(CHROMIUM is None, reason="needs Debian's chromium (apt-get install chromium)")
def test_the_html_report_shows_its_key_columns_in_a_1400_px_window(tmp_path):
    """A report of a Fig. 5 grid plus a robustness sweep, in headless Chromium at 1400 px: the
    page itself does not scroll sideways, and the summary's dropped_runs, error and
    goal_distance_m columns and the runs table's dropped, error_max_mm and goal_distance_m end
    inside the window (measured by a script appended to a copy of the page). The screenshot is
    left beside it for a reader to look at."""
    import json
    import re
    import subprocess

    runs = tmp_path / "runs"
    runs.mkdir()
    for arr in ("bottle", "arch", "cups"):
        for mode in ("none", "upward", "full", "robust"):
            for goal in ([-2, 1, 0], [2, 0, -0.25], [0, -2, 0.25]):
                name = f"{arr}-{mode}-g{'_'.join(map(str, goal))}-a-long-campaign-run-name-r0.mcap"
                write_log(runs / name, config__arrangement=arr, config__mode=mode, config__goal_offset=goal,
                          summary__max_error_m={arr: 1e-4}, summary__dropped=[arr] if mode == "none" else [])
    for level in (0.8, 0.6, 0.4):
        write_log(runs / f"bottle-robust-mu{level}.mcap", config__options__mu_scale=level)
    rep = write_report(runs)
    page = tmp_path / "page.html"
    probe = """<script>
const vw = window.innerWidth, out = {vw: vw, scroll: document.documentElement.scrollWidth, cols: {}};
for (const table of document.querySelectorAll('table')) {
  const heads = [...table.querySelectorAll('th')].map(th => [th.textContent.trim(), th.getBoundingClientRect().right]);
  for (const [name, right] of heads) { out.cols[name] = Math.max(out.cols[name] || 0, right); }
  if (table.closest('details')) break;
}
const pre = document.createElement('pre'); pre.id = 'probe'; pre.textContent = JSON.stringify(out);
document.body.appendChild(pre);
</script></body>"""
    page.write_text(rep.files["html"].read_text(encoding="utf-8").replace("</body>", probe), encoding="utf-8")
    common = [CHROMIUM, *CHROMIUM_FLAGS, f"--user-data-dir={tmp_path / 'profile'}", "--window-size=1400,1000"]
    dom = subprocess.run([*common, "--dump-dom", page.as_uri()], capture_output=True, text=True, timeout=120).stdout
    m = re.search(r'<pre id="probe">(.*?)</pre>', dom)
    assert m, dom[-500:]
    got = json.loads(m.group(1).replace("&quot;", '"'))
    assert got["vw"] == 1400 and got["scroll"] <= got["vw"], got
    for col in ("dropped_runs", "error_mean_mm", "error_max_mm", "goal_distance_m", "dropped"):
        assert 0 < got["cols"][col] <= got["vw"], (col, got["cols"])
    subprocess.run([*common, f"--screenshot={tmp_path / 'report.png'}", rep.files["html"].as_uri()],
                   capture_output=True, timeout=120)
    assert (tmp_path / "report.png").read_bytes()[:4] == b"\x89PNG"
