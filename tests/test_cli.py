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
