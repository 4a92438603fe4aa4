"""The command line through click's CliRunner: output formats, exit codes and messages."""

import json
import math
from pathlib import Path

import pytest
from click.testing import CliRunner

from upright_cli import __version__
from upright_cli.cli import main

from test_arrangement import BAD

ARR = Path(__file__).resolve().parent.parent / "arrangements"


@pytest.fixture
def run():
    runner = CliRunner()
    return lambda *args: runner.invoke(main, [str(a) for a in args])


def test_version_and_help(run):
    assert run("--version").output.strip() == f"upright, version {__version__}"
    for args in (["-h"], ["inspect", "--help"], ["min-friction", "-h"]):
        r = run(*args)
        assert r.exit_code == 0 and "Usage:" in r.output


def test_min_friction_json_wedge(run):
    r = run("min-friction", ARR / "wedge.yaml", "--json")
    assert r.exit_code == 0, r.output
    out = json.loads(r.output)
    assert set(out) >= {"arrangement", "mu_min", "tilt_deg", "contacts", "feasible_with_measured_mu"}
    assert out["arrangement"] == "wedge"
    assert out["mu_min"] == pytest.approx(math.tan(math.radians(7.5)), abs=1e-6)
    assert out["tilt_deg"]["pitch"] == pytest.approx(-7.5, abs=1e-3)
    assert [c["between"] for c in out["contacts"]] == [["tray", "wedge"], ["wedge", "block"]]
    assert out["mu_min"] == max(c["mu_min"] for c in out["contacts"])
    assert out["feasible_with_measured_mu"] is True


def test_min_friction_table_and_exact_cone(run):
    r = run("min-friction", ARR / "arch.yaml", "--cone", "exact")
    assert r.exit_code == 0
    assert "block1-top" in r.output and "roll 0.000 deg, pitch 0.000 deg" in r.output
    assert "measured mu: yes" in r.output


def test_min_friction_reports_unbalanceable_arrangement(run, tmp_path):
    f = tmp_path / "steep.yaml"
    th = math.radians(40)
    f.write_text(f"""
objects:
  - {{name: w, shape: wedge, side_lengths: [0.1, 0.1, {0.1 * math.tan(th)}], mass: 0.1, parent: tray}}
  - {{name: b, shape: cuboid, side_lengths: [0.04, 0.04, 0.02], mass: 0.2, parent: w,
      orientation: [0, {math.sin(th / 2)}, 0, {math.cos(th / 2)}]}}
contacts:
  - {{between: [tray, w], mu: 0.2}}
  - {{between: [w, b], mu: 0.2}}
""")  # needs tan 20° = 0.36 > 0.2
    r = run("min-friction", f)
    assert r.exit_code == 0 and "measured mu: NO" in r.output
    assert json.loads(run("min-friction", f, "--json").output)["feasible_with_measured_mu"] is False


def test_inspect_json(run):
    r = run("inspect", ARR / "dice.yaml", "--json")
    out = json.loads(r.output)
    assert [o["name"] for o in out["objects"]] == ["die1", "die2"]
    assert out["objects"][1]["com"] == pytest.approx([0.0325, 0, 0.0975])
    assert out["objects"][1]["inertia"][0][0] == pytest.approx(0.02 * 2 * 0.065**2 / 12)
    c = out["contacts"][1]
    assert c["between"] == ["die1", "die2"] and c["mu_after_margin"] == pytest.approx(0.639)
    assert len(c["points"]) == 4


def test_inspect_table(run):
    r = run("inspect", ARR / "cups.yaml")
    assert r.exit_code == 0
    assert r.output.count("tray-cup") == 7 and "mu - margin" in r.output


@pytest.mark.parametrize("case", sorted(BAD))
@pytest.mark.parametrize("command", ["inspect", "min-friction"])
def test_bad_file_exits_2_with_one_line(run, tmp_path, case, command):
    text, item, field = BAD[case]
    f = tmp_path / "bad.yaml"
    f.write_text(text)
    r = run(command, f)
    assert r.exit_code == 2
    lines = r.output.strip().splitlines()
    assert len(lines) == 1, r.output
    assert str(f) in lines[0] and item in lines[0] and f"field '{field}'" in lines[0]
    assert "Traceback" not in r.output


@pytest.mark.parametrize("text,expect", [("objects: [unclosed", "not valid YAML"), ("- just\n- a list\n", "expected a mapping")])
def test_malformed_yaml(run, tmp_path, text, expect):
    f = tmp_path / "x.yaml"
    f.write_text(text)
    r = run("inspect", f)
    assert r.exit_code == 2 and expect in r.output and len(r.output.strip().splitlines()) == 1


def test_missing_file_and_bad_option(run):
    r = run("inspect", "no/such.yaml")
    assert r.exit_code == 2 and "no/such.yaml" in r.output and "cannot read" in r.output
    assert run("min-friction", ARR / "box.yaml", "--cone", "round").exit_code == 2


def test_plan_json_and_plot(run, tmp_path):
    png = tmp_path / "plan.png"
    r = run("plan", "--arrangement", "bottle", "--constraints", "robust", "--goal", "2,0,-0.25", "--json", "--plot", png)
    assert r.exit_code == 0, r.output
    out = json.loads(r.output)
    assert out["converged"] and out["constraints"] == "robust" and out["arrangement"] == "bottle"
    assert out["final_distance_m"] < 0.3 * out["initial_distance_m"]
    assert out["balance_eq_max"] < 1e-6 and out["max_tilt_deg"] > 1.0
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_plan_table_and_scenario(run):
    r = run("plan", "-a", "bottle", "--scenario", Path(__file__).resolve().parent.parent / "scenarios" / "static.yaml")
    assert r.exit_code == 0, r.output
    assert "final distance to goal" in r.output and "converged: True" in r.output


@pytest.mark.parametrize("args,needle", [
    (["plan", "--goal", "1,2"], "--goal"),
    (["plan", "--goal", "a,b,c"], "--goal"),
    (["plan", "--constraints", "sideways"], "--constraints"),
    (["plan", "--arrangement", "nosuch"], "nosuch"),
    (["plan", "--solver", "nosuch"], "nosuch"),
    (["bench", "--updates", "3"], "--updates"),
    (["plan", "--frobnicate"], "frobnicate"),
])
def test_bad_options_exit_2_with_one_line(run, args, needle):
    r = run(*args)
    assert r.exit_code == 2, r.output
    lines = r.output.strip().splitlines()
    assert len(lines) == 1 and needle in lines[0] and "Traceback" not in r.output


def test_bad_config_and_scenario_files(run, tmp_path):
    cfg = tmp_path / "ctrl.yaml"
    cfg.write_text("horizon: 2\nwieghts: {}\n")
    r = run("plan", "--config", cfg)
    assert r.exit_code == 2 and "ctrl.yaml" in r.output and "wieghts" in r.output
    assert len(r.output.strip().splitlines()) == 1
    cfg.write_text("dt: -0.1\n")
    r = run("plan", "--config", cfg)
    assert r.exit_code == 2 and "field 'dt'" in r.output
    sc = tmp_path / "sc.yaml"
    sc.write_text("obstacles:\n  - {name: ball, position: [0, 0], radius: 0.1}\n")
    r = run("plan", "--scenario", sc)
    assert r.exit_code == 2 and "obstacle 'ball'" in r.output and "field 'position'" in r.output


def test_bench_json(run):
    r = run("bench", "-a", "bottle", "-c", "robust", "-c", "none", "--updates", "10", "--json")
    assert r.exit_code == 0, r.output
    rows = json.loads(r.output[r.output.index("["):])
    assert [(x["arrangement"], x["constraints"]) for x in rows] == [("bottle", "robust"), ("bottle", "none")]
    for x in rows:
        assert x["updates"] == 10 and x["failures"] == 0
        for stage in ("total_ms", "linearise_ms", "assemble_ms", "solve_ms"):
            assert 0 < x[stage]["median"] <= x[stage]["p95"] <= x[stage]["max"]
        parts = x["linearise_ms"]["median"] + x["assemble_ms"]["median"] + x["solve_ms"]["median"]
        assert parts == pytest.approx(x["total_ms"]["median"], rel=0.5)


@pytest.mark.parametrize("text,needle", [
    ("base_home: [.nan, 1.0, 0.0]\n", "base_home"),
    ("obstacles:\n  - {name: ball, position: [0, .inf, 1], radius: 0.1}\n", "position"),
])
def test_non_finite_scenario_numbers_exit_2(run, tmp_path, text, needle):
    sc = tmp_path / "sc.yaml"
    sc.write_text(text)
    r = run("plan", "--scenario", sc)
    assert r.exit_code == 2 and "sc.yaml" in r.output and needle in r.output, r.output
    assert len(r.output.strip().splitlines()) == 1


def test_non_finite_config_numbers_exit_2(run, tmp_path):
    cfg = tmp_path / "c.yaml"
    cfg.write_text("slack: {quadratic: .inf}\n")
    r = run("plan", "--config", cfg)
    assert r.exit_code == 2 and "slack.quadratic" in r.output, r.output


@pytest.mark.parametrize("mode", ["none", "upward", "aligned"])
def test_plan_in_modes_without_friction_rows(run, tmp_path, mode):
    png = tmp_path / "p.png"
    r = run("plan", "-c", mode, "--iterations", "3", "--plot", str(png))
    assert r.exit_code == 0, r.output
    assert f"n/a ({mode} mode has no friction rows)" in r.output
    assert png.stat().st_size > 10_000
