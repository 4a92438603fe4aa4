"""The command line through click's CliRunner: output formats, exit codes and messages."""

import json
import math
import os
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
    # a stack of two: wrench-cone facets (robust: each edge's 4 frictionless facets), no forces (DR6)
    assert out["balancing"]["robust"] == {"formulation": "cone", "facet_rows": 8, "loop_variables": 0,
                                          "force_variables": 0, "why": None}
    assert out["balancing"]["full"]["formulation"] == "cone" and out["balancing"]["full"]["facet_rows"] > 8
    # the arch's loop: 6 loop wrenches per node with friction, 3 frictionless (robust)
    r = run("inspect", ARR / "arch.yaml", "--json")
    arch = json.loads(r.output)["balancing"]
    assert [arch[m]["loop_variables"] for m in ("full", "robust")] == [6, 3]
    assert arch["full"]["formulation"] == "cone" and arch["full"]["force_variables"] == 0
    assert "6 loop-wrench variables" in run("inspect", ARR / "arch.yaml").output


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
    from upright_cli.bench import STAGES

    assert STAGES[0] == "total"
    r = run("bench", "-a", "bottle", "-c", "robust", "-c", "none", "--updates", "10", "--json")
    assert r.exit_code == 0, r.output
    rows = json.loads(r.output[r.output.index("["):])
    assert [(x["arrangement"], x["constraints"]) for x in rows] == [("bottle", "robust"), ("bottle", "none")]
    for x in rows:
        assert x["updates"] == 10 and x["failures"] == 0
        for stage in STAGES:  # a line search may take no time: a full step's merit is not evaluated
            assert (0 <= x[f"{stage}_ms"]["median"] if stage == "line_search" else 0 < x[f"{stage}_ms"]["median"])
            assert x[f"{stage}_ms"]["median"] <= x[f"{stage}_ms"]["p95"] <= x[f"{stage}_ms"]["max"]
        # an update's total is the sum of its stages: so each stage's every order statistic is
        # at most the total's, and the total's largest at most the sum of the stages' largest
        # (identities of the recorded times, whatever the machine's load)
        stages = [x[f"{s}_ms"] for s in STAGES[1:]]
        for stat in ("median", "p95", "max"):
            assert all(s[stat] <= x["total_ms"][stat] * (1 + 1e-12) for s in stages), (stat, x)
        assert x["total_ms"]["max"] <= sum(s["max"] for s in stages) * (1 + 1e-12)
        assert x["total_ms"]["median"] >= max(s["median"] for s in stages)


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


# ---- one declaration per run option: the CLI, the API and campaigns refuse the same -------------

import dataclasses  # noqa: E402

from upright_cli.campaign import OVERRIDABLE, CampaignError, load_campaign  # noqa: E402
from upright_cli.cli import SIM_OPTIONS  # noqa: E402
from upright_cli.cli import sim as sim_command  # noqa: E402
from upright_cli.sim import OPTIONS, SimOptions, option_problems  # noqa: E402

NUMERIC = [o for o in OPTIONS.values() if o.kind in ("number", "integer", "goal", "latency")]
GRID_KEYS = {"duration", "seed", "mu_noise"}


def _edges(o):
    """(largest accepted, smallest refused above it, lowest accepted, largest refused below it)."""
    if o.kind == "goal":
        return (o.hi, 0.0, 0.0), (o.hi * (1 + 1e-9), 0.0, 0.0), (-o.hi, 0.0, 0.0), (-o.hi * (1 + 1e-9), 0.0, 0.0)
    if o.kind == "integer":
        return int(o.hi), int(o.hi) + 1, int(o.lo), int(o.lo) - 1
    eps = 1e-9 * max(1.0, abs(o.hi))
    low = o.lo + eps if o.lo_open else o.lo
    return o.hi, o.hi + eps, low, o.lo if o.lo_open else o.lo - eps


def _cli_text(o, v) -> str:
    return ",".join(repr(float(x)) for x in v) if o.kind == "goal" else repr(v)


def _campaign(tmp_path, name, value):
    if OPTIONS[name].kind == "goal":  # a vector (the goal, a CoM offset) as a YAML list
        value = list(value)
    o_is_goal = name == "goal"
    text = (f"name: b\narrangements: [bottle]\nmodes: [robust]\n"
            f"goals: [{value if o_is_goal else [0, 0, 0]}]\n")
    text += f"{name}: {value!r}\n" if name in GRID_KEYS else f"overrides: {{{name}: {value!r}}}\n" if not o_is_goal else ""
    f = tmp_path / f"{name}.yaml"
    f.write_text(text)
    return f


@pytest.mark.parametrize("o", NUMERIC, ids=[o.name for o in NUMERIC])
def test_every_bound_is_seen_alike_by_the_api_the_cli_and_campaigns(tmp_path, o):
    hi, above, lo, below = _edges(o)
    # the Python API
    for ok in (hi, lo):
        assert not [b for b in option_problems(SimOptions(**{o.name: ok})) if b[0] == o.name], (o.name, ok)
    for bad in (above, below):
        (name, problem), = option_problems(SimOptions(**{o.name: bad}))
        assert name == o.name and problem.startswith(f"must be {o.requirement()}"), problem
    # the command line, where it is an option of `upright sim`
    if o.name in SIM_OPTIONS or o.name == "goal":
        param = next(p for p in sim_command.params if p.name == o.name)
        for ok in (hi, lo):
            ctx = sim_command.make_context("sim", [param.opts[0], _cli_text(o, ok)])
            assert ctx.params[o.name] == pytest.approx(ok), (o.name, ok)
        for bad in (above, below):
            r = CliRunner().invoke(main, ["sim", param.opts[0], _cli_text(o, bad)])
            lines = r.output.strip().splitlines()
            assert r.exit_code == 2 and len(lines) == 1, r.output
            assert param.opts[0] in lines[0] and f"must be {o.requirement()}" in lines[0], lines[0]
    # a campaign, as a grid key or an override
    if o.name in GRID_KEYS | OVERRIDABLE | {"goal"}:
        for ok in (hi, lo):
            load_campaign(_campaign(tmp_path, o.name, ok), tmp_path / "runs")
        for bad in (above, below):
            f = _campaign(tmp_path, o.name, bad)
            with pytest.raises(CampaignError) as e:
                load_campaign(f, tmp_path / "runs")
            field = "goals.0" if o.name == "goal" else o.name
            assert str(e.value).startswith(f"{f}: ") and f"field '{field}': must be {o.requirement()}" in str(e.value)


def test_the_table_declares_every_option_and_one_change_reaches_all_three(tmp_path, monkeypatch):
    assert list(OPTIONS) == [f.name for f in dataclasses.fields(SimOptions) if f.name != "campaign"]
    monkeypatch.setitem(OPTIONS, "duration", dataclasses.replace(OPTIONS["duration"], hi=5.0))
    r = CliRunner().invoke(main, ["sim", "-d", "6"])
    assert r.exit_code == 2 and "must be a finite number in (0, 5] s (got 6.0)" in r.output, r.output
    assert option_problems(SimOptions(duration=6.0)) == [("duration", "must be a finite number in (0, 5] s (got 6.0)")]
    with pytest.raises(CampaignError, match=r"field 'duration': must be a finite number in \(0, 5\] s"):
        load_campaign(_campaign(tmp_path, "duration", 6.0), tmp_path / "runs")
    assert sim_command.make_context("sim", ["-d", "5"]).params["duration"] == 5.0


# ---- what the CLI prints ---------------------------------------------------------------------------


def test_escape_sequences_in_user_strings_are_shown_not_obeyed(tmp_path):
    esc = "\x1b]0;owned\x07\x1b[2J"
    r = CliRunner().invoke(main, ["sim", "-a", f"{esc}bottle", "-d", "0.01"])
    assert r.exit_code == 2 and "\x1b" not in r.output and "\x07" not in r.output
    assert "\\x1b]0;owned\\x07\\x1b[2Jbottle" in r.output and len(r.output.strip().splitlines()) == 1
    # a campaign's run ids and the reason a run is invalid (YAML's \e is ESC)
    f = tmp_path / "c.yaml"
    f.write_text('name: e\narrangements: ["\\e[2Jgone", bottle]\nmodes: [robust]\ngoals: [[0, 0, 0]]\n')
    r = CliRunner().invoke(main, ["campaign", str(f), "--out", str(tmp_path / "runs"), "--dry-run"])
    assert r.exit_code == 2 and "\x1b" not in r.output, r.output
    assert "invalid: \\x1b[2Jgone-robust-g0_0_0-r0: " in r.stderr and "\\x1b[2Jgone-robust-g0_0_0-r0" in r.stdout



def test_an_arrangement_s_name_and_description_are_shown_not_obeyed(tmp_path):
    """inspect and min-friction print the arrangement's name (its file's stem) and description:
    escaped."""
    f = tmp_path / "t\x1b]0;owned\x07.yaml"
    f.write_text('description: "\\e[2Jwiped"\nobjects:\n'
                 "  - {name: box, shape: cuboid, side_lengths: [0.1, 0.1, 0.1], mass: 1, parent: tray}\n"
                 "contacts:\n  - {between: [tray, box], mu: 0.5}\n")
    for cmd in ("inspect", "min-friction"):
        r = CliRunner().invoke(main, [cmd, str(f)])
        assert r.exit_code == 0, r.output
        assert "\x1b" not in r.output and "\x07" not in r.output
        assert r.output.splitlines()[0].startswith("t\\x1b]0;owned\\x07")
    assert "\\x1b[2Jwiped" in CliRunner().invoke(main, ["inspect", str(f)]).output


def test_terminal_safe_escapes_controls_and_keeps_text():
    from upright_cli.cli import terminal_safe

    assert terminal_safe("bottle µ 瓶") == "bottle µ 瓶"
    assert terminal_safe("a\x1b[2Jb\x9bc\u202ed\ne\x7f") == "a\\x1b[2Jb\\x9bc\\u202ed\\ne\\x7f"
    assert terminal_safe("row 1\nrow\x1b 2", lines=True) == "row 1\nrow\\x1b 2"


def test_plan_that_does_not_converge_says_what_to_try(run):
    r = run("plan", "--iterations", "1")
    assert r.exit_code == 0, r.output  # a plan was computed: documented in `upright plan --help`
    assert "converged: False after 1 SQP iterations" in r.stdout
    assert ("did not converge in 1 SQP iterations (the limit, --iterations 1); the plan above is the last iterate. "
            "Try more iterations (--iterations 4) or a nearer goal (--goal)") in r.stderr


def _summary(**kw):
    from upright_cli.sim import SimSummary

    stats = {"mean": 1.0, "p95": 2.0, "max": 3.0}
    return SimSummary(log="x.mcap", max_error_m={}, dropped=[], goal_distance_m=0.1, compute_ms=stats,
                      compute_ms_all=stats, updates=300, **kw)


def test_compute_line_names_its_true_window_and_fallbacks():
    from upright_cli.cli import _compute_line, _fallback_warning

    assert "compute per update, first 3 s: " in _compute_line(_summary(sim_s=3.0, wall_s=1.0))
    assert "compute per update, first 6 s: " in _compute_line(_summary(sim_s=10.0, wall_s=1.0))
    line = _compute_line(_summary(sim_s=3.0, wall_s=1.0, failed_updates=0, fallback_updates=7))
    assert line.endswith("(300 updates, 0 failed, 7 fell back to another solver)")
    assert _fallback_warning(_summary(sim_s=3.0, wall_s=1.0)) == []
    (w,) = _fallback_warning(_summary(sim_s=3.0, wall_s=1.0, fallback_updates=7))
    assert w.startswith("7 of 300 updates fell back to another QP solver")


def test_a_short_sim_reports_its_true_compute_window(run, tmp_path):
    r = run("sim", "-d", "0.3", "--out", tmp_path)
    assert r.exit_code == 0, r.output
    assert "compute per update, first 0.3 s: " in r.stdout and "first 6 s" not in r.stdout


def test_scenario_help_says_what_scenarios_hold(run):
    text = " ".join(run("sim", "--help").output.split())
    for word in ("base's start", "static obstacle spheres", "sudden spheres", "thrown balls"):
        assert word in text, word


@pytest.mark.skipif(not os.path.isdir("/proc/sys"), reason="needs procfs")
def test_an_output_directory_no_one_may_write_is_one_line_even_as_root(tmp_path):
    # /proc/sys refuses new entries to every user, root included (permission bits on a temporary
    # folder do not stop root, which is who CI runs as): the same check a read-only folder meets
    assert not os.access("/proc/sys", os.W_OK)
    r = CliRunner().invoke(main, ["sim", "--out", "/proc/sys/upright-runs", "-d", "0.01"])
    assert r.exit_code == 2 and r.output.strip() == (
        "Error: cannot create output directory '/proc/sys/upright-runs': '/proc/sys' is not writable")
    f = tmp_path / "c.yaml"
    f.write_text("name: x\narrangements: [bottle]\nmodes: [robust]\ngoals: [[0, 0, 0]]\nduration: 0.1\n")
    r = CliRunner().invoke(main, ["campaign", str(f), "--out", "/proc/sys/upright-runs"])
    assert r.exit_code == 2 and r.output.strip().endswith(
        "cannot create campaign output directory '/proc/sys/upright-runs/x': '/proc/sys' is not writable"), r.output
