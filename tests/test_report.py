"""Campaigns and reports on a small real campaign (short runs)."""

import shutil
from pathlib import Path

import pytest
from click.testing import CliRunner

from upright_cli.campaign import CampaignError, load_campaign, log_is_complete, run_campaign
from upright_cli.cli import main
from upright_cli.log import read_run
from upright_cli.report import write_report

CAMPAIGN = """
name: mini
arrangements: [bottle]
modes: [robust, none]
goals: [[2, 0, -0.25]]
repeats: 2
duration: 0.3
mu_noise: 0.1
"""


@pytest.fixture(scope="module")
def campaign(tmp_path_factory):
    root = tmp_path_factory.mktemp("campaign")
    f = root / "mini.yaml"
    f.write_text(CAMPAIGN)
    spec, runs = load_campaign(f, root / "runs")
    outcomes = run_campaign(runs, jobs=2)
    return root, f, spec, runs, outcomes


def test_campaign_runs_the_grid(campaign):
    root, f, spec, runs, outcomes = campaign
    assert sorted(o.run_id for o in outcomes) == sorted(
        f"bottle-{m}-g2_0_-0.25-r{r}" for m in ("robust", "none") for r in (0, 1))
    assert all(o.status == "done" for o in outcomes), outcomes
    assert all(log_is_complete(r.log) for r in runs)
    # repeats differ in something real: the seeded friction perturbation
    cfgs = {r.run_id: read_run(r.log, topics=()).config for r in runs}
    assert cfgs["bottle-robust-g2_0_-0.25-r0"]["seed"] == 0 and cfgs["bottle-robust-g2_0_-0.25-r1"]["seed"] == 1
    assert cfgs["bottle-robust-g2_0_-0.25-r0"]["friction_sim"] != cfgs["bottle-robust-g2_0_-0.25-r1"]["friction_sim"]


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
    import pandas as pd

    assert len(pd.read_csv(rep.files["csv"])) == 4


def test_interrupted_campaign_runs_only_what_is_missing(campaign):
    root, f, spec, runs, _ = campaign
    runs[0].log.unlink()  # never ran
    data = runs[1].log.read_bytes()
    runs[1].log.write_bytes(data[: len(data) // 3])  # killed mid-run
    outcomes = {o.run_id: o.status for o in run_campaign(runs, jobs=2)}
    assert outcomes[runs[0].run_id] == "done" and outcomes[runs[1].run_id] == "done"
    assert [outcomes[r.run_id] for r in runs[2:]] == ["skipped", "skipped"]
    assert all(log_is_complete(r.log) for r in runs)


def test_report_cli(campaign):
    root, *_ = campaign
    r = CliRunner().invoke(main, ["report", str(root / "runs" / "mini")])
    assert r.exit_code == 0, r.output
    assert "robust" in r.output and "summary.csv" in r.output


@pytest.mark.parametrize("text,needle", [
    ("name: x\nmodes: [sideways]\narrangements: [bottle]\ngoals: [[0, 0, 0]]\n", "field 'modes.0'"),
    ("name: x\narrangements: [bottle]\nmodes: [none]\ngoals: [[0, 0]]\n", "field 'goals.0'"),
    ("name: x\narrangements: [bottle]\nmodes: [none]\ngoals: [[0, 0, 0]]\noverrides: {warp: 9}\n", "overrides.warp"),
    ("name: x\n", "no runs"),
    ("name: bad/name\narrangements: [bottle]\nmodes: [none]\ngoals: [[0, 0, 0]]\n", "field 'name'"),
])
def test_bad_campaign_files(tmp_path, text, needle):
    f = tmp_path / "c.yaml"
    f.write_text(text)
    with pytest.raises(CampaignError, match=needle):
        load_campaign(f, tmp_path)
    r = CliRunner().invoke(main, ["campaign", str(f), "--out", str(tmp_path)])
    assert r.exit_code == 2 and len(r.output.strip().splitlines()) == 1


def test_report_of_a_missing_directory():
    r = CliRunner().invoke(main, ["report", "no/such/dir"])
    assert r.exit_code == 2 and "no/such/dir" in r.output


def test_a_failing_run_does_not_stop_the_campaign(tmp_path):
    f = tmp_path / "c.yaml"
    f.write_text("""
name: oops
arrangements: [bottle]
modes: [robust]
goals: [[0, 0, 0]]
duration: 0.1
runs:
  - {arrangement: bottle, mode: none, goal: [0, 0, 0], overrides: {solver: no-such-solver}}
""")
    _, runs = load_campaign(f, tmp_path / "runs")
    outcomes = {o.run_id: o for o in run_campaign(runs, jobs=2)}
    assert outcomes["bottle-robust-g0_0_0-r0"].status == "done"
    bad = outcomes["bottle-none-g0_0_0-r0"]
    assert bad.status == "failed" and "no-such-solver" in bad.detail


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
